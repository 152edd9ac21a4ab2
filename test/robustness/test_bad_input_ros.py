"""Property-based bad commands over DDS against one running plant of each kind.

hypothesis draws a bounded, derandomised set of malformed actuator commands (NaN, ±inf,
wrong lengths, out of range); each is published to a running node, and the test checks
what the plant then does: every one is counted as rejected (none taken in silently), the
rejection is logged naming the field and the allowed range, and the commanded actuator
state (sim: the plant's joint states and odometry; HAL: the servo setpoints and the
emulated PCA9685's output pulses) never takes an invalid value.
"""
import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from robustness.robust_util import Recorder, exe, share
from rostest_util import wait_for

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from tiltwing_common import qos  # noqa: E402

N_EXAMPLES = 20   # per topic: a bounded set over DDS (the pure cores get hundreds)
EXAMPLES = settings(max_examples=N_EXAMPLES, derandomize=True, deadline=None, database=None,
                    suppress_health_check=list(HealthCheck))

edge = st.sampled_from([math.nan, math.inf, -math.inf, 1.0 + 1e-6, -2.0, 1e300, math.pi / 2 + 1e-3])
anyf = st.one_of(st.floats(allow_nan=True, allow_infinity=True), edge)


def bad_commands(limit):
    """[left, right] commands that must be refused: wrong length, or a bad element."""
    wrong_length = st.lists(st.floats(-limit, limit), min_size=0, max_size=6).filter(lambda v: len(v) != 2)
    bad_element = st.tuples(st.floats(-limit, limit), st.one_of(edge, anyf), st.booleans()).map(
        lambda t: [t[1], t[0]] if t[2] else [t[0], t[1]]).filter(
        lambda v: not all(math.isfinite(x) and abs(x) <= limit for x in v))
    return st.one_of(wrong_length, bad_element)


def send_all(pub, limit, sent):
    """Publish every drawn example (spaced, so a reliable keep-last-10 queue never drops)."""
    @EXAMPLES
    @given(data=bad_commands(limit))
    def one(data):
        pub.publish(Float64MultiArray(data=data))
        sent.append(list(data))
        time.sleep(0.03)
    one()


def diag_value(rec, name_part, key):
    for arr in reversed(rec.snapshot()):
        for s in arr.status:
            if name_part in s.name:
                v = {kv.key: kv.value for kv in s.values}
                if key in v:
                    return v[key]
    return None


def rejection_lines(log, topic):
    return [ln for ln in log.splitlines() if f'{topic}: rejected (' in ln]


