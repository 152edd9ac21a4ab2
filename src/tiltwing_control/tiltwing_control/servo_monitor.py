"""Tilt-servo monitor: is each stroke-plane servo following its command? Pure core (no rclpy).

The mode manager commands each tilt through the mixer's rate limit and sees the servo's
measured angle on ``wings/joint_states`` (``left_tilt``/``right_tilt``; the simulated plant
publishes the true servo angle, the HAL only its own rate-limited setpoint). A healthy servo
moves toward the last command at up to ``servo_rate_rad_per_s`` and its feedback lags the
command by up to ``max_lag_s`` (transport, the servo's own delay, clock skew between the
command's and the sample's time stamps). The monitor runs that servo model on the commands
(``e(t)``: starts at the measured angle, moves toward the command at the servo's slew) and,
for a sample measured at ``t``, takes the *envelope* of the model over ``[t - max_lag_s, t]``:
a healthy servo is inside it, whatever its lag up to ``max_lag_s``. The tracking error is the
distance of the sample from the envelope.

* **Detection**: error above ``error_threshold_rad`` on every sample for ``detect_time_s``
  -> fault. A line fitted to those samples tells ``stuck`` (it moved less than
  ``stuck_motion_rad`` over the interval) from ``slow`` (it moved, not fast enough). The error
  exceeds the threshold once the command has been more than ``error_threshold_rad`` from the
  servo for ``max_lag_s``, so a stuck servo is declared within
  ``max_lag_s + detect_time_s`` (+ one sample) of the command leaving it by that much.
* **Handling** (``pins``): a faulty side is held at its measured angle (latched; re-latched
  only when the servo is seen to creep by more than ``stuck_motion_rad``), which the mixer
  takes as a pinned actuator (``Mixer.allocate(pinned=...)``); its command is that angle.
* **Recovery**: a pinned servo's command equals its angle, so the error says nothing about
  it. Every ``probe_period_s`` its *command* moves by ``probe_step_rad`` (toward the mode's
  trim; ``probe_targets``) for ``probe_step_rad / servo_rate_rad_per_s + max_lag_s`` (the
  time a healthy servo needs) plus ``detect_time_s`` (the evaluation window), while the mixer
  keeps allocating around the *measured* angle (so a stuck servo costs no moment, and one that
  follows is compensated as it moves); the servo has recovered if the mean of its samples in
  that window is within ``recover_error_rad`` of the probe target (hysteresis:
  ``recover_error_rad`` < ``error_threshold_rad``), otherwise it stays pinned (and is
  re-classified from how far it moved).

Times are the node clock's (simulated or wall), in s, for the commands *and* the samples
(the mode manager times a sample at its receipt: then ``max_lag_s`` bounds the round trip
command -> servo -> sample -> node in one clock, and a lag of the node's /clock behind the
samples' stamps is not read as servo lag); angles in rad; ``side`` 0 = left, 1 = right.
Inputs are validated (ValueError naming the field and the allowed range); time going
backwards raises ``TimeWentBack`` (a ValueError; the node resets the monitor).
"""

from __future__ import annotations

import bisect
from collections import deque
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from .validation import check_range, check_time

SIDES = ('left', 'right')
OK, STUCK, SLOW = 'ok', 'stuck', 'slow'
TILT_LIMIT_RAD = math.pi / 2.0
# Model history kept beyond the lag window (a sample may be stamped earlier than the last
# commands: transport, clock skew).
_HISTORY_MARGIN_S = 0.25
# The pin is the mean of this many latest samples (10 ms at 500 Hz): where the servo is,
# with the sensor noise averaged down.
_RECENT_SAMPLES = 5


class TimeWentBack(ValueError):
    """A time stamp earlier than the previous one (the clock restarted): reset the monitor."""


@dataclass(frozen=True)
class ServoMonitorConfig:
    """Thresholds of the monitor (ROS parameters ``tilt_monitor.*``, docs/control.md)."""

    enabled: bool = True
    servo_rate_rad_per_s: float = 10.5     # the sim's micro servo (0.1 s / 60 deg)
    max_lag_s: float = 0.1
    error_threshold_rad: float = 0.05
    recover_error_rad: float = 0.02
    detect_time_s: float = 0.1
    stuck_motion_rad: float = 0.01
    probe_period_s: float = 1.0
    probe_step_rad: float = 0.1

    def __post_init__(self):
        check_range('servo_rate_rad_per_s', self.servo_rate_rad_per_s, 0.01, 1000.0)
        check_range('max_lag_s', self.max_lag_s, 0.0, 2.0)
        check_range('error_threshold_rad', self.error_threshold_rad, 1e-4, 1.0)
        check_range('recover_error_rad', self.recover_error_rad, 1e-4, self.error_threshold_rad)
        check_range('detect_time_s', self.detect_time_s, 0.0, 10.0)
        check_range('stuck_motion_rad', self.stuck_motion_rad, 0.0, 1.0)
        check_range('probe_period_s', self.probe_period_s, 0.01, 600.0)
        # A probe must be able to tell a servo that stays from one that follows.
        check_range('probe_step_rad', self.probe_step_rad, self.recover_error_rad, math.pi / 4)

    @property
    def probe_settle_s(self) -> float:
        """Time a healthy servo needs to reach a probe target (slew + lag)."""
        return self.probe_step_rad / self.servo_rate_rad_per_s + self.max_lag_s


