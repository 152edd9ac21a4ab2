"""QoS profiles of the graph contract (docs/interfaces.md)."""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

#: High-rate sensor streams (joint states, IMU, wrenches, odometry): best effort, keep last 5.
SENSOR = qos_profile_sensor_data

#: Commands: every one must arrive.
COMMAND = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)

#: Status that late joiners need (flight mode, PLL status): latched.
STATUS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
