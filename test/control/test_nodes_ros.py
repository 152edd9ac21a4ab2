"""The three control nodes as real processes with the simulated rig over real DDS.

Private ROS domain, loopback only (test/conftest.py). Generous timeouts, no timing
assertions. Needs the built workspace (scripts/test.sh); skipped otherwise.
"""
import math
import sys
import threading
import time

import pytest

from rostest_util import WrenchStream, wait_for

pytestmark = pytest.mark.ros


from geometry_msgs.msg import WrenchStamped  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from tiltwing_msgs.msg import FlightMode, WingSync  # noqa: E402
from tiltwing_msgs.srv import SetMode  # noqa: E402
from tiltwing_common import qos  # noqa: E402


def exe(pkg, name):
    from ament_index_python.packages import get_package_prefix
    return [sys.executable, f'{get_package_prefix(pkg)}/lib/{pkg}/{name}']


def params_file():
    from ament_index_python.packages import get_package_share_directory
    return f"{get_package_share_directory('tiltwing_control')}/config/control.yaml"


def wait(pred, timeout_s, what):
    return wait_for(pred, timeout_s, what=what)


class Latest:
    def __init__(self):
        self.lock = threading.Lock()
        self.msg = None
        self.count = 0

    def __call__(self, msg):
        with self.lock:
            self.msg = msg
            self.count += 1


def start_graph(g, ns=''):
    """The flight graph from its launch file (plant:=sim), as CI and users start it."""
    g.launch('tiltwing_control', 'flight.launch.xml', plant='sim', namespace=ns)


def call(node, client, mode, timeout_s=10.0):
    assert client.wait_for_service(timeout_sec=timeout_s), 'set_mode service not available'
    fut = client.call_async(SetMode.Request(mode=mode))
    wait(fut.done, timeout_s, f'set_mode({mode}) response')
    return fut.result()


@pytest.mark.parametrize('ns', ['', '/robot1'])
def test_modes_sync_and_glide_over_dds(ros_graph, ns):
    g = ros_graph
    start_graph(g, ns)
    node = g.node('control_test_client')
    prefix = (ns.strip('/') + '/') if ns else ''
    mode, sync, motor = Latest(), Latest(), Latest()
    node.create_subscription(FlightMode, prefix + 'flight_mode', mode, qos.STATUS)
    node.create_subscription(WingSync, prefix + 'wing_sync/status', sync, qos.STATUS)
    node.create_subscription(Float64MultiArray, prefix + 'actuators/motor_command', motor, qos.COMMAND)
    wrench_pub = node.create_publisher(WrenchStamped, prefix + 'control/wrench_command', qos.COMMAND)
    dihedral_pub = node.create_publisher(Float64MultiArray, prefix + 'glide/dihedral_command', qos.COMMAND)
    client = node.create_client(SetMode, prefix + 'mode_manager/set_mode')
    g.spin()
    stream = WrenchStream(wrench_pub).start()
    try:
        wait(lambda: mode.msg is not None and mode.msg.mode == FlightMode.IDLE, 30.0, 'flight_mode IDLE (latched)')
        r = call(node, client, 7)
        assert not r.accepted and 'unknown mode' in r.reason
        r = call(node, client, FlightMode.DIRECTIONAL)
        assert not r.accepted and 'not allowed from here' in r.reason
        # Take-off on the rig: spin-up, PLL lock, then HOVER is reported.
        wait(lambda: call(node, client, FlightMode.HOVER).accepted, 30.0, 'HOVER accepted (wing feedback)')
        wait(lambda: mode.msg.mode == FlightMode.HOVER, 30.0, 'HOVER reported')
        wait(lambda: sync.msg is not None and sync.msg.locked, 30.0, 'wing_sync/status locked')
        wait(lambda: motor.msg is not None and min(motor.msg.data) > 0.1, 30.0, 'flapping motor commands')
        # Bad input is refused (naming the field) and never reaches an actuator. Sent until the
        # refusal is logged: with the 50 Hz demand stream on a keep-last-10 topic one sample can
        # be overwritten before a busy subscriber takes it.
        bad = WrenchStamped()
        bad.wrench.torque.x = math.nan

        def refused():
            wrench_pub.publish(bad)
            return 'wrench.torque' in g.output('mode_manager')
        wait(refused, 30.0, 'the NaN wrench refused naming wrench.torque')
        assert motor.msg is not None and all(math.isfinite(v) for v in motor.msg.data)
        # Glide: flapping stops, the servo takes the motors; a dihedral command is accepted.
        r = call(node, client, FlightMode.GLIDE)
        assert r.accepted, r.reason
        wait(lambda: mode.msg.mode == FlightMode.GLIDE, 30.0, 'GLIDE reported')
        dihedral_pub.publish(Float64MultiArray(data=[0.1, 0.1]))
        time.sleep(1.0)
        # Leaving glide spins up again and waits for the lock.
        r = call(node, client, FlightMode.HOVER)
        assert r.accepted and 'PLL' in r.reason
        wait(lambda: mode.msg.mode == FlightMode.HOVER, 30.0, 'HOVER after GLIDE')
        r = call(node, client, FlightMode.IDLE)
        assert r.accepted
        wait(lambda: mode.msg.mode == FlightMode.IDLE, 30.0, 'IDLE')
    finally:
        stream.stop()
    codes = g.stop_processes()
    for label in ('wing_sync', 'mode_manager', 'dihedral_servo'):
        assert codes.get(label) in (0, -2, 130, None), (label, codes, g.output(label))


