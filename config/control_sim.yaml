# Control-stack parameters that depend on the plant (flight.launch.xml loads the file of
# the chosen plant after config/control.yaml).
/**:
  ros__parameters:
    use_sim_time: true   # the simulator publishes /clock
    # The per-unit thrust model fitted to the simulated rig's throttle sweep (docs/control.md;
    # control.yaml keeps the paper's measured rig, which is what the hardware is closer to).
