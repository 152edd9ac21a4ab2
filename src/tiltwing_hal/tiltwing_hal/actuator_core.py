"""Actuator output core: ESC and tilt-servo pulse mapping, arming, limits, failsafe (no rclpy).

Motors (``actuators/motor_command``, ``[left, right]`` in [-1, 1], positive =
flapping direction):

* bidirectional ESC: |u| < deadband -> neutral pulse; u > 0 maps linearly from
  ``forward_start_us`` to ``forward_max_us``; u < 0 from ``reverse_start_us``
  to ``reverse_max_us`` (the glide-mode servo use of the motor);
* unidirectional ESC: 0 (or anything below the deadband) -> ``stop_us``
  (= neutral), u > 0 -> ``forward_start_us`` .. ``forward_max_us``, u < 0 is
  clamped to 0 with a warning;
* ``reverse: true`` flips the sign for a motor wired the other way.

Tilts (``actuators/tilt_command``, β in rad): per side a piecewise-linear map
through three calibrated points ``pulse_at_minus90_us`` (β = -π/2),
``pulse_at_0_us`` and ``pulse_at_plus90_us``, with ``direction`` -1 for a
servo mounted mirrored; β limited to ±``tilt_limit_rad`` (≤ π/2) and the
pulse to [``min_us``, ``max_us``].

Arming: from start the ESCs get the neutral (stop) pulse for ``arm_time_s``;
only then, and only once the motor command has been within the deadband
(or absent), are motor commands passed. Rate limits: motor command slew
(1/s) and tilt slew (rad/s). Failsafe: no motor command for
``command_timeout_s``, or a NaN/inf/out-of-range command on either topic,
puts the motors to neutral at once and holds the tilts, with the reason
recorded; a valid motor command (within the deadband first, if
``failsafe_latch``) ends it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

RANGE_TOLERANCE = 1e-9
HALF_PI = math.pi / 2.0


@dataclass
class EscConfig:
    channel: int
    bidirectional: bool = True
    neutral_us: float = 1500.0
    forward_start_us: float = 1540.0
    forward_max_us: float = 2000.0
    reverse_start_us: float = 1460.0
    reverse_max_us: float = 1000.0
    deadband: float = 0.02
    reverse: bool = False

    def __post_init__(self):
        if not 0.0 <= self.deadband < 1.0:
            raise ValueError(f'deadband must be in [0, 1), got {self.deadband}')
        if self.bidirectional:
            if not (self.reverse_max_us < self.reverse_start_us <= self.neutral_us
                    <= self.forward_start_us < self.forward_max_us):
                raise ValueError('bidirectional ESC pulses must satisfy reverse_max < reverse_start <= '
                                 'neutral <= forward_start < forward_max')
        elif not (self.neutral_us <= self.forward_start_us < self.forward_max_us):
            raise ValueError('unidirectional ESC pulses must satisfy stop (neutral) <= forward_start < forward_max')

    def pulse_us(self, u: float) -> float:
        """Pulse for a command already validated and limited to [-1, 1]."""
        if self.reverse:
            u = -u
        db = self.deadband
        if not self.bidirectional and u < 0:
            u = 0.0
        if abs(u) < db or u == 0.0:
            return self.neutral_us
        x = (abs(u) - db) / (1.0 - db) if db < 1.0 else 1.0
        x = min(max(x, 0.0), 1.0)
        if u > 0:
            return self.forward_start_us + x * (self.forward_max_us - self.forward_start_us)
        return self.reverse_start_us + x * (self.reverse_max_us - self.reverse_start_us)


@dataclass
class ServoConfig:
    channel: int
    pulse_at_minus90_us: float = 1000.0
    pulse_at_0_us: float = 1500.0
    pulse_at_plus90_us: float = 2000.0
    direction: int = 1
    min_us: float = 900.0
    max_us: float = 2100.0

    def __post_init__(self):
        if int(self.direction) not in (-1, 1):
            raise ValueError(f'servo direction must be +1 or -1, got {self.direction}')
        p = (self.pulse_at_minus90_us, self.pulse_at_0_us, self.pulse_at_plus90_us)
        if not (p[0] < p[1] < p[2] or p[0] > p[1] > p[2]):
            raise ValueError(f'servo calibration points must be monotonic, got {p}')
        if not self.min_us < self.max_us:
            raise ValueError('servo min_us must be below max_us')

    def pulse_us(self, beta: float) -> float:
        b = self.direction * beta
        if b >= 0:
            us = self.pulse_at_0_us + (b / HALF_PI) * (self.pulse_at_plus90_us - self.pulse_at_0_us)
        else:
            us = self.pulse_at_0_us + (-b / HALF_PI) * (self.pulse_at_minus90_us - self.pulse_at_0_us)
        return min(max(us, self.min_us), self.max_us)


@dataclass
class ActuatorLimits:
    command_timeout_s: float = 0.25
    arm_time_s: float = 2.0
    motor_limit: float = 1.0           # |u| ceiling
    motor_rate_per_s: float = 8.0      # slew of the motor command (full range in 0.25 s)
    tilt_limit_rad: float = HALF_PI
    tilt_rate_rad_s: float = 8.0
    failsafe_latch: bool = False       # leave failsafe only through a command within the deadband
    tilt_startup_rad: float = 0.0

    def __post_init__(self):
        if not 0 < self.tilt_limit_rad <= HALF_PI + 1e-12:
            raise ValueError(f'tilt_limit_rad must be in (0, π/2], got {self.tilt_limit_rad}')
        if not 0 < self.motor_limit <= 1.0:
            raise ValueError(f'motor_limit must be in (0, 1], got {self.motor_limit}')


@dataclass
class Output:
    pulses_us: dict           # channel -> pulse width, µs
    motors: tuple             # the motor commands in effect (after limits)
    tilts: tuple              # the tilt setpoints in effect (rad)
    state: str                # 'arming', 'armed', 'failsafe'
    failsafe_reason: str


@dataclass
class ActuatorCore:
    escs: tuple               # (left, right) EscConfig
    servos: tuple             # (left, right) ServoConfig
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)

    def __post_init__(self):
        self.events = []
        self.rejections = {}
        self.start(0.0)

    # -- lifecycle ---------------------------------------------------------------------
    def start(self, t: float) -> None:
        self.t_start = t
        self.state = 'arming'
        self.failsafe_reason = ''
        self._motor_target = [0.0, 0.0]
        self._motor_out = [0.0, 0.0]
        ts = max(-self.limits.tilt_limit_rad, min(self.limits.tilt_limit_rad, self.limits.tilt_startup_rad))
        self._tilt_target = [ts, ts]
        self._tilt_out = [ts, ts]
        self._last_motor_t = None
        self._last_update_t = t
        self._event(t, f'arming: ESCs at neutral for {self.limits.arm_time_s:.1f} s')

    def _event(self, t: float, text: str) -> None:
        self.events.append((t, text))

    def drain_events(self) -> list:
        ev, self.events = self.events, []
        return ev

    def _reject(self, field_name: str) -> None:
        self.rejections[field_name] = self.rejections.get(field_name, 0) + 1

    def _enter_failsafe(self, t: float, reason: str) -> None:
        if self.state != 'failsafe' or self.failsafe_reason != reason:
            self._event(t, f'FAILSAFE: {reason}: motors to neutral, tilts held')
        self.state = 'failsafe'
        self.failsafe_reason = reason
        self._motor_target = [0.0, 0.0]
        self._motor_out = [0.0, 0.0]
        self._tilt_target = list(self._tilt_out)

    # -- commands ----------------------------------------------------------------------
    @staticmethod
    def _check(values, topic: str, limit: float):
        """Return (list, None) or (None, reason) for a [left, right] command."""
        try:
            vals = [float(v) for v in values]
        except (TypeError, ValueError):
            return None, f'{topic}: not numbers'
        if len(vals) != 2:
            return None, f'{topic}.data: expected [left, right], got {len(vals)} values'
        for i, v in enumerate(vals):
            side = ('left', 'right')[i]
            if not math.isfinite(v):
                return None, f'{topic}.data[{i}] ({side}) is {v}: allowed ±{limit:.6g}'
            if abs(v) > limit + RANGE_TOLERANCE:
                return None, f'{topic}.data[{i}] ({side}) = {v:.6g} outside ±{limit:.6g}'
        return [max(-limit, min(limit, v)) for v in vals], None

    def motor_command(self, values, t: float) -> str | None:
        """Apply a motor command; returns the rejection reason or None."""
        vals, why = self._check(values, 'motor_command', 1.0)
        if vals is None:
            if 'expected [left, right]' in why:
                self._reject('motor_command.data (length)')
                return why  # a malformed message is dropped; the timeout still guards
            self._reject('motor_command.data (value)')
            self._enter_failsafe(t, why)
            return why
        self._last_motor_t = t
        lim = self.limits.motor_limit
        clamped = [max(-lim, min(lim, v)) for v in vals]
        note = None
        for i, esc in enumerate(self.escs):
            u = clamped[i] * (-1.0 if esc.reverse else 1.0)
            if not esc.bidirectional and u < 0:
                clamped[i] = 0.0
                note = f'motor_command.data[{i}] = {vals[i]:.3g}: negative on a unidirectional ESC, clamped to 0'
        if note:
            self._reject('motor_command.data (unidirectional)')
        within_db = all(abs(c) < esc.deadband or c == 0.0 for c, esc in zip(clamped, self.escs))
        if self.state == 'failsafe':
            if self.limits.failsafe_latch and not within_db:
                return note or 'failsafe latched: send a command within the deadband first'
            self.state = 'armed'
            self._event(t, f'failsafe cleared ({self.failsafe_reason}) by a valid motor command')
            self.failsafe_reason = ''
        if self.state == 'arming':
            if not within_db:
                self._motor_target = [0.0, 0.0]
                return note or 'arming: motor command ignored until the ESCs are armed'
        self._motor_target = clamped
        return note

    def tilt_command(self, values, t: float) -> str | None:
        lim = self.limits.tilt_limit_rad
        vals, why = self._check(values, 'tilt_command', HALF_PI)
        if vals is None:
            if 'expected [left, right]' in why:
                self._reject('tilt_command.data (length)')
                return why
            self._reject('tilt_command.data (value)')
            self._enter_failsafe(t, why)
            return why
        note = None
        out = []
        for i, v in enumerate(vals):
            if abs(v) > lim:
                note = f'tilt_command.data[{i}] = {v:.4g} rad clamped to ±{lim:.4g}'
            out.append(max(-lim, min(lim, v)))
        if note:
            self._reject('tilt_command.data (limit)')
        if self.state != 'failsafe':
            self._tilt_target = out
        return note

    # -- output ------------------------------------------------------------------------
    def update(self, t: float) -> Output:
        lim = self.limits
        dt = max(0.0, t - self._last_update_t)
        self._last_update_t = t
        if self.state == 'arming':
            if t - self.t_start >= lim.arm_time_s:
                self.state = 'armed'
                self._event(t, 'ESCs armed')
                # a command seen during arming is not replayed: start from neutral
                self._motor_target = [0.0, 0.0]
        if self.state == 'armed':
            armed_at = self.t_start + lim.arm_time_s
            ref = max(self._last_motor_t, armed_at) if self._last_motor_t is not None else armed_at
            if t - ref > lim.command_timeout_s:
                self._enter_failsafe(t, f'no motor command for {t - ref:.3f} s (timeout {lim.command_timeout_s:.3f} s)')
        if self.state == 'armed':
            step = lim.motor_rate_per_s * dt
            for i in range(2):
                d = self._motor_target[i] - self._motor_out[i]
                self._motor_out[i] += max(-step, min(step, d))
        else:
            self._motor_out = [0.0, 0.0]
        tstep = lim.tilt_rate_rad_s * dt
        for i in range(2):
            d = self._tilt_target[i] - self._tilt_out[i]
            self._tilt_out[i] += max(-tstep, min(tstep, d))
        pulses = {}
        for i in range(2):
            pulses[self.escs[i].channel] = self.escs[i].pulse_us(self._motor_out[i])
            pulses[self.servos[i].channel] = self.servos[i].pulse_us(self._tilt_out[i])
        return Output(pulses_us=pulses, motors=tuple(self._motor_out), tilts=tuple(self._tilt_out),
                      state=self.state, failsafe_reason=self.failsafe_reason)
