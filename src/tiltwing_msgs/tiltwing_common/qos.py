"""QoS profiles of the graph contract (docs/interfaces.md)."""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

#: High-rate sensor streams (joint states, IMU, wrenches, odometry): best effort, keep last 5.
SENSOR = qos_profile_sensor_data

#: A reader that needs every sample of a high-rate stream (the PLL on wings/joint_states):
#: the sensor-data profile's best effort (compatible with every SENSOR writer) with a
#: 50-sample reader queue, so a 50 ms stall of the process at 1 kHz delays samples instead
#: of overwriting them (depth 5 lost 2.8-4.2 % at 1 kHz on a busy machine, docs/performance.md).
SENSOR_EVERY_SAMPLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                                 reliability=ReliabilityPolicy.BEST_EFFORT,
                                 durability=DurabilityPolicy.VOLATILE)

#: Commands: every one must arrive.
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

#: Status that late joiners need (flight mode, PLL status): latched.
STATUS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
