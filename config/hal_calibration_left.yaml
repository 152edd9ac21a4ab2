# Wing-angle sensor calibration, left wing, written by wing_angle_calibrate (bus: emulated).
# Loaded by the wing_angle_sensor node (parameter calibration_file).
# Made on the emulated sensor: re-run with --bus i2c on the robot.
wing_angle_calibration:
  offset_mT:
  - 2.503659972910838
  - -1.5009360509837764
  matrix:
  - - 0.01572275736233793
    - 0.0
  - - -0.0008262161569416803
    - 0.01756853650699963
  zero_offset_rad: 0.17434313241574803
  direction: 1
  info:
    created: '2026-12-14T08:11:39+00:00'
    samples: 2000
    coverage_deg: 360.0
    radius_residual: 0.0017385527761281192
    reference: truth
    before_rms_deg: 3.1457143758289656
    before_max_deg: 6.563908975719046
    after_rms_deg: 0.10500476445642153
    after_max_deg: 0.3466381244497791
    zero_offset_from: hold
    emulated_truth:
      offset_mT:
      - 2.5
      - -1.5
      scale:
      - 1.06
      - 0.95
      misalignment_deg: 3.0000000000000004
      mount_offset_deg: 10.0
