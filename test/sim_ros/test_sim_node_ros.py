"""sim_node as a real process over real DDS, driven by a client that speaks only the contract."""
import math
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from tiltwing_common import qos

from rostest_util import wait_for

pytestmark = pytest.mark.ros


class PlantClient:
    """Commands the plant and records what it publishes, stamped with simulated time."""

    def __init__(self, graph):
        self.node = graph.node('plant_client')
        self.lock = threading.Lock()
        self.joints, self.wrench, self.clock, self.imu = [], [], [], []
        n = self.node
        self.pub_motor = n.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
        self.pub_tilt = n.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
        n.create_subscription(JointState, 'wings/joint_states', self._on_js, qos.SENSOR)
        n.create_subscription(WrenchStamped, 'sim/wing_wrench/left', self._on_w, qos.SENSOR)
        n.create_subscription(Clock, '/clock', lambda m: self._add(self.clock, m), 10)
        n.create_subscription(Imu, 'imu/data', lambda m: self._add(self.imu, m), qos.SENSOR)

    @staticmethod
    def t(stamp):
        return stamp.sec + stamp.nanosec * 1e-9

    def _add(self, lst, m):
        with self.lock:
            lst.append(m)

    def _on_js(self, m):
        self._add(self.joints, m)

    def _on_w(self, m):
        self._add(self.wrench, m)

    def command(self, throttle, tilt_rad):
        self.pub_motor.publish(Float64MultiArray(data=[throttle, throttle]))
        self.pub_tilt.publish(Float64MultiArray(data=[tilt_rad, tilt_rad]))

    def sim_now(self):
        with self.lock:
            return self.t(self.joints[-1].header.stamp) if self.joints else 0.0

    def hold(self, throttle, tilt_rad, duration_s):
        """Keep commanding for `duration_s` of simulated time (feeds the plant's watchdog)."""
        t_end = self.sim_now() + duration_s
        while self.sim_now() < t_end:
            self.command(throttle, tilt_rad)
            time.sleep(0.05)

    def window(self, t0, t1):
        with self.lock:
            js = [m for m in self.joints if t0 <= self.t(m.header.stamp) < t1]
            w = [m for m in self.wrench if t0 <= self.t(m.header.stamp) < t1]
        phi = np.array([m.position[0] for m in js])
        tilt = np.array([m.position[2] for m in js])
        f = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in w])
        return js, phi, tilt, f, w


@pytest.fixture
def rig(ros_graph):
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='rig', real_time_factor='3.0')
    client = PlantClient(ros_graph)
    ros_graph.spin()
    wait_for(lambda: client.joints and client.wrench, 30.0, what='joint states and wrenches from sim_node')
    return ros_graph, client


def test_flaps_and_vectors_thrust_over_dds(rig):
    graph, c = rig
    first = c.joints[-1]
    assert list(first.name) == ['left_flap', 'right_flap', 'left_tilt', 'right_tilt']
    assert c.wrench[-1].header.frame_id == 'left_unit'

    c.hold(0.9, 0.0, 2.0)
    t = c.sim_now()
    c.hold(0.9, 0.0, 1.5)
    js, phi, tilt, f, _ = c.window(t, t + 1.5)
    assert len(js) > 100 and len(f) > 100
    assert math.degrees(phi.max() - phi.min()) > 150.0, 'the wing must sweep its ~190 deg stroke'
    assert np.all(np.abs(tilt) < 0.01)
    lift = f[:, 2].mean()
    assert 0.1 < lift < 0.4, f'cycle-averaged lift {lift:.3f} N at 90 % throttle'

    # Tilt both units forward by 45 deg: the left unit's thrust turns toward -Y_S (paper's sign).
    c.hold(0.9, math.radians(45), 1.5)
    t = c.sim_now()
    c.hold(0.9, math.radians(45), 1.5)
    _, _, tilt, f, _ = c.window(t, t + 1.5)
    assert tilt.mean() == pytest.approx(math.radians(45), abs=0.02)
    fy, fz = f[:, 1].mean(), f[:, 2].mean()
    assert fy < -0.05 and fz > 0.05
    assert math.hypot(fy, fz) == pytest.approx(lift, rel=0.15)

    stamps = [c.t(m.clock) for m in c.clock]
    assert len(stamps) > 100 and np.all(np.diff(stamps) > 0), '/clock must advance monotonically'


def test_bad_commands_are_rejected_and_named(rig):
    graph, c = rig
    c.hold(0.8, 0.0, 1.5)
    bad = [[math.nan, 0.5], [0.5, 1.7], [0.3]]
    for data in bad:
        c.pub_motor.publish(Float64MultiArray(data=data))
    c.pub_tilt.publish(Float64MultiArray(data=[0.0, 2.0]))
    t = c.sim_now()
    c.hold(0.8, 0.0, 1.0)
    _, phi, _, _, _ = c.window(t, t + 1.0)
    assert math.degrees(phi.max() - phi.min()) > 150.0, 'the last valid command must stay in force'
    log = wait_for(lambda: (lambda s: s if "allowed range [-1.5708, 1.5708]" in s else None)(
        graph.output('sim')), 10.0, what='the tilt rejection in the sim log')
    assert "data[0] (left)' = nan is not finite" in log
    assert "data[1] (right)' = 1.7 is out of range; allowed range [-1, 1]" in log


def test_watchdog_stops_motors_without_commands(rig):
    graph, c = rig
    c.hold(0.9, 0.0, 1.5)
    t_stop = c.sim_now()
    # No more commands: after command_timeout_s (0.5 s) the motors stop and the wing comes to rest.
    wait_for(lambda: c.sim_now() > t_stop + 3.0, 30.0, what='3 s of simulated time')
    js, phi, _, _, _ = c.window(t_stop + 2.0, t_stop + 3.0)
    assert len(js) > 10
    assert math.degrees(phi.max() - phi.min()) < 5.0, 'the wing must stop after the command timeout'
    assert 'no motor command for 0.5 s: motors stopped' in graph.output('sim')


def test_clean_exit(rig):
    graph, _ = rig
    codes = graph.stop_processes()
    assert codes == {'sim': 0}, graph.output('sim')


def test_free_mode_falls_under_gravity_with_motors_off(ros_graph, tmp_path):
    from nav_msgs.msg import Odometry
    # Aerodynamics off through the launch file's overrides argument: a pure ballistic check.
    overrides = tmp_path / 'no_aero.yaml'
    overrides.write_text('/**:\n  ros__parameters:\n    aero: false\n')
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='free', real_time_factor='2.0',
                     overrides=str(overrides))
    node = ros_graph.node('odom_client')
    odom = []
    node.create_subscription(Odometry, 'sim/odom', odom.append, qos.SENSOR)
    ros_graph.spin()
    wait_for(lambda: len(odom) > 5, 30.0, what='sim/odom')
    t0 = PlantClient.t(odom[0].header.stamp)
    wait_for(lambda: PlantClient.t(odom[-1].header.stamp) > t0 + 0.5, 30.0, what='0.5 s of free fall')
    samples = list(odom)
    assert samples[-1].header.frame_id == 'odom' and samples[-1].child_frame_id == 'base_link'
    t = np.array([PlantClient.t(m.header.stamp) for m in samples])
    z = np.array([m.pose.pose.position.z for m in samples])
    sel = t <= t0 + 0.5
    # Fitted vertical acceleration of the body, wings still: -g (REP-103: z up).
    acc = 2.0 * np.polyfit(t[sel] - t[sel][0], z[sel], 2)[0]
    assert acc == pytest.approx(-9.81, rel=0.05)
