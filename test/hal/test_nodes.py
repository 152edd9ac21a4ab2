"""The two HAL nodes as real processes on the emulators (private ROS domain, loopback only).

No timing assertions: rates and jitter are measured by bench/bench_hal.py.
"""

import math
import sys
import threading
import time

import pytest

from rostest_util import wait_for

pytestmark = pytest.mark.ros


from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState, MagneticField  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from tiltwing_common import qos  # noqa: E402


def exe(name):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    return [sys.executable, f"{get_package_prefix('tiltwing_hal')}/lib/tiltwing_hal/{name}"], \
        get_package_share_directory('tiltwing_hal')


def wait(pred, timeout_s, what):
    return wait_for(pred, timeout_s, what=what)


class Recorder:
    def __init__(self):
        self.lock = threading.Lock()
        self.msgs = []

    def __call__(self, msg):
        with self.lock:
            self.msgs.append((time.monotonic(), msg))

    def snapshot(self):
        with self.lock:
            return list(self.msgs)


def diag_values(rec, name_part):
    """Latest diagnostics status whose name contains name_part, as (level, message, {key: value})."""
    for _, arr in reversed(rec.snapshot()):
        for st in arr.status:
            if name_part in st.name:
                return st.level, st.message, {kv.key: kv.value for kv in st.values}
    return None


def sensor_cmd(name='left_wing_angle_sensor', *params):
    argv, share = exe('wing_angle_sensor')
    return argv + ['--ros-args', '-r', f'__node:={name}',
                   '--params-file', f'{share}/config/hal_wing_angle_sensor.yaml',
                   '-p', 'bus:=emulated', '-p', 'diagnostics_period_s:=0.2'] + \
        [x for p in params for x in ('-p', p)]


def test_launch_file_graph_joint_states_field_and_commands(ros_graph):
    ros_graph.launch('tiltwing_hal', 'hal.launch.xml', bus='emulated')
    node = ros_graph.node('hal_client')
    js, field, diag = Recorder(), Recorder(), Recorder()
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(MagneticField, 'wings/left/magnetic_field', field, qos.SENSOR)
    node.create_subscription(DiagnosticArray, 'diagnostics', diag, 10)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()
    wait(lambda: {n for _, m in js.snapshot() for n in m.name} >= {'left_flap', 'right_flap', 'left_tilt',
                                                                     'right_tilt'}, 30, 'all four joints')
    wait(lambda: min(sum(1 for _, m in js.snapshot() if m.name == [w]) for w in ('left_flap', 'right_flap')) > 300,
         15, 'a stream of joint states from each wing (three strokes)')
    msgs = [m for _, m in js.snapshot()]
    tilts = [m for m in msgs if m.name == ['left_tilt', 'right_tilt']]
    assert tilts and tilts[-1].position[0] == pytest.approx(0.0) and tilts[-1].header.frame_id == 'base_link'
    for side in ('left_flap', 'right_flap'):
        own = [m for m in msgs if m.name == [side]]
        pos = [m.position[0] for m in own]
        assert all(len(m.position) == 1 and len(m.velocity) <= 1 for m in own)
        assert sum(len(m.velocity) for m in own) >= len(own) - 3   # unknown only right after (re)start
        assert max(pos) > math.radians(60) and min(pos) < -math.radians(60)   # a ±94° stroke
        assert max(abs(p) for p in pos) < math.radians(100)
        stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in own]
        assert all(b > a for a, b in zip(stamps, stamps[1:]))
        assert own[-1].header.frame_id == 'base_link'
    wait(lambda: field.snapshot(), 5, 'magnetic field')
    f = field.snapshot()[-1][1]
    assert 0.02 < math.hypot(f.magnetic_field.x, f.magnetic_field.y) < 0.1    # tesla, ~60 mT
    assert f.header.frame_id == 'left_hall_sensor'
    # actuators: arm (2 s), then command and read back the emulated chip's pulses

    def commanded():
        motor.publish(Float64MultiArray(data=[0.5, 0.5]))
        tilt.publish(Float64MultiArray(data=[0.5, -0.5]))
        d = diag_values(diag, 'actuator_output')
        if not d:
            return False
        v = d[2]
        return v['state'] == 'armed' and float(v['pulse_us.ch0']) > 1700 and abs(float(v['tilt_left_rad']) - 0.5) < 1e-3
    wait(commanded, 15, 'the motor and tilt commands on the PWM outputs')
    last_tilt = [m for _, m in js.snapshot() if m.name == ['left_tilt', 'right_tilt']][-1]
    assert list(last_tilt.position) == pytest.approx([0.5, -0.5])
    v = diag_values(diag, 'actuator_output')[2]
    # the emulated chip is 3 % fast; with oscillator_hz = 25 MHz in config its pulses are 3 % short
    assert float(v['emulated_output_us.ch0']) == pytest.approx(float(v['pulse_us.ch0']) / 1.03, rel=0.01)
    assert float(v['pulse_us.ch2']) == pytest.approx(1500 + 500 * 0.5 / (math.pi / 2), abs=1)
    assert float(v['pulse_us.ch3']) == pytest.approx(1500 + 500 * 0.5 / (math.pi / 2), abs=1)  # mirrored servo
    codes = ros_graph.stop_processes()
    outputs = {k: ros_graph.output(k) for k in codes}
    assert all(c == 0 for c in codes.values()), (codes, {k: v[-3000:] for k, v in outputs.items()})
    for label, text in outputs.items():
        assert 'Exception in thread' not in text and 'RCLError' not in text, (label, text[-3000:])


