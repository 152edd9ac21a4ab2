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

    def hold(self, throttle, tilt_rad, duration_s, wall_limit_s=60.0):
        """Keep commanding for `duration_s` of simulated time (feeds the plant's watchdog)."""
        t_end = self.sim_now() + duration_s
        wall_end = time.monotonic() + wall_limit_s
        while self.sim_now() < t_end:
            assert time.monotonic() < wall_end, 'simulated time stopped advancing (is sim_node alive?)'
            self.command(throttle, tilt_rad)
            time.sleep(0.02)

    def wait_sim(self, duration_s, wall_limit_s=60.0):
        """Let `duration_s` of simulated time pass without commanding."""
        t_end = self.sim_now() + duration_s
        wait_for(lambda: self.sim_now() >= t_end, wall_limit_s, what=f'{duration_s} s of simulated time')

    def window(self, t0, t1):
        with self.lock:
            js = [m for m in self.joints if t0 <= self.t(m.header.stamp) < t1]
            w = [m for m in self.wrench if t0 <= self.t(m.header.stamp) < t1]
        phi = np.array([m.position[0] for m in js])
        tilt = np.array([m.position[2] for m in js])
        f = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for m in w])
        return js, phi, tilt, f, w


TIMEOUT_S = 2.0  # the plant's command watchdog in these tests: room for a loaded machine


@pytest.fixture
def rig(ros_graph, tmp_path):
    overrides = tmp_path / 'watchdog.yaml'
    overrides.write_text(f'/**:\n  ros__parameters:\n    command_timeout_s: {TIMEOUT_S}\n')
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='rig', real_time_factor='3.0',
                     overrides=str(overrides))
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
    # From now on only bad commands: if any were taken, the wing would stop or NaN would show.
    for data in ([math.nan, 0.5], [0.5, 1.7], [0.3], [0.0, 0.0, 0.0]):
        c.pub_motor.publish(Float64MultiArray(data=data))
    c.pub_tilt.publish(Float64MultiArray(data=[0.0, 2.0]))
    t = c.sim_now()
    c.wait_sim(1.0)  # below the watchdog timeout: the last valid command must stay in force
    _, phi, tilt, _, _ = c.window(t, t + 1.0)
    assert np.all(np.isfinite(phi)) and np.all(np.abs(tilt) < 0.01)
    assert math.degrees(phi.max() - phi.min()) > 150.0, 'the last valid command must stay in force'
    log = wait_for(lambda: (lambda s: s if "allowed range [-1.5708, 1.5708]" in s else None)(
        graph.output('sim')), 10.0, what='the tilt rejection in the sim log')
    assert "data[0] (left)' = nan is not finite" in log
    assert "data[1] (right)' = 1.7 is out of range; allowed range [-1, 1]" in log
    assert "field 'data' has 1 element(s); expected exactly 2" in log


def test_watchdog_stops_motors_without_commands(rig):
    graph, c = rig
    c.hold(0.9, 0.0, 1.5)
    t_stop = c.sim_now()
    # No more commands: after command_timeout_s the motors stop and the wing comes to rest.
    c.wait_sim(TIMEOUT_S + 2.5)
    js, phi, _, _, _ = c.window(t_stop + TIMEOUT_S + 1.5, t_stop + TIMEOUT_S + 2.5)
    assert len(js) > 10
    assert math.degrees(phi.max() - phi.min()) < 5.0, 'the wing must stop after the command timeout'
    assert f'no motor command for {TIMEOUT_S} s: motors stopped' in graph.output('sim')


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


def _sim_argv(*params):
    import sys
    from tiltwing_common.launch_xml import NodeAction
    exe = NodeAction('tiltwing_sim', 'sim_node').executable_path()
    argv = [sys.executable, exe, '--ros-args']
    for p in params:
        argv += ['-p', p]
    return argv


@pytest.mark.parametrize('param, needle', [
    ('joint_state_rate_hz:=300.0', "'joint_state_rate_hz' = 300 Hz is not 1/(N dt_s)"),
    ('plant_mode:=orbit', "parameter 'plant_mode' = 'orbit': allowed one of 'rig', 'free'"),
    ('dt_s:=0.5', "'dt_s'"),
])
def test_bad_startup_parameters_exit_2_naming_the_key(ros_graph, param, needle):
    p = ros_graph.run('sim', _sim_argv(param))
    wait_for(lambda: p.returncode is not None, 30.0, what='sim_node to refuse its parameters')
    assert p.returncode == 2
    assert needle in ros_graph.output('sim')


