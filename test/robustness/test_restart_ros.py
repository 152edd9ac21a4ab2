"""Loss of the command streams and a control-node crash with its restart, over DDS.

The flight graph from its launch file (simulated rig, every node on the sim clock) in HOVER.
* The wrench stream stops: the mode manager holds its default demand (thrust only, moments
  zero) after `wrench_timeout_s`, says so, and follows the stream again when it returns.
* wing_sync is SIGKILLed: the plant's watchdog stops the motors, the mode manager reports
  the stale PLL status; the same executable started again (same parameters, as the launch
  file starts it) brings the lock and a clean HOVER back, nothing else restarted.
* mode_manager is SIGKILLed: wing_sync commands zero, the motors stay off; restarted, the
  mode manager comes up in IDLE and does not fly until HOVER is requested again.
Every bound is on simulated time from the graph's own clock; nothing is timed on the wall.
"""
import signal
import threading
import time

import pytest

from robustness.graph_probe import Probe
from rostest_util import wait_for

pytestmark = pytest.mark.ros

from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from tiltwing_msgs.msg import FlightMode  # noqa: E402
from tiltwing_msgs.srv import SetMode  # noqa: E402
from tiltwing_common import qos  # noqa: E402

OK, WARN = DiagnosticStatus.OK, DiagnosticStatus.WARN


class Demand:
    """The operator's wrench stream at 50 Hz; `value` None pauses it."""

    def __init__(self, pub, probe, value):
        self.pub, self.probe, self.value = pub, probe, value
        self.last_sent = None          # sim time (probe's clock) of the last one published
        self.stop = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        while not self.stop.is_set():
            v = self.value
            if v is not None:
                w = WrenchStamped()
                w.header.frame_id = 'base_link'
                w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = v
                self.pub.publish(w)
                self.last_sent = self.probe.now()
            time.sleep(0.02)

    def close(self):
        self.stop.set()
        self.th.join(timeout=2.0)


def request(client, mode):
    assert client.wait_for_service(timeout_sec=30.0)
    fut = client.call_async(SetMode.Request(mode=mode))
    wait_for(fut.done, 15, what=f'set_mode({mode})')
    return fut.result()


def sim_wait(probe, seconds):
    """Let `seconds` of simulated time pass."""
    t_end = probe.now() + seconds
    wait_for(lambda: probe.now() >= t_end, 60 + 10 * seconds, what=f'{seconds} s of simulated time')


def hover(probe, client, attempts=3):
    """Take off into HOVER. A take-off whose PLL does not lock by its deadline goes back to
    IDLE (documented; seen on this loaded 2-core machine): then ask again, as an operator would."""
    idle, steady = (FlightMode.IDLE, FlightMode.IDLE), (FlightMode.HOVER, FlightMode.HOVER)
    for k in range(attempts):
        wait_for(lambda: request(client, FlightMode.HOVER).accepted, 40, what='HOVER accepted')
        wait_for(lambda: probe.last('mode') != idle, 30, what='the take-off under way')
        wait_for(lambda: probe.last('mode') in (idle, steady), 60, what='HOVER or IDLE')
        if probe.last('mode') == steady:
            break
        print(f'take-off {k + 1} aborted (no PLL lock by the deadline); asking again')
    else:
        pytest.fail(f'no HOVER in {attempts} take-offs')
    wait_for(lambda: probe.last('sync') and probe.last('sync')[1], 60, what='wing_sync locked')


def mm_diag(probe, since, level, text=''):
    """The first mode_manager diagnostics seen after `since` with `level` (and `text`)."""
    return next((d for _, d in probe.get('mm_diag', since) if d[1] == level and text in d[2]), None)


def setup(g):
    procs = {p.label: p for p in g.launch('tiltwing_control', 'flight.launch.xml', plant='sim')}
    node = g.node('restart_probe')
    probe = Probe(node)
    pub = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
    client = node.create_client(SetMode, 'mode_manager/set_mode')
    g.spin()
    return procs, probe, pub, client


