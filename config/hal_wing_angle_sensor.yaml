# Parameters of the two wing_angle_sensor instances (tiltwing_hal). One TLE493D-A2B6
# per wing; see docs/hal.md. The launch file (tiltwing_hal hal.launch.xml) names the
# nodes left_wing_angle_sensor / right_wing_angle_sensor and passes bus:= and the
# calibration files (config/hal_calibration_{left,right}.yaml).
/**/left_wing_angle_sensor:
  ros__parameters:
    joint_name: left_flap
    side: left
    base_frame: base_link
    i2c_bus: 1
    i2c_address: 53            # 0x35, the A2B6's default (A0)
    i2c_clock_hz: 1000000.0    # set the adapter to 1 MHz (Fast-mode Plus); 400 kHz also sustains 1 kHz
    sensor_mode: master_controlled
    rate_hz: 1000.0
    busy_wait_us: 300.0
    realtime_priority: 0       # 50 on the robot (root or CAP_SYS_NICE): p99 jitter << 200 µs
    max_retries: 2
    stale_after_failures: 10
    stale_timeout_s: 0.05
    stuck_frame_limit: 8
    velocity_window: 4
    field_every_n: 10
    diagnostics_period_s: 1.0
    emulated_trajectory: flapping
    emulated_frequency_hz: 10.0
    emulated_amplitude_rad: 1.6406   # 94°: the paper's 188° stroke
    emulated_noise_mT: 0.1
/**/right_wing_angle_sensor:
  ros__parameters:
    joint_name: right_flap
    side: right
    base_frame: base_link
    i2c_bus: 1
    i2c_address: 34            # 0x22 (A1 variant): both wings can share one bus
    i2c_clock_hz: 1000000.0
    sensor_mode: master_controlled
    rate_hz: 1000.0
    busy_wait_us: 300.0
    realtime_priority: 0       # 50 on the robot (root or CAP_SYS_NICE): p99 jitter << 200 µs
    max_retries: 2
    stale_after_failures: 10
    stale_timeout_s: 0.05
    stuck_frame_limit: 8
    velocity_window: 4
    field_every_n: 10
    diagnostics_period_s: 1.0
    emulated_trajectory: flapping
    emulated_frequency_hz: 10.0
    emulated_amplitude_rad: 1.6406
    emulated_noise_mT: 0.1
