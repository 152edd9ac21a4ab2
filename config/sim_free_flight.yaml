# The simulated plant for closed-loop free flight through the graph (free_flight.launch.xml):
# the body 1 m up in the launch cradle above the ground and its landing gear, held level
# until a crank cycle's mean lift beats the weight (docs/sim_model.md, "Ground"), integrated
# at 0.5 ms as in the free-flight harness the flight controller was tuned in
# (test/flight/hover_harness.py; docs/flight_control.md), locked to the controllers.
/**:
  ros__parameters:
    body.ground_enabled: true
    body.launch_cradle: true
    initial_height_m: 1.0
    dt_s: 0.0005
    # The sensors' noise, as in the harness (test/flight/hover_harness.NOISE): without it the
    # simulated body is exactly symmetric and never rolls or yaws on its own.
    imu_gyro_noise_rad_s: 0.02
    joint_noise_rad: 0.0034906585039886592               # 0.2 deg
    # Lock-step to the actuator commands (tiltwing_sim.lockstep, docs/flight_control.md "Through
    # the DDS graph"): the plant waits for a late motor or tilt command instead of flying on
    # with a stale one (it does not see how late the controller upstream is).
    lockstep.enabled: true
    lockstep.max_lag_s: 0.006
