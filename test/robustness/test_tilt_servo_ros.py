"""A stuck tilt servo over DDS: the mode manager detects it from the measured tilts, reports
it on /diagnostics, pins it in the mixer (the left tilt command stops following the demand,
the right one takes the pitch alone) and releases it once the servo follows again.

The simulated flight graph from its launch file, HOVER on the rig; the fault comes in
through sim_node's `fault_command` parameter, as a user would inject it. Bounds are in
simulated time (message stamps); the wall clock only limits how long we wait.
"""
import math
import re
import threading

import pytest

from robustness.robust_util import Recorder, node_status, request_hover, set_param, stamp_s
from rostest_util import WrenchStream, wait_for

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from tiltwing_msgs.msg import FlightMode  # noqa: E402
from tiltwing_msgs.srv import SetMode  # noqa: E402
from tiltwing_common import qos  # noqa: E402
from tiltwing_control.servo_monitor import ServoMonitorConfig  # noqa: E402

CFG = ServoMonitorConfig()        # the defaults config/control.yaml sets (test_config pins them)
PITCH_NM = 0.003


def mm_status(diag):
    """[(stamp, level, message, values)] of the mode manager's own status."""
    return node_status(diag, 'mode_manager')


def injected_at(diag, key):
    for arr in diag.snapshot():
        for s in arr.status:
            if s.name == 'sim: injected faults':
                for kv in s.values:
                    if kv.key == key:
                        return float(re.search(r'from t=([0-9.]+) s', kv.value).group(1))
    return None


def sim_cleared_at(diag, after_s):
    """Stamp of the first sim status without any injected fault after `after_s`."""
    for arr in diag.snapshot():
        for s in arr.status:
            if s.name == 'sim: injected faults' and stamp_s(arr.header) > after_s \
                    and not any('.' in kv.key for kv in s.values):
                return stamp_s(arr.header)
    return None


