"""Simulated plant of the tiltwing robot: Scotch-yoke flapping mechanism, BLDC drive, passive wing pitch, quasi-steady blade-element aerodynamics, rig and free-flight bodies."""
