# Parameters of actuator_output (tiltwing_hal): PCA9685 ESC and tilt-servo PWM.
# Pulse mapping and the measured oscillator frequency; how to measure them: docs/hal.md.
/**/actuator_output:
  ros__parameters:
    i2c_bus: 1
    i2c_address: 64                 # 0x40
    i2c_clock_hz: 400000.0
    # Measured oscillator of *this* board's PCA9685 (nominal 25 MHz, parts differ by
    # several %). Re-measure per board: docs/hal.md "Calibrating the PCA9685 oscillator".
    oscillator_hz: 25000000.0
    pwm_frequency_hz: 50.0
    update_rate_hz: 100.0
    command_timeout_s: 0.25
    arm_time_s: 2.0
    motor_limit: 1.0
    motor_rate_per_s: 8.0
    tilt_limit_rad: 1.5707963267948966
    tilt_rate_rad_s: 8.0
    failsafe_latch: false
    publish_tilt_joint_states: true   # left_tilt/right_tilt = the setpoints sent (no servo feedback)
    base_frame: base_link
    esc:
      bidirectional: true
      neutral_us: 1500.0
      forward_start_us: 1540.0
      forward_max_us: 2000.0
      reverse_start_us: 1460.0
      reverse_max_us: 1000.0
      deadband: 0.02
      left:
        channel: 0
        reverse: false
      right:
        channel: 1
        reverse: false
    servo:
      min_us: 900.0
      max_us: 2100.0
      left:
        channel: 2
        pulse_at_minus90_us: 1000.0
        pulse_at_0_us: 1500.0
        pulse_at_plus90_us: 2000.0
        direction: 1
      right:
        channel: 3
        pulse_at_minus90_us: 1000.0
        pulse_at_0_us: 1500.0
        pulse_at_plus90_us: 2000.0
        direction: -1               # mounted mirrored: positive β still tilts thrust forward
