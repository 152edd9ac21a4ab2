"""Hardware abstraction of the tiltwing robot: TLE493D-A2B6 wing-angle sensor driver and PCA9685 ESC/servo output, with register-level emulators."""
