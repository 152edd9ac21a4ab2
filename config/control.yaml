# Parameters of the control stack (tiltwing_control): wing_sync, mode_manager, dihedral_servo.
# Names, ranges and meanings: docs/control.md and tiltwing_control/config.py (the one table
# the nodes declare from; test/control/test_config.py keeps this file in step with it).
# SI units (rad, s, N, m); angles noted in degrees in the comments only.
/**/wing_sync:
  ros__parameters:
    left_joint: left_flap
    right_joint: right_flap
    control_rate_hz: 250.0
    status_rate_hz: 50.0
    demand_timeout_s: 0.2
    frame_id: base_link
    realtime_priority: 0        # SCHED_FIFO priority of every thread (0: normal scheduling); launch arg realtime_priority
    estimator.min_frequency_hz: 1.0                          # lowest flapping frequency tracked, Hz
    estimator.max_frequency_hz: 30.0                         # highest flapping frequency tracked, Hz
    estimator.measurement_noise_rad: 0.017453292519943295    # 1 deg; phi sensor noise (1 sigma), rad
    estimator.phase_noise_rad2_per_s: 0.05                   # phase process noise density, rad^2/s
    estimator.frequency_noise_rel: 0.08                      # frequency random walk, relative (q = rel * omega^3)
    estimator.offset_noise_rad2_per_s: 0.0001                # stroke offset process noise, rad^2/s
    estimator.amplitude_noise_rad2_per_s: 0.001              # stroke amplitude process noise, rad^2/s
    estimator.min_amplitude_rad: 0.3490658503988659          # 20 deg; smaller half-strokes count as not flapping, rad
    estimator.extremum_hysteresis_rad: 0.2617993877991494    # 15 deg; hysteresis of the reversal detector (initialisation), rad
    estimator.innovation_gate_sigma: 4.0                     # outlier gate, innovation sigmas
    estimator.outlier_skip_samples: 2                        # consecutive far-off samples skipped as outliers
    estimator.max_consecutive_rejects: 15                    # then re-initialise
    estimator.max_frequency_disagreement: 0.3                # EKF vs half-period frequency, relative (harmonic-lock guard)
    estimator.max_reject_fraction: 0.2                       # of the last 64 samples, then re-initialise
    estimator.max_gap_s: 0.1                                 # a longer gap between samples re-initialises, s
    estimator.stale_timeout_s: 0.1                           # no sample for longer: estimate invalid, s
    estimator.converged_phase_sigma_rad: 0.4363323129985824  # 25 deg; phase sigma below which the estimate is valid, rad
    estimator.freeze_band_rad: 0.0001                        # samples this close count as one repeated value (frozen sensor), rad
    estimator.freeze_window_s: 0.02                          # one value repeated this long while flapping: invalid, s
    sync.plant_gain_rad_per_s: 60.0                          # d(omega)/d(throttle) of one wing, rad/s per unit (gain design)
    sync.plant_time_constant_s: 0.012                        # wing speed time constant, s (bounds the loop bandwidth)
    sync.loop_bandwidth_hz: 2.0                              # phase-loop natural frequency, Hz (<= 0.5/(2 pi tau))
    sync.loop_damping: 1.0                                   # phase-loop damping ratio
    sync.kp_per_rad: -1.0                                    # explicit P gain, throttle per rad (-1: designed from the plant model)
    sync.ki_per_rad_s: -1.0                                  # explicit I gain, throttle per rad s (-1: designed)
    sync.kd_per_rad_per_s: -1.0                              # explicit D gain on the frequency difference (-1: none)
    sync.trim_max_acquire: 0.25                              # differential trim bound while acquiring, throttle per wing
    sync.trim_max_locked: 0.08                               # differential trim bound once locked, throttle per wing
    sync.integral_mode: relative                             # mismatch integral: 'relative' (scales with throttle) or 'absolute'
    sync.integral_zone_rad: 0.3490658503988659               # 20 deg; integrate the phase error only below this, rad
    sync.integral_steady_hz: 0.1                             # ... or while the frequency difference of the wings is below this (a steady error: a motor mismatch), Hz
    sync.lock_threshold_rad: 0.10471975511965978             # 6 deg; locked below this phase error (after the dwell), rad
    sync.unlock_threshold_rad: 0.3490658503988659            # 20 deg; unlocked above this phase error, rad
    sync.lock_dwell_cycles: 1.0                              # cycles below the lock threshold before locked
    sync.min_lock_frequency_hz: 2.0                          # no lock below this flapping frequency, Hz
    sync.roll_release_threshold: 0.02                        # cycle-averaged mixer differential (u_l-u_r)/2 that gives roll priority
    sync.roll_resume_threshold: 0.01                         # phase locking resumes below this differential
    # roll (the mixer's differential) as demanded, or as a phase-locked modulation at 2f that
    # keeps the wings in phase (docs/control.md "Roll and phase locking"; gain and phase
    # calibrated on the simulated rig by bench/calibrate_split_cycle.py)
    sync.roll_actuation: differential
    sync.split_cycle_gain: 5.0                               # amplitude per unit of (u_l-u_r)/2
    sync.split_cycle_phase_rad: 3.665191429188092            # 210 deg: p in a cos(2 psi + p)
    sync.split_cycle_max_amplitude: 0.3                      # throttle
    sync.motor_min: 0.0                                      # lowest motor command while flapping
    sync.motor_max: 1.0                                      # highest motor command
    health.weak_motor_fraction: 0.15                         # differential trim beyond this fraction of the mean demand, on one side: weak motor reported
    health.weak_motor_clear_fraction: 0.1                    # a reported weak motor clears below this fraction
    health.weak_motor_window_s: 1.0                          # the fraction must hold this long to report (and to clear), s
    health.acquire_warn_s: 2.0                               # enabled and not locked for this long: diagnostics WARN, s
    health.min_demand: 0.05                                  # the mismatch is not judged below this mean motor demand