def test_stale_sync_status_in_hover_is_reported_and_handled(ros_graph):
    """wing_sync dies in HOVER: its status goes stale, the mode manager stays in HOVER with
    thrust only (tilts at the trim) and says why on /diagnostics (WARN)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    g = ros_graph
    procs = {p.label: p for p in g.launch('tiltwing_control', 'flight.launch.xml', plant='sim')}
    node = g.node('control_stale_client')
    mode, tilt, diag = Latest(), Latest(), Latest()
    node.create_subscription(FlightMode, 'flight_mode', mode, qos.STATUS)
    node.create_subscription(Float64MultiArray, 'actuators/tilt_command', tilt, qos.COMMAND)

    def on_diag(msg):
        for st in msg.status:
            if st.name == 'mode_manager':
                diag(st)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    wrench_pub = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
    client = node.create_client(SetMode, 'mode_manager/set_mode')
    g.spin()
    # a pitch demand: symmetric tilt while the inputs are good
    stream = WrenchStream(wrench_pub, torque_nm=(0.0, 0.004, 0.0)).start()
    try:
        wait(lambda: mode.msg is not None, 30.0, 'flight_mode')
        wait(lambda: call(node, client, FlightMode.HOVER).accepted, 30.0, 'HOVER accepted')
        wait(lambda: mode.msg.mode == FlightMode.HOVER, 30.0, 'HOVER reported')
        wait(lambda: tilt.msg is not None and min(tilt.msg.data) > 0.05, 30.0, 'pitch demand tilts both units')
        assert diag.msg is not None and diag.msg.level == DiagnosticStatus.OK, diag.msg
        procs['wing_sync'].stop()
        wait(lambda: diag.msg.level == DiagnosticStatus.WARN, 30.0, 'mode_manager diagnostics WARN')
        assert 'wing_sync/status stale' in diag.msg.message and 'HOVER' in diag.msg.message
        values = {kv.key: kv.value for kv in diag.msg.values}
        assert values['moments_allocated'] == 'False' and values['sync_status_fresh'] == 'False'
        wait(lambda: max(abs(v) for v in tilt.msg.data) < 1e-6, 30.0, 'tilts back at the hover trim')
        assert mode.msg.mode == FlightMode.HOVER
    finally:
        stream.stop()
    g.stop_processes()


def test_bad_parameter_file_is_refused_with_its_name(ros_graph, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/wing_sync:\n  ros__parameters:\n    sync.loop_bandwidth_hz: 500.0\n')
    p = ros_graph.run('wing_sync', exe('tiltwing_control', 'wing_sync') + ['--ros-args', '--params-file', str(bad)])
    wait(lambda: p.returncode is not None, 30.0, 'wing_sync to exit')
    assert p.returncode == 2
    out = ros_graph.output('wing_sync')
    assert 'sync.loop_bandwidth_hz' in out
