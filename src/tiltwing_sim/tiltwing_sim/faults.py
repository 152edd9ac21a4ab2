"""Injected sensor and actuator faults of the simulated plant (pure Python, no rclpy).

The simulator knows exactly which faults it injects; the stack must find them out from
what it can observe (wing angles, tilt feedback, thrust). This module is the plant side
only: it turns commands into what a faulty actuator does, and true measurements into what
a faulty sensor reports. sim_node applies it and reports the injected state on a
sim-only diagnostics status, so tests can correlate the stack's own detection with it.

Faults (``side`` is ``left``, ``right`` or ``both``; times in simulated seconds):

=============  =========================================================  ================
kind           effect                                                     value (default)
=============  =========================================================  ================
dropout        no flapping-angle sample of that wing is published          unused
freeze         the flapping angle stays at its value at the fault onset,   unused
               velocity 0 (a sensor whose register stopped updating)
noise          zero-mean Gaussian noise of ``value`` rad (1 sigma) on the  sigma, rad (0.2)
               flapping angle (a noise burst: give a duration)
reset          ``duration_s`` without samples (the sensor restarting),     jump, rad (0.5)
               then the angle offset by ``value`` rad until cleared
tilt_stuck     the tilt servo stays where it was at the onset              unused
tilt_slow      the tilt servo's setpoint moves at most ``value`` rad/s     rate, rad/s (0.3)
weak_motor     that side's motor command scaled by ``value``               scale (0.5)
=============  =========================================================  ================

A fault starts at ``start_s`` and lasts ``duration_s`` (0: until cleared; for ``reset``
the gap, which must be > 0). Command text, as taken by sim_node's ``fault_command``
parameter and (with ``@start_s``) its ``fault_schedule``::

    kind:side[:value][/duration_s][@start_s]     e.g.  dropout:left/0.5   weak_motor:right:0.6
    clear | clear:kind | clear:kind:side         end faults
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import random
from typing import Dict, List, Optional, Sequence, Tuple

SIDES = ('left', 'right')
SENSOR_KINDS = ('dropout', 'freeze', 'noise', 'reset')
ACTUATOR_KINDS = ('tilt_stuck', 'tilt_slow', 'weak_motor')
KINDS = SENSOR_KINDS + ACTUATOR_KINDS
#: kind -> (default value, lo, hi) of `value`; None: the kind takes no value.
VALUE_RANGE: Dict[str, Optional[Tuple[float, float, float]]] = {
    'dropout': None, 'freeze': None, 'tilt_stuck': None,
    'noise': (0.2, 1e-6, math.pi),
    'reset': (0.5, -math.pi, math.pi),
    'tilt_slow': (0.3, 1e-3, 100.0),
    'weak_motor': (0.5, 0.0, 1.0),
}
MAX_DURATION_S = 3600.0
DEFAULT_RESET_GAP_S = 0.05


@dataclass(frozen=True)
class Fault:
    kind: str
    side: str            # 'left' or 'right' (a 'both' request becomes two faults)
    start_s: float
    duration_s: float = 0.0
    value: Optional[float] = None

    def active(self, t: float) -> bool:
        return t >= self.start_s and (self.duration_s <= 0.0 or self.kind == 'reset'
                                      or t < self.start_s + self.duration_s)

    def describe(self) -> str:
        v = '' if self.value is None else f' value={self.value:g}'
        d = 'until cleared' if self.duration_s <= 0.0 else f'for {self.duration_s:g} s'
        if self.kind == 'reset':
            d = f'gap {self.duration_s:g} s, then offset until cleared'
        return f'{self.kind} {self.side} from t={self.start_s:.3f} s {d}{v}'


def _num(text: str, what: str, lo: float, hi: float) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"fault {what} {text!r} is not a number; allowed [{lo:g}, {hi:g}]") from None
    if not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f'fault {what} = {text} is out of range; allowed [{lo:g}, {hi:g}]')
    return v


def parse(text: str, now_s: float = 0.0) -> List[Fault]:
    """Faults of one command ``kind:side[:value][/duration_s][@start_s]`` (start default now_s).

    ValueError names the part that is wrong and what is allowed.
    """
    body = text.strip()
    start = now_s
    if '@' in body:
        body, at = body.split('@', 1)
        start = _num(at, 'start time (after @)', 0.0, 1e9)
    duration = 0.0
    if '/' in body:
        body, dur = body.split('/', 1)
        duration = _num(dur, 'duration (after /)', 0.0, MAX_DURATION_S)
    parts = body.split(':')
    kind = parts[0]
    if kind not in KINDS:
        raise ValueError(f'fault kind {kind!r}: allowed one of {", ".join(KINDS)} (or clear)')
    if len(parts) < 2 or parts[1] not in SIDES + ('both',):
        raise ValueError(f"fault {kind!r} needs a side: {kind}:left, {kind}:right or {kind}:both")
    rng = VALUE_RANGE[kind]
    if len(parts) > 3 or (rng is None and len(parts) == 3):
        raise ValueError(f'fault {text!r}: {kind} takes ' + ('no value' if rng is None else 'one value'))
    value = None
    if rng is not None:
        value = _num(parts[2], f'{kind} value', rng[1], rng[2]) if len(parts) == 3 else rng[0]
    if kind == 'reset' and duration <= 0.0:
        duration = DEFAULT_RESET_GAP_S
    sides = SIDES if parts[1] == 'both' else (parts[1],)
    return [Fault(kind, s, start, duration, value) for s in sides]


def parse_clear(text: str) -> Optional[Tuple[Optional[str], Optional[str]]]:
    """(kind or None, side or None) for a ``clear[:kind[:side]]`` command, None if not one."""
    parts = text.strip().split(':')
    if parts[0] != 'clear':
        return None
    kind = parts[1] if len(parts) > 1 and parts[1] else None
    side = parts[2] if len(parts) > 2 and parts[2] else None
    if kind is not None and kind not in KINDS:
        raise ValueError(f'clear: fault kind {kind!r}: allowed one of {", ".join(KINDS)}')
    if side is not None and side not in SIDES + ('both',):
        raise ValueError(f'clear: side {side!r}: allowed left, right or both')
    if len(parts) > 3:
        raise ValueError(f'{text!r}: expected clear, clear:kind or clear:kind:side')
    return kind, (None if side == 'both' else side)


def parse_schedule(text: str) -> List[Fault]:
    """``cmd@t; cmd@t; ...`` (every item needs its @start_s), sorted by start."""
    out = []
    for item in filter(None, (s.strip() for s in text.split(';'))):
        if '@' not in item:
            raise ValueError(f'fault_schedule item {item!r}: expected kind:side[:value][/duration_s]@start_s')
        out += parse(item)
    return sorted(out, key=lambda f: f.start_s)


class FaultInjector:
    """The plant's injected faults; `apply_*` are called every step / every publication."""

    def __init__(self, seed: int = 0):
        self._rng = random.Random(seed)
        self.faults: List[Fault] = []
        self._held: Dict[Tuple[str, str], float] = {}   # freeze value / stuck tilt, per (kind, side)
        self._slow_out: List[Optional[float]] = [None, None]
        self.version = 0                                  # bumps on every change (diagnostics)

    # -- management ----------------------------------------------------------------------
    def add(self, faults: Sequence[Fault]) -> None:
        for f in faults:
            # one fault per (kind, side): a new one replaces the old
            self.faults = [g for g in self.faults if (g.kind, g.side) != (f.kind, f.side)]
            self._held.pop((f.kind, f.side), None)
            if f.kind == 'tilt_slow':
                self._slow_out[SIDES.index(f.side)] = None
            self.faults.append(f)
        self.version += 1

    def clear(self, kind: Optional[str] = None, side: Optional[str] = None) -> int:
        keep = [f for f in self.faults if not ((kind is None or f.kind == kind) and (side is None or f.side == side))]
        n = len(self.faults) - len(keep)
        for f in self.faults:
            if f not in keep:
                self._held.pop((f.kind, f.side), None)
        self.faults = keep
        self.version += 1
        return n

    def command(self, text: str, now_s: float) -> str:
        """Apply one `fault_command` text; returns what was done. ValueError if malformed."""
        c = parse_clear(text)
        if c is not None:
            n = self.clear(*c)
            return f'cleared {n} fault(s)'
        faults = parse(text, now_s)
        self.add(faults)
        return 'injected ' + '; '.join(f.describe() for f in faults)

    def active(self, t: float) -> List[Fault]:
        return [f for f in self.faults if f.active(t)]

    def _get(self, kind: str, k: int, t: float) -> Optional[Fault]:
        for f in self.faults:
            if f.kind == kind and f.side == SIDES[k] and f.active(t):
                return f
        return None

    def any_active(self, t: float) -> bool:
        return any(f.active(t) for f in self.faults)

    # -- actuators (every integration step) -----------------------------------------------
    def apply_motor(self, cmd: Sequence[float], t: float) -> List[float]:
        out = [float(cmd[0]), float(cmd[1])]
        for k in range(2):
            f = self._get('weak_motor', k, t)
            if f is not None:
                out[k] *= f.value
        return out

    def apply_tilt(self, cmd: Sequence[float], t: float, dt: float,
                   true_tilt: Optional[Sequence[float]] = None) -> List[float]:
        """Tilt setpoints the faulty servos follow. `true_tilt` is needed at a stuck onset."""
        out = [float(cmd[0]), float(cmd[1])]
        for k in range(2):
            f = self._get('tilt_stuck', k, t)
            if f is not None:
                key = ('tilt_stuck', SIDES[k])
                if key not in self._held:
                    self._held[key] = float(true_tilt[k]) if true_tilt is not None else out[k]
                out[k] = self._held[key]
                continue
            f = self._get('tilt_slow', k, t)
            if f is None:
                self._slow_out[k] = None
                continue
            prev = self._slow_out[k]
            if prev is None:
                prev = float(true_tilt[k]) if true_tilt is not None else out[k]
            step = f.value * dt
            self._slow_out[k] = prev + max(-step, min(step, out[k] - prev))
            out[k] = self._slow_out[k]
        return out

    def needs_true_tilt(self, t: float) -> bool:
        """Whether apply_tilt needs the true tilt now (a stuck or slow servo fault just began)."""
        for k in range(2):
            if self._get('tilt_stuck', k, t) is not None and ('tilt_stuck', SIDES[k]) not in self._held:
                return True
            if self._get('tilt_slow', k, t) is not None and self._slow_out[k] is None:
                return True
        return False

    # -- sensors (every joint-state publication) --------------------------------------------
    def apply_flap(self, k: int, phi: float, velocity: float, t: float) -> Optional[Tuple[float, float]]:
        """(angle, velocity) wing k's sensor reports at t, or None if it reports nothing."""
        if self._get('dropout', k, t) is not None:
            return None
        f = self._get('reset', k, t)
        if f is not None:
            if t < f.start_s + f.duration_s:
                return None
            phi += f.value
        f = self._get('freeze', k, t)
        if f is not None:
            key = ('freeze', SIDES[k])
            if key not in self._held:
                self._held[key] = phi
            return self._held[key], 0.0
        f = self._get('noise', k, t)
        if f is not None:
            phi += self._rng.gauss(0.0, f.value)
        return phi, velocity
