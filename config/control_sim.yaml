# Control-stack parameters that depend on the plant (flight.launch.xml loads the file of
# the chosen plant after config/control.yaml).
/**:
  ros__parameters:
    use_sim_time: true   # the simulator publishes /clock
# The mixer's unit model for the simulated plant: fitted to the simulated rig's throttle
# sweep (quadratic thrust, lift centre, spanwise force; pinned to the rig by
# test/control/test_sim_plant_config.py). control.yaml keeps the paper's measured rig
# (0.207 N linear, 90.6 mm) for the hardware. docs/control.md, "Which unit model".
/**/mode_manager:
  ros__parameters:
    unit.thrust_coeffs_n: [0.0, 0.0577, 0.2054]
    unit.lift_centre_m: 0.0714
    unit.spanwise_force_per_thrust: 0.198