def test_sim_node_refuses_every_bad_command_and_its_state_stays_valid(ros_graph, tmp_path):
    overrides = tmp_path / 'watchdog.yaml'
    overrides.write_text('/**:\n  ros__parameters:\n    command_timeout_s: 30.0\n')
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='rig', real_time_factor='2.0',
                     overrides=str(overrides))
    node = ros_graph.node('bad_input_client')
    js, odom, diag = Recorder(), Recorder(), Recorder()
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(Odometry, 'sim/odom', odom, qos.SENSOR)
    node.create_subscription(DiagnosticArray, '/diagnostics', diag, 10)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()
    wait_for(lambda: js.snapshot() and motor.get_subscription_count() and tilt.get_subscription_count(),
             30, what='sim_node up and subscribed')
    good_tilt = [0.4, -0.3]
    motor.publish(Float64MultiArray(data=[0.7, 0.7]))
    tilt.publish(Float64MultiArray(data=good_tilt))
    wait_for(lambda: js.snapshot()[-1].position[2] > 0.39, 30, what='the valid tilt command to take effect')
    js.clear()
    sent = []
    send_all(motor, 1.0, sent)
    n_motor = len(sent)
    send_all(tilt, math.pi / 2, sent)
    assert n_motor == N_EXAMPLES and len(sent) == 2 * N_EXAMPLES
    wait_for(lambda: diag_value(diag, 'sim: plant', 'rejected_commands') == str(len(sent)), 30,
             what=f'all {len(sent)} bad commands counted as rejected')
    t_end = js.snapshot()[-1].header.stamp.sec + 1.0
    wait_for(lambda: js.snapshot()[-1].header.stamp.sec >= t_end, 30, what='one more simulated second')
    # the plant: finite everywhere, tilts within the servo range and still where the valid command put them
    states = js.snapshot()
    pos = np.array([m.position for m in states])
    vel = np.array([m.velocity for m in states])
    assert np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
    assert np.all(np.abs(pos[:, 2:]) <= math.pi / 2)
    assert pos[-1, 2:] == pytest.approx(good_tilt, abs=0.01)
    assert np.ptp(pos[:, 0]) > math.radians(150), 'the last valid motor command must stay in force'
    for m in odom.snapshot():
        p, q = m.pose.pose.position, m.pose.pose.orientation
        assert all(math.isfinite(v) for v in (p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    # the log names the field and the allowed range (or the expected length), per topic
    log = ros_graph.output('sim')
    for topic, lim in (('actuators/motor_command', '[-1, 1]'), ('actuators/tilt_command', '[-1.5708, 1.5708]')):
        lines = rejection_lines(log, topic)
        assert lines, (topic, log[-3000:])
        for ln in lines:
            assert "field 'data" in ln, ln
            assert f'allowed range {lim}' in ln or 'expected exactly 2' in ln, ln
    assert ros_graph.group.procs[0].returncode is None


def test_hal_actuator_output_refuses_every_bad_command_registers_stay_valid(ros_graph):
    ros_graph.run('actuator_output', exe('tiltwing_hal', 'actuator_output') + [
        '--ros-args', '--params-file', f"{share('tiltwing_hal')}/config/hal_actuator_output.yaml",
        '-p', 'bus:=emulated', '-p', 'arm_time_s:=0.2', '-p', 'command_timeout_s:=10.0'])
    node = ros_graph.node('hal_bad_input_client')
    js, diag = Recorder(), Recorder()
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(DiagnosticArray, '/diagnostics', diag, 10)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()
    good_tilt = [0.3, -0.3]

    def armed_and_tilted():
        motor.publish(Float64MultiArray(data=[0.4, 0.4]))
        tilt.publish(Float64MultiArray(data=good_tilt))
        s = js.snapshot()
        return (diag_value(diag, 'actuator_output', 'state') == 'armed' and s
                and list(s[-1].position) == pytest.approx(good_tilt, abs=1e-6))
    wait_for(armed_and_tilted, 30, what='actuator_output armed with the valid tilts')
    js.clear()
    diag.clear()
    sent = []
    send_all(motor, 1.0, sent)
    send_all(tilt, math.pi / 2, sent)
    n_len = sum(1 for v in sent if len(v) != 2)

    def all_counted():
        total = 0
        for k in ('motor_command.data (length)', 'motor_command.data (value)',
                  'tilt_command.data (length)', 'tilt_command.data (value)'):
            v = diag_value(diag, 'actuator_output', f'rejected.{k}')
            total += int(v) if v is not None else 0
        return total == len(sent)
    wait_for(all_counted, 30, what=f'all {len(sent)} bad commands counted as rejected')
    # the servo setpoints sent to the chip: finite, within the tilt limit, never moved by a bad command
    tilts = np.array([m.position for m in js.snapshot()])
    assert len(tilts) > 10 and np.all(np.isfinite(tilts)) and np.all(np.abs(tilts) <= math.pi / 2)
    assert np.all(np.abs(tilts - good_tilt) < 1e-6)
    # the emulated chip's own output registers, as read back by the node each diagnostics period
    for arr in diag.snapshot():
        for s in arr.status:
            v = {kv.key: kv.value for kv in s.values}
            for ch in range(4):
                key = f'emulated_output_us.ch{ch}'
                if key in v:
                    us = float(v[key])
                    assert math.isfinite(us) and 900.0 / 1.03 <= us <= 2100.0 / 1.03 + 1.0, (key, us)
    # a bad value put the motors to neutral (failsafe) on the pins
    assert diag_value(diag, 'actuator_output', 'state') == 'failsafe'
    assert float(diag_value(diag, 'actuator_output', 'emulated_output_us.ch0')) == pytest.approx(1500 / 1.03, abs=3)
    log = ros_graph.output('actuator_output')
    for topic in ('motor_command', 'tilt_command'):
        assert f'actuators/{topic}: {topic}.data[' in log
        lines = [ln for ln in log.splitlines() if f'actuators/{topic}: {topic}.data' in ln]
        assert all('allowed' in ln or 'outside ±' in ln or 'expected [left, right]' in ln for ln in lines), lines
    assert n_len > 0 and 'expected [left, right]' in log
