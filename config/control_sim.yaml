# Control-stack parameters that depend on the plant (flight.launch.xml loads the file of
# the chosen plant after config/control.yaml).
/**:
  ros__parameters:
    use_sim_time: true   # the simulator publishes /clock
    # The per-unit thrust model fitted to the simulated rig's throttle sweep (docs/control.md;
    # control.yaml keeps the paper's measured rig, which is what the hardware is closer to).
    unit.thrust_coeffs_n: [0.0, 0.0577, 0.2054]
    unit.lift_centre_m: 0.0714
    unit.spanwise_force_per_thrust: 0.198