@dataclass(frozen=True)
class SideStatus:
    state: str                      # 'ok' | 'stuck' | 'slow'
    since_s: Optional[float]        # when the state began (None: never changed)
    measured_rad: Optional[float]   # last sample
    commanded_rad: Optional[float]  # last command
    error_rad: Optional[float]      # last tracking error (distance from the model envelope)
    pinned_rad: Optional[float]     # value the mixer holds it at (faulty), or None
    probing: bool
    faults: int                     # faults declared so far
    recoveries: int


class _Line:
    """Least-squares line through (t, m) samples (times relative to the first, for conditioning)."""

    def __init__(self):
        self.t0 = None
        self.x_last = 0.0
        self.n = 0
        self.st = self.sm = self.stt = self.stm = 0.0

    def add(self, t, m):
        if self.t0 is None:
            self.t0 = t
        x = t - self.t0
        self.x_last = x
        self.n += 1
        self.st += x
        self.sm += m
        self.stt += x * x
        self.stm += x * m

    def mean(self) -> float:
        return self.sm / self.n

    def fit(self) -> Tuple[float, float]:
        """(line value at the last sample, its change from the first sample to the last)."""
        n = self.n
        den = n * self.stt - self.st * self.st
        if n < 2 or den <= 1e-18:
            return self.mean(), 0.0
        slope = (n * self.stm - self.st * self.sm) / den
        return self.mean() + slope * (self.x_last - self.st / n), slope * self.x_last


class _Side:
    def __init__(self):
        self.state = OK
        self.since = None
        self.faults = 0
        self.recoveries = 0
        self.meas: Optional[Tuple[float, float]] = None   # (t, m) last sample
        self.recent = deque(maxlen=_RECENT_SAMPLES)        # the last few angles (pin value)
        self.cmd: Optional[float] = None
        self.error: Optional[float] = None
        # servo model: from ts[k] on, the angle moves from es[k] toward cs[k]
        self.ts: List[float] = []
        self.es: List[float] = []
        self.cs: List[float] = []
        self.bad = None                 # _Line of the samples while the error is above the threshold
        self.pin = None
        self.creep = None               # running mean of the samples since the pin was latched
        self.next_probe = None
        self.probe = None               # (start, target, eval_start, end)
        self.probe_line = None          # _Line of the samples in the probe's evaluation window
        self.probe_all = None           # _Line of every sample of the probe (how far it moved)

    def model_at(self, t, rate):
        """Model angle at t (t >= ts[0])."""
        k = max(bisect.bisect_right(self.ts, t) - 1, 0)
        ek, ck = self.es[k], self.cs[k]
        step = rate * (t - self.ts[k])
        return ek + max(-step, min(step, ck - ek))

    def clear_model(self):
        self.ts, self.es, self.cs = [], [], []


