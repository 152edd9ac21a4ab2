"""dihedral_servo takes the full-rate wing angles only while it is enabled (GLIDE), and then
commands from them; disabled it neither subscribes nor commands."""
import sys

import pytest

from rostest_util import wait_for

pytestmark = pytest.mark.ros

from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Bool, Float64MultiArray  # noqa: E402
from tiltwing_common import qos  # noqa: E402


def test_wing_angles_are_subscribed_only_while_the_servo_is_enabled(ros_graph):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    ctl = get_package_share_directory('tiltwing_control')
    exe = f"{get_package_prefix('tiltwing_control')}/lib/tiltwing_control/dihedral_servo"
    proc = ros_graph.run('dihedral_servo', [sys.executable, exe, '--ros-args', '--params-file',
                                            f'{ctl}/config/control.yaml'])
    node = ros_graph.node('servo_probe')
    js = node.create_publisher(JointState, 'wings/joint_states', qos.SENSOR)
    enable = node.create_publisher(Bool, 'glide/servo_enable', qos.COMMAND)
    got = []
    node.create_subscription(Float64MultiArray, 'glide/servo_motor_command', lambda m: got.append(list(m.data)),
                             qos.COMMAND)
    ros_graph.spin()

    def servo_subscribed():
        return any(i.node_name == 'dihedral_servo' for i in node.get_subscriptions_info_by_topic('/wings/joint_states'))

    wait_for(lambda: enable.get_subscription_count() > 0, 60, what='dihedral_servo up')
    assert not servo_subscribed()

    def sample(phi):
        m = JointState(name=['left_flap', 'right_flap', 'left_tilt', 'right_tilt'], position=[phi, -phi, 0.7, 0.7])
        m.header.stamp = node.get_clock().now().to_msg()
        js.publish(m)
    for _ in range(20):
        sample(0.3)
    assert not got        # disabled: no command from samples
    enable.publish(Bool(data=True))
    wait_for(servo_subscribed, 30, what='the servo subscribing wings/joint_states')

    def commanded():
        sample(0.3)
        return any(c != [0.0, 0.0] for c in got)
    wait_for(commanded, 30, what='servo commands from the samples')
    enable.publish(Bool(data=False))
    wait_for(lambda: not servo_subscribed(), 30, what='the subscription gone again')
    assert proc.returncode is None, proc.output()