/**/mode_manager:
  ros__parameters:
    control_rate_hz: 100.0
    wrench_timeout_s: 0.3
    default_thrust_n: 0.294   # the robot's weight (30 g): HOVER without a wrench stream holds hover thrust
    feedback_timeout_s: 0.1
    wing_stopped_rate_rad_s: 0.5
    sync_status_timeout_s: 0.5
    servo_command_timeout_s: 0.2
    frame_id: base_link
    geometry.d_y_m: 0.02                                     # lateral offset D_y of each unit centre, m (Table I)
    geometry.d_z_m: 0.03                                     # height D_z of the units above the CoM, m (Table I)
    unit.thrust_coeffs_n: [0.0, 0.207]                       # per-unit thrust T(u) = sum c_k u^k, N (fit to the rig)
    unit.lift_centre_m: 0.0906                               # xbar: lift centre along X_S (T_y = -xbar F_z), m
    unit.spanwise_force_per_thrust: 0.0                      # F_x / T of a unit (frame S)
    unit.torque_x_per_thrust_m: 0.0                          # T_x / T of a unit (asymmetry), m
    glide.pitch_limit_rad: 0.6981317007977318                # 40 deg; passive pitch limit theta_max, rad (alpha = pi/2 - theta_max - beta)
    glide.lift_at_zero_aoa_n: 0.14485714285714288            # single-wing lift at alpha = 0, reference airspeed, N (Table II fit)
    glide.lift_slope_n_per_rad: 0.06253425078284998          # d lift / d alpha, N/rad (Table II fit)
    glide.drag_at_zero_aoa_n: 0.06035619154425827            # single-wing drag at alpha = 0, N (Table II fit)
    glide.drag_slope_n_per_rad: 0.18664448570118025          # d drag / d alpha, N/rad (Table II fit)
    glide.reference_airspeed_mps: 6.0                        # airspeed of the lift/drag data, m/s
    glide.aero_centre_span_m: 0.0906                         # aerodynamic centre outboard of the unit, m
    glide.aero_centre_x_m: -0.015                            # aerodynamic centre ahead of the CoM (negative: aft), m
    mixer.motor_min_flapping: 0.15                           # lowest motor command while flapping
    mixer.motor_max: 1.0                                     # highest motor command
    mixer.tilt_limit_rad: 1.5707963267948966                 # 90 deg; stroke-plane tilt limit, rad
    mixer.directional_approach: B                            # directional flight: 'A' (body tilted, hover allocation) or 'B' (upright, stroke planes tilted)
    mixer.cruise_tilt_rad: 0.7853981633974483                # 45 deg; approach B: stroke-plane tilt at cruise, rad
    mixer.cruise_trim_moment_balanced: true                  # approach B: moments are about the cruise trim (its pitching moment taken as balanced)
    mixer.glide_trim_aoa_rad: 0.17453292519943295            # 10 deg; glide: trim angle of attack, rad
    mixer.glide_aoa_min_rad: 0.0                             # glide: lowest angle of attack, rad
    mixer.glide_aoa_max_rad: 0.4363323129985824              # 25 deg; glide: highest angle of attack, rad
    mixer.glide_airspeed_mps: 6.0                            # glide: airspeed for the effectiveness, m/s
    mixer.glide_trim_moment_balanced: true                   # glide: moments are about the aerodynamic trim
    mixer.motor_rate_per_s: 5.0                              # motor command rate limit, 1/s
    mixer.tilt_rate_rad_per_s: 6.0                           # tilt command rate limit, rad/s
    mixer.max_force_demand_n: 5.0                            # larger |force.z| demands are refused as invalid, N
    mixer.max_moment_demand_nm: 0.5                          # larger |moment| demands are refused as invalid, N m
    mixer.newton_iterations: 4                               # Gauss-Newton steps per allocation
    mixer.regularisation: 0.001                              # pull toward the trim (resolves redundancy)
    mixer.hover_priorities: [30.0, 1000.0, 1000.0, 1.0]      # hover/A axis weights [thrust, roll, pitch, yaw]; larger = yields later
    mixer.directional_b_priorities: [30.0, 1000.0, 1000.0, 1.0] # approach B axis weights [thrust, roll, pitch, yaw]
    mixer.glide_priorities: [0.0, 30.0, 1000.0, 0.0]         # glide axis weights [thrust, roll, pitch, yaw]
    modes.spin_up_s: 1.0                                     # IDLE->HOVER motor ramp, s
    modes.lock_timeout_s: 5.0                                # then wait at most this long for the PLL lock, s
    modes.directional_blend_s: 1.5                           # HOVER<->DIRECTIONAL blend, s
    modes.glide_entry_s: 1.0                                 # flapping -> GLIDE blend (motors ramp down), s
    modes.wing_stop_timeout_s: 2.0                           # then wait at most this long for the wings to stop, s
    modes.glide_exit_s: 1.0                                  # GLIDE -> HOVER spin-up blend, s
    modes.stop_s: 0.5                                        # any -> IDLE ramp, s
    modes.allow_glide_from_hover: true                       # GLIDE may be entered from HOVER
    modes.allow_glide_from_idle: false                       # GLIDE may be entered from IDLE (rig tests of the servo)
    modes.require_lock_for_directional: true                 # DIRECTIONAL needs the PLL lock
    # Tilt-servo monitor (docs/control.md "Tilt-servo monitor"; docs/safety.md): measured tilt
    # against a slew-limited servo model of the commands; stuck / slow -> pinned in the mixer.
    # On the HAL the "measured" tilt is actuator_output's own setpoint: nothing to detect there.
    tilt_monitor.enabled: true                               # compare measured tilts with the commands, pin a faulty servo
    tilt_monitor.servo_rate_rad_per_s: 10.5                  # slew of a healthy servo (micro servo 0.1 s / 60 deg), rad/s
    tilt_monitor.max_lag_s: 0.1                              # the feedback may lag the model by up to this, s
    tilt_monitor.error_threshold_rad: 0.05                   # 2.9 deg; further from the model: not following, rad
    tilt_monitor.recover_error_rad: 0.02                     # 1.1 deg; probe reached within this: follows again, rad
    tilt_monitor.detect_time_s: 0.1                          # not following this long: stuck / slow; probe window, s
    tilt_monitor.stuck_motion_rad: 0.01                      # moved less than this meanwhile: stuck (else slow), rad
    tilt_monitor.probe_period_s: 1.0                         # a faulty servo is probed this often, s
    tilt_monitor.probe_step_rad: 0.1                         # 5.7 deg; probe step toward the trim tilt, rad
