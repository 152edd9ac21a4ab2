# Wing-angle sensor calibration, right wing, written by wing_angle_calibrate (bus: emulated).
# Loaded by the wing_angle_sensor node (parameter calibration_file).
# Made on the emulated sensor: re-run with --bus i2c on the robot.
wing_angle_calibration:
  offset_mT:
  - -1.8059155786685892
  - 2.2038082968246884
  matrix:
  - - 0.01893740240648996
    - 0.0
  - - 0.0008292524837458469
    - 0.01733205459385531
  zero_offset_rad: 0.17458610642497963
  direction: -1
  info:
    created: '2026-12-14T08:11:40+00:00'
    samples: 2000
    coverage_deg: 359.60074935409597
    radius_residual: 0.001961263181390364
    reference: truth
    before_rms_deg: 2.88338162020913
    before_max_deg: 5.863484081247322
    after_rms_deg: 0.10970475479499026
    after_max_deg: 0.4045634028969704
    zero_offset_from: hold
    emulated_truth:
      offset_mT:
      - -1.8
      - 2.2
      scale:
      - 0.96
      - 1.05
      misalignment_deg: -2.5
      mount_offset_deg: 10.0
