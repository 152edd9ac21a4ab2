# The simulated plant for closed-loop free flight through the graph (free_flight.launch.xml):
# the body 1 m up in the launch cradle above the ground and its landing gear, held level
# until a crank cycle's mean lift beats the weight (docs/sim_model.md, "Ground"), integrated
# at 0.5 ms as in the free-flight harness the flight controller was tuned in
# (test/flight/hover_harness.py; docs/flight_control.md).
/**:
  ros__parameters:
    body.ground_enabled: true
    body.launch_cradle: true
    initial_height_m: 1.0
    dt_s: 0.0005