def test_actuator_failsafe_nan_and_timeout(ros_graph):
    argv, share = exe('actuator_output')
    ros_graph.run('actuator_output', argv + [
        '--ros-args', '--params-file', f'{share}/config/hal_actuator_output.yaml',
        '-p', 'bus:=emulated', '-p', 'arm_time_s:=0.2', '-p', 'command_timeout_s:=0.3',
        '-p', 'emulated_oscillator_hz:=25000000.0'])
    node = ros_graph.node('act_client')
    diag = Recorder()
    node.create_subscription(DiagnosticArray, 'diagnostics', diag, 10)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()

    def running():
        motor.publish(Float64MultiArray(data=[0.6, 0.6]))
        tilt.publish(Float64MultiArray(data=[0.3, 0.3]))
        d = diag_values(diag, 'actuator_output')
        return d and d[2]['state'] == 'armed' and float(d[2]['emulated_output_us.ch0']) > 1700
    wait(running, 20, 'motors running')
    motor.publish(Float64MultiArray(data=[float('nan'), 0.6]))

    def failsafe_nan():
        d = diag_values(diag, 'actuator_output')
        return d and d[2]['state'] == 'failsafe' and 'data[0]' in d[2]['failsafe_reason'] and d
    level, message, v = wait(failsafe_nan, 10, 'failsafe on NaN')
    assert float(v['emulated_output_us.ch0']) == pytest.approx(1500, abs=5)   # neutral on the pin
    assert float(v['emulated_output_us.ch1']) == pytest.approx(1500, abs=5)
    assert float(v['tilt_left_rad']) == pytest.approx(0.3, abs=1e-3)          # tilts held
    # resume, then stop sending: timeout failsafe
    wait(running, 10, 'motors running again')

    def failsafe_timeout():
        d = diag_values(diag, 'actuator_output')
        return d and d[2]['state'] == 'failsafe' and 'no motor command' in d[2]['failsafe_reason'] and d
    level, message, v = wait(failsafe_timeout, 10, 'failsafe on timeout')
    assert float(v['emulated_output_us.ch0']) == pytest.approx(1500, abs=5)
    out = ros_graph.output('actuator_output')
    assert 'FAILSAFE' in out and 'motor_command.data[0]' in out


