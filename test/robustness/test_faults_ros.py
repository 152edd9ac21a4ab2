"""An injected wing-angle dropout over DDS: the simulator reports what it injected, the PLL
detects it on its own (from the missing samples) and marks itself unlocked, and locks again
once the sensor is back.

The simulated graph from its launch file (sim + control stack), HOVER on the rig; the fault
comes in through sim_node's `fault_command` parameter, as a user would inject it.
"""
import re

import pytest

from robustness.robust_util import Recorder, node_status, request_hover, set_param, stamp_s
from rostest_util import WrenchStream, wait_for

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from tiltwing_msgs.msg import FlightMode, WingSync  # noqa: E402
from tiltwing_msgs.srv import SetMode  # noqa: E402
from tiltwing_common import qos  # noqa: E402


def injected(diag):
    """[(sim time, {fault key: description})] of the sim's own injected-fault status."""
    out = []
    for arr in diag.snapshot():
        for s in arr.status:
            if s.name == 'sim: injected faults':
                out.append((stamp_s(arr.header), {kv.key: kv.value for kv in s.values if '.' in kv.key}))
    return out


def sync_health(diag):
    """[(stamp, level, message, values)] of wing_sync's own /diagnostics status."""
    return node_status(diag, 'wing_sync')


def hovering_graph(g, client):
    """The flight graph on the rig from its launch file, a client node recording
    wing_sync/status, /diagnostics and flight_mode, a wrench stream, HOVER requested and the
    PLL locked. Returns (node, sync, diag, mode, stream); the caller stops the stream."""
    g.launch('tiltwing_control', 'flight.launch.xml', plant='sim')
    node = g.node(client)
    sync, diag, mode = Recorder(), Recorder(), Recorder()
    node.create_subscription(WingSync, 'wing_sync/status', sync, qos.STATUS)
    node.create_subscription(DiagnosticArray, '/diagnostics', diag, 50)
    node.create_subscription(FlightMode, 'flight_mode', mode, qos.STATUS)
    wrench = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
    set_mode = node.create_client(SetMode, 'mode_manager/set_mode')
    g.spin()
    stream = WrenchStream(wrench).start()
    try:
        request_hover(set_mode)
        wait_for(lambda: sync.snapshot() and sync.snapshot()[-1].locked, 60, what='wing_sync locked')
    except BaseException:
        stream.stop()
        raise
    return node, sync, diag, mode, stream


def test_dropout_unlocks_the_pll_and_it_relocks_after(ros_graph):
    g = ros_graph
    node, sync, diag, mode, stream = hovering_graph(g, 'fault_client')
    try:
        sync.clear()
        r = set_param(node, '/sim', 'fault_command', 'dropout:left/1.0')
        assert r.successful, r.reason
        r = set_param(node, '/sim', 'fault_command', 'dropout:left:3')      # malformed: refused, says why
        assert not r.successful and 'dropout takes no value' in r.reason
        # the simulator's ground truth: what it injected and when (simulated time)
        truth = wait_for(lambda: [d for _, d in injected(diag) if 'dropout.left' in d], 20,
                         what='the sim reporting the injected dropout')
        t_on = float(re.search(r'from t=([0-9.]+) s', truth[0]['dropout.left']).group(1))
        # the stack's own detection: the PLL loses the left wing's estimate and unlocks
        first_unlocked = wait_for(lambda: next((m for m in sync.snapshot() if not m.locked
                                                and stamp_s(m.header) >= t_on), None), 20,
                                  what='wing_sync/status unlocked after the dropout')
        detect_s = stamp_s(first_unlocked.header) - t_on
        # wing_sync says which wing it lost, on /diagnostics, at once (not only at 1 Hz)
        err = wait_for(lambda: next((h for h in sync_health(diag) if h[0] >= t_on and h[1] == 2), None), 20,
                       what='wing_sync diagnostics ERROR')
        assert 'left wing' in err[2] and err[3]['left_estimate_valid'] == 'False', err
        assert err[0] - t_on <= 1.0, err
        # ... and locks again once samples are back (the dropout lasted 1 s)
        relocked = wait_for(lambda: next((m for m in sync.snapshot() if m.locked
                                          and stamp_s(m.header) > t_on + 1.0), None), 60,
                            what='wing_sync locked again after the dropout')
        relock_s = stamp_s(relocked.header) - (t_on + 1.0)
        modes = [(m.mode, m.target_mode) for m in mode.snapshot()]
        print(f'\ndropout: injected at t={t_on:.3f} s, PLL unlocked after {detect_s * 1e3:.0f} ms, '
              f'locked again {relock_s:.2f} s after the sensor returned; flight_mode seen: {modes}')
        assert 0.0 <= detect_s <= 1.0, detect_s    # before the sensor came back
        # the injected-fault status ends when the dropout does
        wait_for(lambda: injected(diag) and not injected(diag)[-1][1], 20, what='the injected-fault status cleared')
    finally:
        stream.stop()
    for p in g.group.procs:
        assert p.returncode is None, (p.label, p.output()[-2000:])
    assert "fault_command 'dropout:left/1.0': injected dropout left" in g.output('sim')