/**/dihedral_servo:
  ros__parameters:
    enabled_without_mode_manager: false
    initial_dihedral_rad: [0.0, 0.0]
    default_tilt_rad: 0.6981
    initial_branch: [1, 1]
    servo.variant: improved                                  # 'improved' (friction-compensating, default) or 'paper' (P with +-10 deg deadzone)
    servo.phi_min_rad: -1.3962634015954636                   # -80 deg; lowest flapping-angle setpoint, rad
    servo.phi_max_rad: 1.3962634015954636                    # 80 deg; highest flapping-angle setpoint, rad
    servo.command_max: 0.6                                   # |motor command| limit of the improved servo
    servo.paper_kp_per_rad: 2.0                              # paper: P gain, command per rad
    servo.paper_deadzone_rad: 0.17453292519943295            # 10 deg; paper: deadzone half-width, rad
    servo.paper_command_max: 1.0                             # paper: |motor command| limit
    servo.hold_band_rad: 0.026179938779914945                # 1.5 deg; leave HOLD above this error, rad
    servo.settle_band_rad: 0.010471975511965976              # 0.6 deg; enter HOLD below this error (wing still), rad
    servo.settle_speed_rad_s: 0.3                            # still = slower than this, rad/s
    servo.position_gain_per_s: 12.0                          # speed reference per rad of error, 1/s
    servo.max_speed_rad_s: 6.0                               # speed reference cap, rad/s
    servo.braking_accel_rad_s2: 150.0                        # speed reference <= sqrt(2 a abs(e)), rad/s^2
    servo.coulomb_command: 0.11                              # command that just keeps the wing sliding (friction feed-forward)
    servo.breakaway_command: 0.15                            # first breakaway kick (static friction)
    servo.kick_ramp_per_s: 2.0                               # kick growth while stuck, 1/s
    servo.kick_max: 0.35                                     # largest kick
    servo.speed_per_command_rad_s: 260.0                     # phi_dot per unit command above the Coulomb level, rad/s
    servo.speed_gain: 0.01                                   # command per rad/s of speed error
    servo.moving_speed_rad_s: 0.2                            # speed above which the wing counts as moving (no window yet), rad/s
    servo.integral_gain_per_rad_s: 0.3                       # load integral, command per rad of speed error
    servo.integral_max: 0.4                                  # load bias limit
    servo.hold_creep_gain: 10.0                              # load bias gain while creeping in HOLD, command per rad s
    servo.estimation_window_s: 0.012                         # phi / phi_dot line-fit window, s
    servo.motion_window_s: 0.02                              # stuck = moved less than the threshold in this window, s
    servo.motion_threshold_rad: 0.010471975511965976         # 0.6 deg; motion threshold, rad
    servo.stroke_min_rad: -1.6580627893946132                # -95 deg; mechanism stroke minimum (dead point), rad
    servo.stroke_max_rad: 1.6580627893946132                 # 95 deg; mechanism stroke maximum (dead point), rad
    servo.dead_point_zone_rad: 0.13962634015954636           # 8 deg; near a dead point the crank half may change, rad
    servo.branch_check_command: 0.2                          # branch re-check: smallest command
    servo.branch_check_samples: 8                            # branch re-check: samples moving against the command