class TiltServoMonitor:
    """Per-side stuck / slow detection, pinning, probing and recovery (see the module doc)."""

    def __init__(self, config: Optional[ServoMonitorConfig] = None):
        self.config = config or ServoMonitorConfig()
        self._sides = [_Side(), _Side()]
        self._t_cmd = None

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything (clock jump, monitor re-enabled): every side healthy, no pin."""
        self._sides = [_Side(), _Side()]
        self._t_cmd = None

    def reconfigure(self, config: ServoMonitorConfig) -> None:
        """New thresholds; a side in a fault stays in it (and pinned) until a probe says otherwise."""
        self.config = config
        if not config.enabled:
            self.reset()

    @property
    def states(self) -> Tuple[str, str]:
        return self._sides[0].state, self._sides[1].state

    def status(self, side: int) -> SideStatus:
        s = self._sides[_check_side(side)]
        return SideStatus(s.state, s.since, None if s.meas is None else s.meas[1], s.cmd, s.error,
                          s.pin if s.state != OK else None, s.probe is not None, s.faults, s.recoveries)

    # ---------------------------------------------------------------- inputs
    def command(self, t_s: float, tilt_rad: Sequence[float]) -> None:
        """The tilts commanded (published) at ``t_s`` [left, right], rad."""
        c = self.config
        if not c.enabled:
            return
        t = _check_time('t_s', t_s, self._t_cmd)
        vals = _check_pair('tilt_rad', tilt_rad, allow_none=False)
        self._t_cmd = t
        rate = c.servo_rate_rad_per_s
        for s, v in zip(self._sides, vals):
            s.cmd = v
            if not s.ts:
                if s.meas is not None:          # the model starts from a measured angle
                    s.ts, s.es, s.cs = [t], [s.meas[1]], [v]
                continue
            if t == s.ts[-1]:
                s.cs[-1] = v
            else:
                e = s.model_at(t, rate)
                s.ts.append(t)
                s.es.append(e)
                s.cs.append(v)
            # keep one entry older than the window any late sample can ask about (pruned in
            # chunks: list slicing, not one pop per command)
            horizon = t - c.max_lag_s - _HISTORY_MARGIN_S
            if len(s.ts) > 64 and s.ts[32] < horizon:
                k = bisect.bisect_right(s.ts, horizon) - 1
                del s.ts[:k], s.es[:k], s.cs[:k]

    def measure(self, t_s: float, tilt_rad: Sequence[Optional[float]]) -> List[str]:
        """Samples of the measured tilts at ``t_s`` ([left, right], rad; None: no sample of
        that side). Returns the state changes as log lines (one per change)."""
        c = self.config
        if not c.enabled:
            return []
        t = check_time('t_s', t_s)
        vals = _check_pair('tilt_rad', tilt_rad, allow_none=True)
        events = []
        for k, (s, m) in enumerate(zip(self._sides, vals)):
            if m is None:
                continue
            if s.meas is not None and t < s.meas[0]:
                _check_time(f'measurement time ({SIDES[k]})', t, s.meas[0])
            s.meas = (t, m)
            s.recent.append(m)
            if s.state == OK:
                ev = self._judge(k, s, t, m)
            else:
                ev = self._while_faulty(k, s, t, m)
            if ev:
                events.append(ev)
        return events

    def pins(self, t_s: float, toward_rad: Sequence[float] = (0.0, 0.0)) -> Dict[str, float]:
        """``{'tilt_left': rad, ...}`` for the mixer: each faulty side at its measured angle
        (the latched pin; during a probe the latest samples, as the servo may be moving).
        Probes start here, toward ``toward_rad`` (e.g. the mode's trim tilts); while one runs
        ``probe_targets`` gives the command to publish for that side instead."""
        c = self.config
        out = {}
        if not c.enabled:
            return out
        t = check_time('t_s', t_s)
        toward = _check_pair('toward_rad', toward_rad, allow_none=False)
        for k, s in enumerate(self._sides):
            if s.state == OK or s.pin is None:
                continue
            if s.probe is not None and t > s.probe[3] + c.max_lag_s:
                self._end_probe(s, t)     # no samples came to judge it: stays faulty
            if s.probe is None and s.next_probe is not None and t >= s.next_probe:
                sign = 1.0 if toward[k] >= s.pin else -1.0
                target = max(-TILT_LIMIT_RAD, min(TILT_LIMIT_RAD, s.pin + sign * c.probe_step_rad))
                if abs(target - s.pin) < c.recover_error_rad:      # at the limit: probe the other way
                    target = s.pin - sign * c.probe_step_rad
                ev = t + c.probe_settle_s
                s.probe = (t, target, ev, ev + c.detect_time_s)
                s.probe_line, s.probe_all = _Line(), _Line()
            out[f'tilt_{SIDES[k]}'] = s.pin if s.probe is None else sum(s.recent) / len(s.recent)
        return out

    def probe_targets(self) -> Dict[int, float]:
        """{side: probe target} of the probes running (the command to publish for that side)."""
        return {k: s.probe[1] for k, s in enumerate(self._sides) if s.probe is not None}

    # ---------------------------------------------------------------- logic
    def _envelope_error(self, s: _Side, t: float, m: float) -> Optional[float]:
        c = self.config
        a = t - c.max_lag_s
        if not s.ts or s.ts[0] > a:
            return None                 # the model does not cover the lag window yet
        rate = c.servo_rate_rad_per_s
        ea, eb = s.model_at(a, rate), s.model_at(t, rate)
        lo, hi = min(ea, eb), max(ea, eb)
        # between history points the model moves monotonically: the extremes are at the
        # window ends or at history points inside it
        i, j = bisect.bisect_right(s.ts, a), bisect.bisect_right(s.ts, t)
        if j > i:
            inner = s.es[i:j]
            lo, hi = min(lo, min(inner)), max(hi, max(inner))
        return max(lo - m, m - hi, 0.0)

    def _judge(self, k: int, s: _Side, t: float, m: float) -> Optional[str]:
        c = self.config
        err = self._envelope_error(s, t, m)
        s.error = err
        if err is None:
            return None
        if err <= c.error_threshold_rad:
            s.bad = None
            return None
        if s.bad is None:
            s.bad = _Line()
        s.bad.add(t, m)
        if t - s.bad.t0 < c.detect_time_s:
            return None
        moved = s.bad.fit()[1]
        state = STUCK if abs(moved) < c.stuck_motion_rad else SLOW
        held_s = t - s.bad.t0
        self._fault(s, t, state, sum(s.recent) / len(s.recent))
        return (f'tilt servo {SIDES[k]} {state}: measured {m:.3f} rad, commanded {s.cmd:.3f} rad '
                f'(outside the servo model by {err:.3f} rad > {c.error_threshold_rad:g} for '
                f'{held_s:.3f} s; moved {moved:+.3f} rad); the mixer holds it at {s.pin:.3f} rad')

    def _fault(self, s: _Side, t: float, state: str, pin: float) -> None:
        s.state, s.since = state, t
        s.faults += 1
        s.pin = max(-TILT_LIMIT_RAD, min(TILT_LIMIT_RAD, pin))
        s.creep = _Line()
        s.bad = None
        s.probe = None
        s.next_probe = t + self.config.probe_period_s

    def _end_probe(self, s: _Side, t: float) -> None:
        s.probe = s.probe_line = s.probe_all = None
        s.next_probe = t + self.config.probe_period_s

    def _while_faulty(self, k: int, s: _Side, t: float, m: float) -> Optional[str]:
        c = self.config
        s.error = None if s.pin is None else abs(m - (s.probe[1] if s.probe else s.pin))
        if s.probe is None:
            # a creeping servo: follow it (in steps) so the mixer knows where it is
            s.creep.add(t, m)
            if s.creep.n >= 5 and abs(s.creep.mean() - s.pin) > c.stuck_motion_rad:
                s.pin = max(-TILT_LIMIT_RAD, min(TILT_LIMIT_RAD, s.creep.mean()))
                s.creep = _Line()
            return None
        start, target, ev_start, end = s.probe
        if t >= start:
            s.probe_all.add(t, m)
        if t >= ev_start:
            s.probe_line.add(t, m)
        if t < end:
            return None
        line = s.probe_line
        moved = s.probe_all.fit()[1] if s.probe_all.n else 0.0
        if line.n and abs(line.mean() - target) <= c.recover_error_rad:
            old = s.state
            s.state, s.since = OK, t
            s.recoveries += 1
            s.pin = s.probe = s.probe_line = s.probe_all = s.bad = None
            # restart the model from the servo's angle: the pin is released from there
            s.clear_model()
            return (f'tilt servo {SIDES[k]} follows again (was {old}): probe to {target:.3f} rad '
                    f'reached {line.mean():.3f} rad; released to the mixer')
        new_pin = sum(s.recent) / len(s.recent)       # where it is now (a slow one moved)
        self._end_probe(s, t)
        s.pin = max(-TILT_LIMIT_RAD, min(TILT_LIMIT_RAD, new_pin))
        s.creep = _Line()
        state = STUCK if abs(moved) < c.stuck_motion_rad else SLOW
        if state != s.state:
            old, s.state, s.since = s.state, state, t
            return (f'tilt servo {SIDES[k]} now {state} (was {old}): probe to {target:.3f} rad moved it '
                    f'{moved:+.3f} rad to {m:.3f} rad; held at {s.pin:.3f} rad')
        return None


def _check_time(name, t_s, previous_s):
    t = check_time(name, t_s)
    if previous_s is not None and t < previous_s:
        try:
            check_time(name, t, previous_s)
        except ValueError as exc:
            raise TimeWentBack(str(exc)) from None
    return t


def _check_side(side) -> int:
    if side not in (0, 1):
        raise ValueError(f'side = {side!r} outside the allowed range {{0 (left), 1 (right)}}')
    return side


def _check_pair(name: str, values, allow_none: bool) -> List[Optional[float]]:
    try:
        vals = list(values)
    except TypeError:
        raise ValueError(f'{name} must be [left, right], got {values!r}') from None
    if len(vals) != 2:
        raise ValueError(f'{name} must have exactly 2 elements [left, right], got {len(vals)}')
    out = []
    for side, v in zip(SIDES, vals):
        if v is None and allow_none:
            out.append(None)
            continue
        out.append(check_range(f'{name}[{side}]', v, -TILT_LIMIT_RAD, TILT_LIMIT_RAD))
    return out
