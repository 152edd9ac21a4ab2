"""One launch argument swaps the simulated plant for the hardware (on its emulators).

A client that speaks only the plant contract runs against each plant; the contract
topics it sees (names, types, roles and QoS) must be the same, and both plants must
answer its commands. `/imu/data` is not part of the HAL (any standard IMU driver
provides it on the robot), so it is compared only where both publish it.
"""
import math
import threading
import time

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tiltwing_common import qos
from tiltwing_common.launch_xml import LaunchError, load, resolve

from rostest_util import wait_for

pytestmark = pytest.mark.ros

CONTRACT = {'/wings/joint_states': ('sensor_msgs/msg/JointState', 'pub'),
            '/actuators/motor_command': ('std_msgs/msg/Float64MultiArray', 'sub'),
            '/actuators/tilt_command': ('std_msgs/msg/Float64MultiArray', 'sub')}


def contract_view(node):
    """{(topic, type, role, reliability, durability)} of the plant side of the contract."""
    seen = set()
    for topic, (typ, role) in CONTRACT.items():
        infos = (node.get_publishers_info_by_topic(topic) if role == 'pub'
                 else node.get_subscriptions_info_by_topic(topic))
        for i in infos:
            if i.node_name == 'contract_client':
                continue
            seen.add((topic, i.topic_type, role, ReliabilityPolicy(i.qos_profile.reliability).name,
                      DurabilityPolicy(i.qos_profile.durability).name))
    return seen


def drive(ros_graph, plant):
    ros_graph.launch('tiltwing_control', 'plant.launch.xml', plant=plant)
    node = ros_graph.node('contract_client')
    lock = threading.Lock()
    latest = {}

    def on_js(m):
        with lock:
            for i, name in enumerate(m.name):
                latest[name] = m.position[i]
    node.create_subscription(JointState, 'wings/joint_states', on_js, qos.SENSOR)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()
    joints = {'left_flap', 'right_flap', 'left_tilt', 'right_tilt'}
    wait_for(lambda: joints <= set(latest), 30.0, what=f'all four joints from the {plant} plant')
    target = math.radians(30)

    def tilted():
        motor.publish(Float64MultiArray(data=[0.5, 0.5]))
        tilt.publish(Float64MultiArray(data=[target, -target]))
        with lock:
            return abs(latest['left_tilt'] - target) < 0.02 and abs(latest['right_tilt'] + target) < 0.02
    wait_for(tilted, 30.0, what=f'the {plant} plant to follow the tilt command')
    wait_for(lambda: len(contract_view(node)) >= 3, 10.0, what='graph discovery')
    time.sleep(0.5)
    return contract_view(node)


def test_same_contract_on_sim_and_hal(ros_graph_factory):
    views = {}
    for plant in ('sim', 'hal'):
        with ros_graph_factory() as graph:
            views[plant] = drive(graph, plant)
            codes = graph.stop_processes()
            assert all(c == 0 for c in codes.values()), codes
    assert views['sim'] == views['hal'], views
    assert ('/wings/joint_states', 'sensor_msgs/msg/JointState', 'pub', 'BEST_EFFORT', 'VOLATILE') in views['sim']
    assert ('/actuators/motor_command', 'std_msgs/msg/Float64MultiArray', 'sub', 'RELIABLE', 'VOLATILE') in views['sim']


def test_unknown_plant_is_a_clear_error():
    with pytest.raises(LaunchError, match="package 'tiltwing_robot' not found"):
        load(resolve('tiltwing_control', 'plant.launch.xml'), {'plant': 'robot'})