def test_integer_real_time_factor_means_as_fast_as_possible(ros_graph):
    """`real_time_factor:=0` (an INTEGER on the command line) is accepted for the double."""
    ros_graph.run('sim', _sim_argv('real_time_factor:=0', 'plant_mode:=rig'))
    client = PlantClient(ros_graph)
    ros_graph.spin()
    wait_for(lambda: client.sim_now() > 2.0, 30.0, what='2 s of simulated time')
    assert ros_graph.stop_processes() == {'sim': 0}


def test_free_take_off_from_the_ground_over_dds(ros_graph, tmp_path):
    """Issue 5's take-off set-up: wings parked at the reversal, resting on the landing gear in
    the launch cradle; a hover-throttle command lifts the body off."""
    from nav_msgs.msg import Odometry
    overrides = tmp_path / 'ground.yaml'
    overrides.write_text('/**:\n  ros__parameters:\n    body:\n      ground_enabled: true\n      launch_cradle: true\n')
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='free', real_time_factor='2.0',
                     overrides=str(overrides))
    client = PlantClient(ros_graph)
    odom = []
    client.node.create_subscription(Odometry, 'sim/odom', odom.append, qos.SENSOR)
    ros_graph.spin()
    wait_for(lambda: len(odom) > 5 and len(client.joints) > 5, 30.0, what='sim/odom and joint states')
    z_rest = odom[0].pose.pose.position.z
    assert z_rest == pytest.approx(0.045 - 0.03 * 9.80665 / (4 * 200.0), abs=1e-5)   # on its feet
    assert client.joints[0].position[0] == pytest.approx(math.radians(95.0), abs=1e-3)  # parked at the reversal
    client.hold(0.85, 0.0, 0.3)
    assert max(m.pose.pose.position.z for m in odom) > z_rest + 0.01


def test_lockstep_holds_the_plant_while_the_commands_stall(ros_graph):
    """`lockstep.enabled`: while a live command stream falls behind, the plant waits for it (at
    most its period + lockstep.max_lag_s of simulated time past its last command); a stream
    silent for lockstep.stream_timeout_s of wall time no longer holds it."""
    ros_graph.run('sim', _sim_argv('plant_mode:=rig', 'real_time_factor:=1.0', 'lockstep.enabled:=true',
                                   'lockstep.max_lag_s:=0.006', 'lockstep.stream_timeout_s:=1.5',
                                   'command_timeout_s:=5.0'))
    client = PlantClient(ros_graph)
    ros_graph.spin()
    wait_for(lambda: client.joints, 30.0, what='joint states from sim_node')
    for _ in range(50):                          # a steady stream: 50 Hz of wall (and simulated) time
        client.command(0.3, 0.0)
        time.sleep(0.02)
    t_stall = client.sim_now()
    time.sleep(0.8)                              # the controller stalls for 0.8 s (< the stream timeout)
    held = client.sim_now() - t_stall
    time.sleep(1.5)                              # ... and then stays silent past the timeout
    released = client.sim_now() - t_stall
    print(f'\nlock-step: plant advanced {1e3 * held:.1f} ms in a 0.8 s stall, {released:.2f} s after the timeout')
    assert held < 0.02 + 0.006 + 0.01, held      # one period + the lag (+ a joint-state period and jitter)
    assert released > 0.5, released
    assert ros_graph.stop_processes() == {'sim': 0}


def test_lockstep_lag_shorter_than_a_clock_period_is_refused(ros_graph):
    p = ros_graph.run('sim', _sim_argv('plant_mode:=rig', 'lockstep.enabled:=true', 'lockstep.max_lag_s:=0.001'))
    wait_for(lambda: p.returncode is not None, 30.0, what='sim_node to refuse its lock-step lag')
    assert p.returncode == 2
    assert "'lockstep.max_lag_s' = 0.001 s is shorter than one /clock period" in ros_graph.output('sim')


def test_without_lockstep_the_plant_runs_on_through_a_command_stall(ros_graph):
    ros_graph.run('sim', _sim_argv('plant_mode:=rig', 'real_time_factor:=1.0', 'command_timeout_s:=5.0'))
    client = PlantClient(ros_graph)
    ros_graph.spin()
    wait_for(lambda: client.joints, 30.0, what='joint states from sim_node')
    for _ in range(25):
        client.command(0.3, 0.0)
        time.sleep(0.02)
    t_stall = client.sim_now()
    time.sleep(0.8)
    assert client.sim_now() - t_stall > 0.3
    assert ros_graph.stop_processes() == {'sim': 0}