def test_wrench_stream_loss_holds_the_default_demand(ros_graph):
    from tiltwing_control import mode_manager_node
    spec = {s.name: s.default for s in mode_manager_node.NODE_PARAMS}
    g = ros_graph
    procs, probe, pub, client = setup(g)
    timeout_s, default_n = spec['wrench_timeout_s'], spec['default_thrust_n']
    # The reference: the stream itself asking for exactly the default (thrust only).
    demand = Demand(pub, probe, (default_n, 0.0, 0.0, 0.0))
    try:
        hover(probe, client)
        sim_wait(probe, 1.0)
        ref = probe.last('demand')
        assert min(ref) > 0.1 and probe.last('tilt') == pytest.approx([0.0, 0.0], abs=1e-9)
        # A pitch demand tilts both units and changes the throttle.
        demand.value = (0.20, 0.0, 0.004, 0.0)
        wait_for(lambda: min(probe.last('tilt')) > 0.05, 30, what='the pitch demand tilting both units')
        sim_wait(probe, 0.5)
        held_tilt, held_demand = probe.last('tilt'), probe.last('demand')
        assert abs(held_demand[0] - ref[0]) > 0.02, (held_demand, ref)
        # The stream stops.
        demand.value = None
        time.sleep(0.1)
        t_stop = demand.last_sent
        wait_for(lambda: 'no control/wrench_command for' in g.output('mode_manager'), 30,
                 what='the mode manager saying the stream stopped')
        wait_for(lambda: probe.last('tilt') == pytest.approx([0.0, 0.0], abs=1e-6)
                 and probe.last('demand') == pytest.approx(ref, abs=1e-6), 30,
                 what='tilts at the trim and the default thrust')
        # Not before the timeout: until then the last demand stays in force.
        early = [d for t, d in probe.get('tilt', t_stop) if t < t_stop + timeout_s - 0.05]
        assert early and all(d == pytest.approx(held_tilt, abs=1e-6) for d in early)
        changed = next(t for t, d in probe.get('tilt', t_stop) if d != pytest.approx(held_tilt, abs=1e-6))
        settled = next(t for t, d in probe.get('tilt', t_stop) if d == pytest.approx([0.0, 0.0], abs=1e-6))
        d = wait_for(lambda: next((d for _, d in probe.get('mm_diag', t_stop + timeout_s)
                                   if d[3].get('wrench_command_fresh') == 'False'), None), 30,
                     what='wrench_command_fresh False on /diagnostics')
        assert d[1] == OK and d[3]['mode'] == 'HOVER'    # holding the default is not a fault
        print(f'\nwrench stream stopped at t={t_stop:.3f} s: tilts leave the demand after '
              f'{changed - t_stop:.3f} s, at the trim after {settled - t_stop:.3f} s (simulated); '
              f'motor demand {probe.last("demand")} = the stream asking for {default_n} N')
        # The stream returns: followed again at once.
        demand.value = (0.20, 0.0, 0.004, 0.0)
        wait_for(lambda: min(probe.last('tilt')) > 0.05, 30, what='the returning stream followed')
        assert probe.last('mode') == (FlightMode.HOVER, FlightMode.HOVER)
    finally:
        demand.close()
    assert not probe.garbage, probe.garbage[:5]
    assert all(p.returncode is None for p in procs.values()), g.stop_processes()


