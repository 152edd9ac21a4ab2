# Overrides of config/sim.yaml for the rig experiments (rig_experiments.launch.xml):
# the client needs only the left unit's wrench and the joint states; lower stream rates
# keep one rclpy subscriber well within what it can take at real_time_factor 4.
/**:
  ros__parameters:
    joint_state_rate_hz: 250.0
    wrench_rate_hz: 250.0
    imu_rate_hz: 50.0
    odom_rate_hz: 20.0
    clock_rate_hz: 250.0
