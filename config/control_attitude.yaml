# Parameters of the flight controller (tiltwing_control attitude_controller): cascaded attitude
# and rate loops, altitude and horizontal hold. Names, units, ranges: docs/flight_control.md and
# tiltwing_control/attitude.py (the one table the node declares from; test/flight/test_attitude.py
# keeps this file in step with it). SI units (rad, s, N, m, kg); degrees only in comments.
# flight.launch.xml loads it, then config/control_<plant>.yaml (use_sim_time).
/**/attitude_controller:
  ros__parameters:
    control_rate_hz: 100.0
    odom_topic: sim/odom                 # hardware: the mocap / VIO odometry topic
    frame_id: base_link
    odom_frame: odom
    vehicle.mass_kg: 0.03                                  # vehicle mass (Table I: 30 g), kg
    vehicle.inertia_kgm2: [2.99e-05, 2.54e-05, 1.72e-05]   # principal inertia [Ixx, Iyy, Izz] about the CoM, kg m^2
    vehicle.gravity_mps2: 9.80665                          # gravitational acceleration, m/s^2
    filter.kind: cycle_average                             # 'cycle_average' (mean over one flapping period), 'notch' (notches at k f) or 'none'
    filter.nominal_frequency_hz: 10.0                      # flapping frequency until wing_sync reports one, Hz
    filter.min_frequency_hz: 4.0                           # lowest flapping frequency the filters follow, Hz
    filter.max_frequency_hz: 30.0                          # highest flapping frequency the filters follow, Hz
    filter.frequency_timeout_s: 0.5                        # an older wing_sync frequency is replaced by the nominal one, s
    filter.notch_q: 2.0                                    # 'notch': quality factor of each notch
    filter.notch_harmonics: 3                              # 'notch': notches at f, 2f, ... n f
    filter.lowpass_hz: 0.0                                 # extra first-order low-pass after the notches, Hz (0: off)
    filter.derivative_tau_s: 0.0                           # low-pass of the rate derivative (D term), s (0: none)
    filter.raw_weight: [1.0, 0.0, 0.0]                     # roll on the raw IMU sample (little intra-cycle roll), pitch/yaw on the cycle average
    filter.raw_window_cycles: 0.25                         # raw share: mean over a quarter period (the event-driven graph needs its ~12 ms)
    # Gains from the free-flight identification (bench/identify_free_flight.py, docs/flight_control.md
    # "Hover design"), retuned for the event-driven graph (session 4): with the mixer's hover slopes
    # they give antisymmetric tilt = 0.3 rad per rad of roll + 0.01 s x roll rate, symmetric tilt =
    # -(0.28 pitch + 0.023 s x pitch rate), split-cycle differential = 0.0063 per rad of yaw +
    # 0.0032 s x yaw rate (yaw acts through the roll loop, so it must be the slower loop; session 5
    # raised the yaw rate P 8 -> 11 for the latency margin, docs/flight_control.md "Session 5").
    attitude.kp_per_s: [30.0, 12.0, 2.0]                   # attitude loop gain [roll, pitch, yaw]: rate setpoint per rad of error, 1/s
    attitude.max_rate_rad_s: [50.0, 20.0, 1.0]             # rate setpoint limit [roll, pitch, yaw], rad/s (yaw: turns at <= 1 rad/s)
    rate.kp_per_s: [9.0, 8.0, 11.0]                        # rate loop P [roll, pitch, yaw]: angular acceleration per rad/s of error, 1/s
    rate.ki_per_s2: [9.0, 0.0, 0.0]                        # rate loop I [roll, pitch, yaw], 1/s^2
    rate.kd: [0.0, 0.0, 0.0]                               # rate loop D on the measured angular acceleration [roll, pitch, yaw], -
    rate.torque_limit_nm: [0.01, 0.004, 0.01]              # moment demand limit [roll, pitch, yaw], N m
    rate.integral_limit_nm: [0.003, 0.002, 0.004]          # limit of the integral part [roll, pitch, yaw], N m
    # roll loop -> the mixer's yaw channel (antisymmetric tilt rolls the free body fast), yaw loop ->
    # its roll channel with a minus (the split-cycle differential yaws it through the roll loop)
    rate.output_matrix: [0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]
    altitude.kp_per_s: 1.5                                 # climb-rate setpoint per m of altitude error, 1/s
    altitude.velocity_kp_per_s: 4.0                        # vertical acceleration per m/s of climb-rate error, 1/s
    altitude.velocity_ki_per_s2: 2.0                       # integral of the climb-rate error (learns the thrust trim), 1/s^2
    altitude.max_climb_mps: 0.5                            # climb-rate limit, m/s
    altitude.max_sink_mps: 0.5                             # sink-rate limit, m/s
    altitude.max_accel_mps2: 4.0                           # vertical acceleration demand limit, m/s^2
    altitude.integral_limit_mps2: 3.0                      # limit of the altitude integral, m/s^2
    altitude.thrust_min_n: 0.0                             # lowest collective thrust demand, N
    altitude.thrust_max_n: 0.5                             # highest collective thrust demand, N
    altitude.max_tilt_compensation_rad: 0.7853981633974483 # 45 deg; thrust is divided by cos(tilt) up to this tilt, rad
    horizontal.kp_per_s: 0.8                               # velocity setpoint per m of position error, 1/s
    horizontal.velocity_kp_per_s: 5.0                      # horizontal acceleration per m/s of velocity error, 1/s
    horizontal.velocity_ki_per_s2: 0.5                     # integral of the velocity error, 1/s^2
    horizontal.max_speed_mps: 1.0                          # horizontal speed setpoint limit, m/s
    horizontal.max_accel_mps2: 2.0                         # horizontal acceleration demand limit, m/s^2
    horizontal.integral_limit_mps2: 1.0                    # limit of the horizontal integral, m/s^2
    horizontal.max_tilt_rad: 0.2617993877991494            # 15 deg; tilt limit of the attitude setpoint (also of control/attitude_setpoint), rad
    modes.takeoff_height_m: 0.0                            # take-off: hold this far above the altitude where control starts, m
    modes.spin_up_hold_s: 0.1                              # no moment demands this long after IDLE -> HOVER starts (mixer blend), s
    modes.max_yaw_rate_setpoint_rad_s: 1.0                 # largest yaw rate accepted on control/velocity_setpoint, rad/s
    modes.setpoint_timeout_s: 0.5                          # velocity / tilted attitude setpoints expire after this, s
    modes.directional_approach: B                          # must match the mode manager's mixer.directional_approach
    modes.cruise_tilt_rad: 0.7853981633974483              # 45 deg; must match the mode manager's mixer.cruise_tilt_rad, rad
    modes.directional_blend_s: 1.5                         # must match the mode manager's modes.directional_blend_s, s
    modes.glide_pitch_rad: 0.0                             # attitude setpoint pitch in GLIDE (REP-103: + nose down), rad
    modes.unallocated_threshold: 0.05                      # unallocated moment (fraction of its limit) that stops the integral
    modes.imu_timeout_s: 0.1                               # no IMU sample for this long: no demand (the mode manager falls back), s
    modes.odometry_timeout_s: 0.3                          # no odometry for this long: outer loops off (level, weight thrust), s
