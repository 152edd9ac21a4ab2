# Control-stack parameters that depend on the plant (flight.launch.xml loads the file of
# the chosen plant after config/control.yaml).
/**:
  ros__parameters:
    use_sim_time: true   # the simulator publishes /clock