def test_sim_node_applies_actuator_and_sensor_faults(ros_graph, tmp_path):
    """The plumbing of each kind in sim_node, seen on the plant boundary (sim alone)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    overrides = tmp_path / 'o.yaml'
    overrides.write_text('/**:\n  ros__parameters:\n    command_timeout_s: 30.0\n'
                         '    fault_schedule: "weak_motor:right:0.0@0.5"\n')
    ros_graph.launch('tiltwing_sim', 'sim.launch.xml', plant_mode='rig', real_time_factor='4.0',
                     overrides=str(overrides))
    node = ros_graph.node('fault_plumbing')
    js, diag = Recorder(), Recorder()
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(DiagnosticArray, '/diagnostics', diag, 50)
    motor = node.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
    tilt = node.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
    ros_graph.spin()
    wait_for(lambda: js.snapshot() and motor.get_subscription_count(), 30, what='sim up')

    def joints(m):
        return dict(zip(m.name, m.position))

    def settle(s=1.0):
        wait_for(js.snapshot, 30, what='joint states')
        t_end = stamp_s(js.snapshot()[-1].header) + s
        wait_for(lambda: stamp_s(js.snapshot()[-1].header) >= t_end, 30, what=f'{s} s of simulated time')
    motor.publish(Float64MultiArray(data=[0.8, 0.8]))
    tilt.publish(Float64MultiArray(data=[0.3, 0.3]))
    settle(1.5)
    js.clear()
    settle(0.5)
    flaps = [joints(m) for m in js.snapshot()]
    # scheduled weak_motor right x0: the right wing stands still, the left one flaps
    assert max(f['left_flap'] for f in flaps) - min(f['left_flap'] for f in flaps) > 2.0
    assert max(f['right_flap'] for f in flaps) - min(f['right_flap'] for f in flaps) < 0.05
    # /diagnostics goes out once a wall second: wait for the status rather than assume it came
    wait_for(lambda: injected(diag) and 'weak_motor.right' in injected(diag)[-1][1], 20,
             what='the injected weak motor on /diagnostics')
    # stuck left tilt servo: it stays at 0.3 while the right one follows the new command
    assert set_param(node, '/sim', 'fault_command', 'tilt_stuck:left').successful
    tilt.publish(Float64MultiArray(data=[-0.3, -0.3]))
    settle(1.0)
    last = joints(js.snapshot()[-1])
    assert last['left_tilt'] == pytest.approx(0.3, abs=0.02) and last['right_tilt'] == pytest.approx(-0.3, abs=0.02)
    # freeze the left angle: constant, velocity 0; drop the right one: absent
    assert set_param(node, '/sim', 'fault_command', 'freeze:left').successful
    assert set_param(node, '/sim', 'fault_command', 'dropout:right').successful
    settle(0.2)
    js.clear()
    settle(0.3)
    msgs = js.snapshot()
    assert msgs and all('right_flap' not in m.name for m in msgs)
    left = {round(joints(m)['left_flap'], 12) for m in msgs}
    assert len(left) == 1
    assert all(m.velocity[list(m.name).index('left_flap')] == 0.0 for m in msgs)
    keys = set(injected(diag)[-1][1])
    assert {'freeze.left', 'dropout.right', 'tilt_stuck.left', 'weak_motor.right'} <= keys, keys
    # clear: both angles back and moving, the tilts follow the command again
    assert set_param(node, '/sim', 'fault_command', 'clear').successful
    settle(1.0)
    last = joints(js.snapshot()[-1])
    assert {'left_flap', 'right_flap'} <= set(last) and last['left_tilt'] == pytest.approx(-0.3, abs=0.02)
    wait_for(lambda: injected(diag) and not injected(diag)[-1][1], 10, what='no injected fault reported')
    assert ros_graph.group.procs[0].returncode is None


def test_a_weak_motor_is_reported_by_wing_sync_and_the_lock_holds(ros_graph):
    """weak_motor:left:0.7 in HOVER on the rig: wing_sync's health names the left motor, and
    its learnt mismatch trim holds the lock while the fault lasts."""
    g = ros_graph
    node, sync, diag, _, stream = hovering_graph(g, 'weak_client')
    try:
        assert all(h[3]['weak_motor'] == 'none' for h in sync_health(diag)), sync_health(diag)
        assert set_param(node, '/sim', 'fault_command', 'weak_motor:left:0.7').successful
        truth = wait_for(lambda: [d for _, d in injected(diag) if 'weak_motor.left' in d], 20,
                         what='the sim reporting the weak motor')
        t_on = float(re.search(r'from t=([0-9.]+) s', truth[0]['weak_motor.left']).group(1))
        warn = wait_for(lambda: next((h for h in sync_health(diag) if h[0] >= t_on and h[3]['weak_motor'] == 'left'),
                                     None), 60, what='wing_sync reporting the weak left motor')
        assert warn[1] == 1 and 'weak motor: left' in warn[2], warn
        # locked again (and staying so for a second) with the fault still on
        def locked_for_1s():
            ms = [m for m in sync.snapshot() if stamp_s(m.header) > warn[0]]
            return ms and stamp_s(ms[-1].header) - stamp_s(ms[0].header) >= 1.0 and all(m.locked for m in ms[-50:])
        wait_for(locked_for_1s, 60, what='the lock held with the weak motor')
        print(f'\nweak_motor:left:0.7 at t={t_on:.2f} s: reported {warn[0] - t_on:.2f} s later ({warn[2]}), '
              f'trim {warn[3]["trim"]}')
    finally:
        stream.stop()
    for p in g.group.procs:
        assert p.returncode is None, (p.label, p.output()[-2000:])
    assert 'weak motor: left' in g.output('wing_sync')