def test_control_node_crash_and_restart(ros_graph):
    from tiltwing_sim.sim_node import NODE_PARAMS as SIM_PARAMS
    cmd_timeout_s = next(s.default for s in SIM_PARAMS if s.name == 'command_timeout_s')
    g = ros_graph
    procs, probe, pub, client = setup(g)
    others = {k: procs[k] for k in ('sim', 'dihedral_servo')}
    demand = Demand(pub, probe, (0.294, 0.0, 0.0, 0.0))
    try:
        hover(probe, client)
        wait_for(lambda: probe.flapping(), 30, what='both wings flapping')
        # ---- wing_sync killed mid-HOVER: nothing trims or forwards the motor demand.
        ws = procs.pop('wing_sync')
        t_kill = probe.now()
        ws.proc.send_signal(signal.SIGKILL)
        wait_for(lambda: ws.returncode is not None, 10, what='wing_sync gone')
        assert ws.returncode == -signal.SIGKILL
        plant = wait_for(lambda: next((d for _, d in probe.get('plant_diag', t_kill) if d[1] == WARN), None), 30,
                         what='the plant watchdog stopping the motors')
        assert 'motor command timeout: motors stopped' in plant[2]
        last_cmd = max(t for t, _ in probe.get('motor'))
        # the watchdog does not act early (its report is stamped with the sim's own time)
        assert plant[0] >= last_cmd + cmd_timeout_s - 0.05, (plant[0], last_cmd)
        wait_for(lambda: mm_diag(probe, t_kill, WARN, 'wing_sync/status stale'), 30,
                 what='mode_manager reporting the stale wing_sync status')
        wait_for(lambda: probe.wings_stopped(), 30, what='the wings at rest')
        assert probe.last('mode') == (FlightMode.HOVER, FlightMode.HOVER)
        # ---- the same executable, the same parameters, as the launch file starts it
        t_restart = probe.now()
        ws2 = g.run('wing_sync_restarted', ws.argv)
        wait_for(lambda: any(locked for _, (_, locked) in probe.get('sync', t_restart)), 60,
                 what='the restarted wing_sync locked')
        wait_for(lambda: mm_diag(probe, t_restart, OK), 30, what='mode_manager diagnostics OK again')
        wait_for(lambda: next((d for _, d in probe.get('plant_diag', t_restart) if d[1] == OK), None), 30,
                 what='the plant running again')
        wait_for(lambda: probe.flapping(), 30, what='flapping again')
        assert probe.last('mode') == (FlightMode.HOVER, FlightMode.HOVER)
        relock = next(t for t, (_, locked) in probe.get('sync', t_restart) if locked) - t_restart
        print(f'\nwing_sync killed at t={t_kill:.2f} s: plant watchdog report {plant[0] - last_cmd:.2f} s '
              f'after the last motor command; restarted at t={t_restart:.2f} s, locked {relock:.2f} s later')
        # ---- mode_manager killed mid-HOVER
        mm = procs.pop('mode_manager')
        t_kill = probe.now()
        mm.proc.send_signal(signal.SIGKILL)
        wait_for(lambda: mm.returncode is not None, 10, what='mode_manager gone')
        wait_for(lambda: 'no motor demand: commanded zero' in ws2.output(), 30,
                 what='wing_sync commanding zero without a demand')
        wait_for(lambda: probe.last('motor') == [0.0, 0.0], 30, what='a zero motor command')
        wait_for(lambda: probe.wings_stopped(), 30, what='the wings at rest')
        assert not probe.last('sync')[1]
        # ---- restarted: IDLE, and it stays on the ground by itself
        n_modes = len(probe.get('mode'))
        t_restart = probe.now()
        mm2 = g.run('mode_manager_restarted', mm.argv)
        wait_for(lambda: len(probe.get('mode')) > n_modes, 60, what='flight_mode from the restarted mode_manager')
        assert probe.get('mode')[n_modes][1] == (FlightMode.IDLE, FlightMode.IDLE)
        sim_wait(probe, 2.0)
        after = probe.get('motor', t_restart)
        assert after and all(c == [0.0, 0.0] for _, c in after), after[-5:]
        assert all(m == (FlightMode.IDLE, FlightMode.IDLE) for _, m in probe.get('mode')[n_modes:])
        assert probe.wings_stopped()
        # ... until someone asks: then the graph flies again
        t_request = probe.now()
        hover(probe, client)
        wait_for(lambda: probe.flapping(), 30, what='flapping after the new take-off')
        wait_for(lambda: next((d for _, d in probe.get('mm_diag', t_request) if d[1] == OK and d[3]['mode'] == 'HOVER'),
                              None), 30, what='mode_manager OK in HOVER')
    finally:
        demand.close()
    assert not probe.garbage, probe.garbage[:5]
    # nothing else was restarted: the same sim and dihedral_servo processes throughout
    assert all(p.returncode is None for p in [*others.values(), ws2, mm2]), g.stop_processes()
    assert 'set_mode HOVER: accepted' in mm2.output()