def test_sensor_faults_reported_and_no_stale_angles(ros_graph):
    ros_graph.run('sensor', sensor_cmd('left_wing_angle_sensor',
                                       'fault_schedule:=nack@1.5:0.3;parity@3.0:2;reset@3.5;stuck@4.5;unstuck@5.2'))
    node = ros_graph.node('fault_client')
    js, diag = Recorder(), Recorder()
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(DiagnosticArray, 'diagnostics', diag, 10)
    ros_graph.spin()

    def all_seen():
        d = diag_values(diag, 'left_flap')
        if not d:
            return False
        v = d[2]
        return (int(v['nacks']) > 0 and int(v['parity_errors']) >= 1 and int(v['resets_detected']) >= 1
                and int(v['stuck_frame_faults']) >= 1 and int(v['recoveries']) >= 2 and v['stale'] == 'false'
                and d)
    level, message, v = wait(all_seen, 30, 'NACK, parity, reset and stuck-frame faults reported and recovered')
    assert int(v['stale_events']) >= 2
    levels = {st.level for _, arr in diag.snapshot() for st in arr.status}
    assert DiagnosticStatus.STALE in levels   # reported while failing
    # no angle was published while stale: the stream has gaps, and no sample repeats
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in js.snapshot()]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert max(gaps) > 0.04
    assert len(set(stamps)) == len(stamps)
    out = ros_graph.output('sensor')
    assert 'stale' in out and 'reconfiguring' in out


def set_param(node, target, name, value):
    cli = node.create_client(SetParameters, f'{target}/set_parameters')
    assert cli.wait_for_service(timeout_sec=10.0)
    pv = ParameterValue()
    if isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    else:
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    wait(fut.done, 10, f'set_parameters {name}')
    return fut.result().results[0]


def test_parameter_ranges_refused_with_reason(ros_graph):
    ros_graph.run('sensor', sensor_cmd('left_wing_angle_sensor'))
    argv, share = exe('actuator_output')
    ros_graph.run('act', argv + ['--ros-args', '--params-file', f'{share}/config/hal_actuator_output.yaml',
                                 '-p', 'bus:=emulated'])
    node = ros_graph.node('param_client')
    diag = Recorder()
    node.create_subscription(DiagnosticArray, 'diagnostics', diag, 10)
    ros_graph.spin()
    r = set_param(node, '/left_wing_angle_sensor', 'rate_hz', 100.0)
    assert not r.successful and 'rate_hz' in r.reason and '317' in r.reason
    r = set_param(node, '/left_wing_angle_sensor', 'rate_hz', 800.0)
    assert r.successful
    r = set_param(node, '/left_wing_angle_sensor', 'fault_command', 'explode')
    assert not r.successful and 'fault' in r.reason
    r = set_param(node, '/left_wing_angle_sensor', 'fault_command', 'parity:1')
    assert r.successful
    wait(lambda: (diag_values(diag, 'left_flap') or (0, '', {'parity_errors': '0'}))[2]['parity_errors'] != '0',
         10, 'the injected parity error reported')
    r = set_param(node, '/actuator_output', 'tilt_limit_rad', 2.0)
    assert not r.successful and 'tilt_limit_rad' in r.reason
    r = set_param(node, '/actuator_output', 'pwm_frequency_hz', 60.0)
    assert not r.successful and 'start-up' in r.reason


def test_bad_startup_parameters_exit_with_reason(ros_graph):
    p = ros_graph.run('bad_sensor', sensor_cmd('bad', 'i2c_address:=54'))
    wait(lambda: p.returncode is not None, 20, 'the node to refuse its parameters')
    assert p.returncode == 2 and 'i2c_address' in p.output()
    argv, share = exe('actuator_output')
    q = ros_graph.run('bad_act', argv + ['--ros-args', '-p', 'bus:=emulated', '-p', 'esc.right.channel:=0'])
    wait(lambda: q.returncode is not None, 20, 'the node to refuse its parameters')
    assert q.returncode == 2 and 'channel' in q.output()


def test_every_node_parameter_is_documented():
    from pathlib import Path
    from tiltwing_hal.actuator_output_node import PARAMS as ACT
    from tiltwing_hal.wing_angle_sensor_node import PARAMS as SENSOR
    doc = (Path(__file__).resolve().parents[2] / 'docs' / 'hal.md').read_text()
    missing = [s.name for s in SENSOR + ACT if f'`{s.name}`' not in doc]
    assert not missing, f'parameters missing from docs/hal.md: {missing}'
