"""Control stack of the tiltwing robot: wing-synchronisation PLL, mode manager with per-mode mixers, dihedral P-servo."""