class TiltSamples:
    """(stamp, left_tilt, right_tilt) of wings/joint_states: only what the test reads (500 Hz)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.rows = []

    def __call__(self, msg):
        try:
            pos = dict(zip(msg.name, msg.position))
            row = (stamp_s(msg.header), pos['left_tilt'], pos['right_tilt'])
        except KeyError:
            return
        with self.lock:
            self.rows.append(row)

    def since(self, t_s):
        with self.lock:
            return [r for r in self.rows if r[0] >= t_s]

    def last(self):
        with self.lock:
            return self.rows[-1] if self.rows else None


def test_stuck_left_tilt_is_reported_pinned_and_released(ros_graph):
    g = ros_graph
    g.launch('tiltwing_control', 'flight.launch.xml', plant='sim')
    node = g.node('tilt_servo_client')
    tilt, motor, demand, diag, unalloc, mode = (Recorder() for _ in range(6))
    js = TiltSamples()
    node.create_subscription(Float64MultiArray, 'actuators/tilt_command', tilt, qos.COMMAND)
    node.create_subscription(Float64MultiArray, 'actuators/motor_command', motor, qos.COMMAND)
    node.create_subscription(Float64MultiArray, 'control/motor_demand', demand, qos.COMMAND)
    node.create_subscription(JointState, 'wings/joint_states', js, qos.SENSOR)
    node.create_subscription(DiagnosticArray, '/diagnostics', diag, 50)
    node.create_subscription(WrenchStamped, 'control/unallocated_wrench', unalloc, qos.COMMAND)
    node.create_subscription(FlightMode, 'flight_mode', mode, qos.STATUS)
    wrench = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
    set_mode = node.create_client(SetMode, 'mode_manager/set_mode')
    g.spin()
    stream = WrenchStream(wrench).start()

    def last_tilt():
        m = tilt.snapshot()
        return list(m[-1].data) if m else None

    try:
        request_hover(set_mode)
        wait_for(lambda: mode.snapshot() and mode.snapshot()[-1].mode == FlightMode.HOVER
                 and mode.snapshot()[-1].target_mode == FlightMode.HOVER, 60, what='HOVER reported')
        # healthy: a pitch demand tilts both units forward, the monitor says ok
        stream.torque_nm = (0.0, PITCH_NM, 0.0)
        wait_for(lambda: last_tilt() and min(last_tilt()) > 0.1, 30, what='both tilts forward')
        wait_for(lambda: mm_status(diag) and mm_status(diag)[-1][3]['tilt_feedback_fresh'] == 'True', 20,
                 what='tilt feedback seen by the mode manager')
        st = mm_status(diag)[-1]
        assert st[3]['tilt_servo_left'] == 'ok' and st[3]['tilt_servo_right'] == 'ok', st
        assert st[3]['pinned_actuators'] == 'none' and st[1] == DiagnosticStatus.OK[0], st
        # back to the trim, then the left servo sticks there
        stream.torque_nm = (0.0, 0.0, 0.0)
        wait_for(lambda: max(abs(v) for v in last_tilt()) < 1e-3, 30, what='tilts back at the trim')
        wait_for(lambda: js.last() and abs(js.last()[1]) < 1e-3, 30, what='left servo at 0')
        assert set_param(node, '/sim', 'fault_command', 'tilt_stuck:left').successful
        t_on = wait_for(lambda: injected_at(diag, 'tilt_stuck.left'), 20, what='the sim reporting the fault')
        wait_for(lambda: js.last()[0] > t_on + 0.2, 20, what='0.2 s of simulated time with the fault')
        assert mm_status(diag)[-1][3]['tilt_servo_left'] == 'ok'     # nothing to see while the command is 0
        n_diag = len(mm_status(diag))
        tilt.clear()
        stream.torque_nm = (0.0, PITCH_NM, 0.0)      # now the left servo cannot follow
        det = wait_for(lambda: next((s for s in mm_status(diag)[n_diag:] if s[3]['tilt_servo_left'] != 'ok'), None),
                       30, what='the mode manager reporting the left tilt servo')
        t_det, level, message, values = det
        assert values['tilt_servo_left'] == 'stuck' and values['tilt_servo_right'] == 'ok', det
        assert level == DiagnosticStatus.ERROR[0] and 'tilt servo left stuck' in message, det
        assert values['pinned_actuators'].startswith('tilt_left='), det
        pin = float(values['pinned_actuators'].split('=')[1])
        assert abs(pin) < 0.01                          # where it stuck
        # the bound, in simulated time: from the right servo's measured departure (it follows
        # the same symmetric command with its own transport lag; the last crossing before the
        # report, in case the command went back meanwhile) to the receipt of the sample that
        # set the state (node clock: a node clock lagging the stamps makes this shorter)
        t_state = float(values['tilt_servo_left_since_s'])
        rows = [r for r in js.since(t_on) if r[0] <= t_state]
        t_right = next(rows[i][0] for i in range(len(rows) - 1, 0, -1)
                       if rows[i][2] > CFG.error_threshold_rad >= rows[i - 1][2])
        delay = t_state - t_right
        # (+0.1 s: the node's scheduling on a loaded 2-core machine; the cores' bound is exact)
        bound = CFG.max_lag_s + CFG.detect_time_s + 0.1
        print(f'\ntilt_stuck:left: declared {delay * 1e3:.0f} ms (simulated) after the right servo '
              f'passed {CFG.error_threshold_rad} rad, reported {(t_det - t_state) * 1e3:.0f} ms later; '
              f'bound {bound * 1e3:.0f} ms')
        assert delay <= bound, (t_state, t_right, t_det)
        assert t_state <= t_det          # reported at once

        # pinned: the left command holds the stuck angle (probes aside); the right one moves
        # with the pitch demand, alone, so it tilts further than before
        def left_values_after_pin():
            data = [m.data for m in tilt.snapshot()]
            first = next((i for i, d in enumerate(data) if d[0] > 0.05), None)     # it had followed
            assert first is not None
            k = next((i for i in range(first, len(data)) if abs(data[i][0] - pin) < 1e-4), None)
            return None if k is None else data[k:]
        wait_for(lambda: (d := left_values_after_pin()) and len(d) > 50, 30, what='pinned tilt commands')
        wait_for(lambda: last_tilt()[1] > 0.3, 30, what='right tilt taking the pitch alone')
        stream.torque_nm = (0.0, -PITCH_NM, 0.0)
        wait_for(lambda: last_tilt()[1] < -0.3, 30, what='right tilt following a nose-up demand')
        stream.torque_nm = (0.0, PITCH_NM, 0.0)
        wait_for(lambda: last_tilt()[1] > 0.3, 30, what='right tilt following the nose-down demand again')
        wait_for(lambda: float(mm_status(diag)[-1][3]['tilt_servo_faults']) >= 1 and len(mm_status(diag)) > n_diag + 3,
                 30, what='three more diagnostics (1 Hz): a few probes')
        after = left_values_after_pin()
        lefts = [d[0] for d in after]
        probes = [v for v in lefts if abs(v - pin) > 1e-6]
        assert all(abs(abs(v - pin) - CFG.probe_step_rad) < 1e-6 for v in probes), sorted(set(probes))
        assert len(probes) < 0.5 * len(lefts), (len(probes), len(lefts))
        assert any(d[1] > 0.3 for d in after) and any(d[1] < -0.3 for d in after)
        # roll and pitch are met; the yaw of the right unit's forward tilt (the demand had
        # none) is reported as unallocated
        def attitude_kept():
            w = unalloc.snapshot()[-1].wrench
            return abs(w.torque.x) < 1e-5 and abs(w.torque.y) < 1e-5 and w.torque.z < -1e-3
        wait_for(attitude_kept, 30, what='roll and pitch allocated, the yaw reported unallocated')
        assert mm_status(diag)[-1][3]['tilt_servo_left'] == 'stuck'

        # released: the servo follows again; a probe sees it and the mixer gets it back
        assert set_param(node, '/sim', 'fault_command', 'clear').successful
        t_clear = wait_for(lambda: sim_cleared_at(diag, t_det), 20, what='the sim reporting the fault cleared')
        rec = wait_for(lambda: next((s for s in mm_status(diag) if s[0] > t_det and s[3]['tilt_servo_left'] == 'ok'),
                                    None), 30, what='the left tilt servo reported ok again')
        # worst case: freed just as a probe's window opened (that probe fails), released by the
        # next one; +0.1 s of node scheduling as above
        rec_bound = CFG.probe_period_s + CFG.detect_time_s + CFG.probe_settle_s + CFG.detect_time_s + 0.1
        print(f'released {rec[0] - t_clear:.2f} s (simulated) after the fault was cleared; bound {rec_bound:.2f} s')
        assert rec[0] - t_clear <= rec_bound
        # (the level may still be WARN for another reason: on a loaded machine the PLL's status
        # can go stale for a moment, which degrades HOVER; the servo's part is gone)
        assert rec[3]['pinned_actuators'] == 'none' and 'tilt servo' not in rec[2], rec
        assert rec[1] != DiagnosticStatus.ERROR[0], rec
        wait_for(lambda: min(last_tilt()) > 0.1 and abs(last_tilt()[0] - last_tilt()[1]) < 0.02, 30,
                 what='both tilts sharing the pitch again')
    finally:
        stream.stop()
    # never a non-finite or out-of-range actuator command
    for m in tilt.snapshot():
        assert len(m.data) == 2 and all(math.isfinite(v) and abs(v) <= math.pi / 2 for v in m.data), m.data
    for rec_ in (motor, demand):
        msgs = rec_.snapshot()
        assert msgs
        for m in msgs:
            assert len(m.data) == 2 and all(math.isfinite(v) and -1.0 <= v <= 1.0 for v in m.data), m.data
    last_mode = mode.snapshot()[-1]
    assert last_mode.mode == FlightMode.HOVER and last_mode.target_mode == FlightMode.HOVER   # it never left HOVER
    for p in g.group.procs:
        assert p.returncode is None, (p.label, p.output()[-2000:])
    out = g.output('mode_manager')
    assert out.count('tilt servo left stuck: measured') == 1, out[-3000:]
    # (was stuck, or was slow if the fault ended during a probe: it moved, too late to pass)
    assert re.search(r'tilt servo left follows again \(was (stuck|slow)\)', out), out[-3000:]
