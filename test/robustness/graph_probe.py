"""A passive observer of the flight graph for the robustness tests: what reaches the actuators,
what the plant publishes, the mode manager's and the plant's diagnostics, each sample tagged
with the simulated time the probe last saw on /clock (the graph's own clock)."""
import math
import threading

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from tiltwing_msgs.msg import FlightMode, WingSync

from tiltwing_common import qos

HALF_PI = math.pi / 2


def stamp_s(h):
    return h.stamp.sec + 1e-9 * h.stamp.nanosec


class Probe:
    def __init__(self, node):
        self.lock = threading.Lock()
        self.t = 0.0
        self.streams = {k: [] for k in ('motor', 'tilt', 'demand', 'joints', 'sync', 'mode', 'mm_diag', 'plant_diag')}
        # Anything out of the contract's ranges, whenever it appears (checked at the end).
        self.garbage = []
        node.create_subscription(Clock, '/clock', self._on_clock, 10)
        node.create_subscription(Float64MultiArray, 'actuators/motor_command',
                                 lambda m: self._on_cmd('motor', m, 1.0), qos.COMMAND)
        node.create_subscription(Float64MultiArray, 'actuators/tilt_command',
                                 lambda m: self._on_cmd('tilt', m, HALF_PI), qos.COMMAND)
        node.create_subscription(Float64MultiArray, 'control/motor_demand',
                                 lambda m: self._on_cmd('demand', m, 1.0), qos.COMMAND)
        node.create_subscription(JointState, 'wings/joint_states', self._on_joints, qos.SENSOR)
        node.create_subscription(WingSync, 'wing_sync/status',
                                 lambda m: self._add('sync', (stamp_s(m.header), m.locked)), qos.STATUS)
        node.create_subscription(FlightMode, 'flight_mode',
                                 lambda m: self._add('mode', (m.mode, m.target_mode)), qos.STATUS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)

    def _add(self, key, item):
        with self.lock:
            self.streams[key].append((self.t, item))

    def _on_clock(self, m):
        with self.lock:
            self.t = m.clock.sec + 1e-9 * m.clock.nanosec

    def _on_cmd(self, key, m, limit):
        d = list(m.data)
        if len(d) != 2 or not all(math.isfinite(v) and abs(v) <= limit for v in d):
            self.garbage.append((key, d))
        self._add(key, d)

    def _on_joints(self, m):
        j = {n: (p, v) for n, p, v in zip(m.name, m.position, m.velocity)}
        bad = not all(math.isfinite(p) and math.isfinite(v) for p, v in j.values()) \
            or any(abs(j[k][0]) > HALF_PI + 1e-9 for k in ('left_tilt', 'right_tilt') if k in j)
        if bad:
            self.garbage.append(('joints', j))
        self._add('joints', (stamp_s(m.header), j))

    def _on_diag(self, arr):
        for s in arr.status:
            key = {'mode_manager': 'mm_diag', 'sim: plant': 'plant_diag'}.get(s.name)
            if key:
                self._add(key, (stamp_s(arr.header), s.level, s.message, {kv.key: kv.value for kv in s.values}))

    def now(self):
        with self.lock:
            return self.t

    def get(self, key, since=None):
        """[(sim time seen, item)] of a stream, optionally only those seen at or after `since`."""
        with self.lock:
            items = list(self.streams[key])
        return items if since is None else [x for x in items if x[0] >= since]

    def last(self, key):
        items = self.get(key)
        return items[-1][1] if items else None

    def _flap_window(self, window_s):
        js = self.get('joints')
        if not js:
            return []
        t_end = js[-1][1][0]
        return [j for t, j in (x[1] for x in js) if t >= t_end - window_s]

    def wings_stopped(self, window_s=0.2, rate=0.5):
        """Every flapping rate below `rate` rad/s over the last `window_s` of joint states."""
        w = self._flap_window(window_s)
        return len(w) > 10 and all(k in j and abs(j[k][1]) < rate for j in w for k in ('left_flap', 'right_flap'))

    def flapping(self, window_s=0.3, stroke=1.0):
        """Both wings sweep more than `stroke` rad over the last `window_s` of joint states."""
        w = self._flap_window(window_s)
        keys = ('left_flap', 'right_flap')
        return len(w) > 10 and all(k in j for j in w for k in keys) and all(
            max(j[k][0] for j in w) - min(j[k][0] for j in w) > stroke for k in keys)
