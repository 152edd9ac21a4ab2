# Parameters of tiltwing_sim/sim_node (the simulated plant). Every parameter, its unit
# and its allowed range: docs/interfaces.md. Physical parameters not listed here keep the
# defaults of tiltwing_sim.params (Table I of the paper), documented in docs/sim_model.md.
/**:
  ros__parameters:
    plant_mode: rig            # rig (body fixed, load-cell wrenches) | free (6-DOF)
    motor_model: dc            # dc (BLDC + 19x gear + friction) | ideal (constant frequency)
    ideal_frequency_hz: 10.0   # ideal drive: flapping frequency at motor command 1.0
    real_time_factor: 1.0      # simulated s per wall s; 0.0 = as fast as possible
    seed: 0
    dt_s: 0.001                # fixed integration step (docs/sim_model.md: convergence)
    wind_mps: [0.0, 0.0, 0.0]  # steady wind (rig: base_link axes; free: odom axes)
    command_timeout_s: 0.5     # no motor command for this long -> motors stop
    joint_state_rate_hz: 500.0
    wrench_rate_hz: 250.0
    imu_rate_hz: 250.0
    odom_rate_hz: 100.0
    clock_rate_hz: 250.0      # every use_sim_time node pays 0.46 ms of CPU per /clock message (docs/performance.md)
    # Free-flight take-off from the ground (docs/sim_model.md, "Ground"): with plant_mode free,
    #   body.ground_enabled: true   # ground plane + landing gear; the start pose rests on the feet
    #   body.launch_cradle: true    # held until a crank cycle's mean lift beats the weight
    # mechanism.initial_crank_rad defaults to the front stroke reversal [1.5708, 1.5708].
