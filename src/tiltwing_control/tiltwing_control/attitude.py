"""Flight control: cascaded attitude and rate loops plus the outer (altitude, horizontal) loops.

Pure core (numpy only, no rclpy). Time is always passed in explicitly (seconds), so the
controller is deterministic and testable without a clock.

Output: the body wrench demand ``[force_z, torque_x, torque_y, torque_z]`` (N, N*m;
REP-103 ``base_link``: x forward, y left, z up) that the mode manager's active mixer turns
into motor and tilt commands (``control/wrench_command``).

Structure (docs/flight_control.md)::

    position / velocity setpoint ──> horizontal loop ──> acceleration (odom x, y) ─┐
    altitude setpoint ──────────────> altitude loop ───> acceleration (odom z) ────┤
                                                                                   v
        desired thrust vector m (a + g z) ──> attitude setpoint (tilt + heading) and
        collective thrust (its projection on the body z axis) ──> force_z
    attitude setpoint ──> attitude loop (quaternion error -> rate setpoint) ──>
        rate loop (PID, derivative on measurement, anti-windup; x inertia) ──> torques

**Flapping.** Mirror-synchronised wings shake the body at the flapping frequency f
(~10 Hz): the in-phase fore-aft wing force acts 30 mm above the centre of mass and
swings the body in pitch by tens of degrees per stroke (docs/sim_model.md). No actuator
here can follow that (the tilt servos are slower, and their pitch authority is a fraction
of the intra-cycle moment), so the loops are designed for the *cycle-averaged* motion:
every measurement (attitude, body rate, position, velocity) passes through a sliding
mean over exactly one flapping period, whose length follows the PLL's measured flapping
frequency (``wing_sync/status``). A moving average of length T has zeros at every
multiple of 1/T, so it removes the flapping fundamental and all its harmonics exactly,
at the cost of a pure delay of T/2 (50 ms at 10 Hz) that the gains are designed around.
The derivative of the averaged rate ``(w(t) - w(t - T)) / T`` carries no flapping ripple
either, so the D term acts on the measurement without amplifying the oscillation. A notch
cascade at f, 2f, ... (``filter.kind: notch``, less delay, only the tuned harmonics) and
raw samples (``none``) are the alternatives (``FilterConfig``).

Measured in free-flight simulation (docs/flight_control.md, "Hover design"): with the
identified routing (``rate.output_matrix``) and config/control_attitude.yaml the robot hovers
30 s with the tilt within 5 deg and the altitude within 3 cm, and flies a yaw turn and a dash;
the heading error (up to ~6 deg) and the latency margin are what is still missing.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Deque, Dict, Optional, Sequence, Tuple

import numpy as np

from .validation import check_choice, check_finite, check_range, check_time, check_vector, wrap_pi

# Flight-mode constants (equal to tiltwing_msgs/FlightMode).
IDLE, HOVER, DIRECTIONAL, GLIDE = 0, 1, 2, 3
FLAPPING = (HOVER, DIRECTIONAL)
AXES = ('roll', 'pitch', 'yaw')
G0 = 9.80665


# ============================================================================ quaternions
# Convention: (x, y, z, w), as geometry_msgs/Quaternion and the plant's orientation_xyzw;
# q rotates base_link vectors into odom (world) vectors.

def quat_normalise(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f'quaternion {q.tolist()} has no valid norm (allowed: any non-zero finite quaternion)')
    return q / n


def quat_multiply(a, b) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def quat_conjugate(q) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(r) -> np.ndarray:
    """Rotation matrix -> unit quaternion (x, y, z, w) with w >= 0 (Shepperd)."""
    r = np.asarray(r, dtype=float)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    if q[3] < 0.0:
        q = -q
    return q / np.linalg.norm(q)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """q = Rz(yaw) Ry(pitch) Rx(roll) (REP-103: roll about x, pitch about y, yaw about z)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def quat_to_euler(q) -> Tuple[float, float, float]:
    """(roll, pitch, yaw) of q = Rz(yaw) Ry(pitch) Rx(roll), rad."""
    x, y, z, w = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_of(q) -> float:
    """Heading: the direction of the body x axis projected on the horizontal plane, rad."""
    r = quat_to_matrix(q)
    return math.atan2(r[1, 0], r[0, 0])


def tilt_of(q) -> float:
    """Angle between the body z axis and the vertical, rad."""
    r = quat_to_matrix(q)
    return math.acos(max(-1.0, min(1.0, r[2, 2])))


def attitude_error(q, q_sp) -> np.ndarray:
    """Rotation vector (body frame, rad) that takes the setpoint attitude to the actual one.

    ``q_e = q_sp^-1 q``; the result is ``angle * axis`` of q_e (shortest way, |angle| <= pi).
    A positive component means the body is rotated positively about that axis relative to
    the setpoint, so the correction is negative.
    """
    qe = quat_multiply(quat_conjugate(q_sp), q)
    if qe[3] < 0.0:
        qe = -qe
    v = qe[:3]
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    angle = 2.0 * math.atan2(s, qe[3])
    return v * (angle / s)


def tilt_first_error(q, q_sp) -> np.ndarray:
    """Attitude error with the tilt and the heading separated (body frame, rad).

    x, y: the rotation vector from the setpoint's thrust axis to the body's, taken at the
    body's own heading; z: the heading error. Equal to ``attitude_error`` to first order,
    but a large heading error (a commanded turn) does not rotate the tilt error between
    roll and pitch, as the rotation vector of the whole error does (half the heading
    angle: 45 deg for a 90 deg turn), which would hand each tilt loop the other's error.
    """
    r_sp = quat_to_matrix(q_sp)
    b3 = r_sp[:, 2]
    yaw = yaw_of(q)
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    n = float(np.linalg.norm(b2))
    if n < 1e-6:               # setpoint thrust axis horizontal: no heading to hold
        return attitude_error(q, q_sp)
    b2 /= n
    q_tilt = matrix_to_quat(np.column_stack([np.cross(b2, b3), b2, b3]))
    e = attitude_error(q, q_tilt)
    e[2] = wrap_pi(yaw - yaw_of(q_sp))
    return e


# ============================================================================ filters
class CycleAverage:
    """Sliding mean over the last ``window_s`` of an irregularly sampled vector signal.

    The signal is taken as piecewise linear between samples and integrated exactly over
    ``[t_last - window_s, t_last]`` (the window start is interpolated), so the result is
    the true time average of the interpolant, independent of the sampling phase. With the
    window equal to the flapping period this is a comb filter: zero gain at f, 2f, 3f, ...
    and a pure delay of window_s / 2. Until the buffer spans a full window it averages what
    it has (start-up).
    """

    def __init__(self, dim: int, window_s: float, max_window_s: float):
        self.dim = int(dim)
        self.max_window_s = float(max_window_s)
        self._window = float(window_s)
        self._buf: Deque[Tuple[float, np.ndarray]] = deque()

    @property
    def window_s(self) -> float:
        return self._window

    @window_s.setter
    def window_s(self, value: float):
        self._window = min(float(value), self.max_window_s)

    def reset(self):
        self._buf.clear()

    def __len__(self):
        return len(self._buf)

    @property
    def last_time(self) -> Optional[float]:
        return self._buf[-1][0] if self._buf else None

    @property
    def latest(self) -> Optional[np.ndarray]:
        return self._buf[-1][1].copy() if self._buf else None

    def add(self, t: float, x) -> None:
        x = np.array(x, dtype=float).reshape(self.dim)     # a copy: a caller may reuse its array
        if self._buf and t <= self._buf[-1][0]:
            if t == self._buf[-1][0]:
                self._buf[-1] = (t, x)
                return
            raise ValueError(f't_s = {t:.6g} is earlier than the previous sample {self._buf[-1][0]:.6g} '
                             f'(allowed range [{self._buf[-1][0]:.6g}, inf))')
        self._buf.append((float(t), x))
        # keep one sample older than the longest window (for the interpolation at the edge)
        while len(self._buf) > 2 and self._buf[1][0] <= t - self.max_window_s:
            self._buf.popleft()

    def weights(self) -> Tuple[np.ndarray, np.ndarray, float, float]:
        """(times, weights, span, start): the mean is ``sum(w_i x_i) / span`` (w_i of the interpolant)."""
        n = len(self._buf)
        ts = np.fromiter((b[0] for b in self._buf), float, n)
        w = np.zeros(n)
        if n == 0:
            return ts, w, 0.0, math.nan
        t_end = ts[-1]
        start = t_end - self._window
        if n == 1 or self._window <= 0.0:
            w[-1] = 1.0
            return ts, w, 1.0, t_end
        start = max(start, ts[0])
        for i in range(n - 1, 0, -1):
            a, b = ts[i - 1], ts[i]
            if b <= start:
                break
            lo = max(a, start)
            h = b - a
            # integral over [lo, b] of the linear interpolant: weights on x_{i-1} and x_i
            # x(s) = x_{i-1} + (x_i - x_{i-1}) (s - a) / h
            u0 = (lo - a) / h
            # int_{u0}^{1} (1-u) du and int_{u0}^{1} u du, times h
            w[i - 1] += h * (0.5 * (1 - u0) ** 2)
            w[i] += h * (0.5 * (1 - u0 * u0))
        span = t_end - start
        if span <= 0.0:
            w[:] = 0.0
            w[-1] = 1.0
            return ts, w, 1.0, t_end
        return ts, w, span, start

    def value(self) -> Optional[np.ndarray]:
        if not self._buf:
            return None
        _, w, span, _ = self.weights()
        xs = np.array([b[1] for b in self._buf])
        return (w @ xs) / span

    def mean_time(self) -> Optional[float]:
        """Time the average stands for (middle of the window): the filter's delay reference."""
        if not self._buf:
            return None
        ts, w, span, _ = self.weights()
        return float(w @ ts / span)


class AttitudeAverage(CycleAverage):
    """Cycle average of unit quaternions (x, y, z, w): the chordal mean.

    The samples are sign-aligned with the newest (q and -q are the same attitude), averaged
    with the window weights and renormalised. For the +-20 deg intra-cycle swing of the
    body the chordal mean differs from the geodesic (Karcher) mean by well under 0.1 deg.
    """

    def __init__(self, window_s: float, max_window_s: float):
        super().__init__(4, window_s, max_window_s)

    def add(self, t: float, q) -> None:
        q = quat_normalise(q)
        if self._buf and float(np.dot(q, self._buf[-1][1])) < 0.0:
            q = -q
        super().add(t, q)

    def value(self) -> Optional[np.ndarray]:
        if not self._buf:
            return None
        _, w, span, _ = self.weights()
        ref = self._buf[-1][1]
        xs = np.array([b[1] if float(np.dot(b[1], ref)) >= 0.0 else -b[1] for b in self._buf])
        m = w @ xs
        n = float(np.linalg.norm(m))
        return ref.copy() if n < 1e-9 else m / n


class HarmonicNotch:
    """Notches at f, 2f, ... n f (plus an optional first-order low-pass) on a vector signal.

    Each section is the continuous notch ``(s^2 + w^2) / (s^2 + (w/Q) s + w^2)`` written as
    ``1 - band-pass``, discretised per sample with the trapezoidal rule and the actual
    sample interval, pre-warped so the discrete zero sits exactly at w (irregular sampling
    and a changing flapping frequency are handled without re-designing a fixed-rate IIR).
    Harmonics above 0.45 of the sample rate are skipped.
    """

    def __init__(self, dim: int, frequency_hz: float, harmonics: int, q: float, lowpass_hz: float = 0.0):
        self.dim = int(dim)
        self.frequency_hz = float(frequency_hz)
        self.harmonics = int(harmonics)
        self.q = float(q)
        self.lowpass_hz = float(lowpass_hz)
        self.reset()

    def reset(self):
        self._x = np.zeros((self.harmonics, 2, self.dim))
        self._u_prev: Optional[np.ndarray] = None      # per-section input at the previous sample
        self._t: Optional[float] = None
        self._y: Optional[np.ndarray] = None
        self._lp: Optional[np.ndarray] = None

    @property
    def last_time(self) -> Optional[float]:
        return self._t

    def add(self, t: float, u) -> np.ndarray:
        u = np.asarray(u, dtype=float).reshape(self.dim)
        if self._t is None:
            # start at rest on the first sample (no start-up transient from a zero state)
            self._t, self._u_prev = float(t), np.tile(u, (self.harmonics, 1))
            self._y = u.copy()
            self._lp = u.copy()
            return self._y.copy()
        h = float(t) - self._t
        if h < 0.0:
            raise ValueError(f't_s = {t:.6g} is earlier than the previous sample {self._t:.6g} '
                             f'(allowed range [{self._t:.6g}, inf))')
        if h == 0.0:
            return self._y.copy()
        self._t = float(t)
        x = u
        for k in range(self.harmonics):
            w0 = 2.0 * math.pi * self.frequency_hz * (k + 1)
            if w0 * h >= 0.9 * math.pi:           # above 0.45 fs: not representable
                self._u_prev[k] = x
                continue
            w = (2.0 / h) * math.tan(0.5 * w0 * h)   # pre-warped
            b = w / self.q
            a = 0.5 * h
            # M x+ = N x + a B (u- + u+), M = [[1, -a], [w^2 a, 1 + b a]], N = [[1, a], [-w^2 a, 1 - b a]]
            x1, x2 = self._x[k]
            r1 = x1 + a * x2
            r2 = -w * w * a * x1 + (1.0 - b * a) * x2 + a * (self._u_prev[k] + x)
            det = (1.0 + b * a) + w * w * a * a
            n1 = ((1.0 + b * a) * r1 + a * r2) / det
            n2 = (-w * w * a * r1 + r2) / det
            self._x[k, 0], self._x[k, 1] = n1, n2
            self._u_prev[k] = x
            x = x - b * n2
        if self.lowpass_hz > 0.0:
            alpha = 1.0 - math.exp(-2.0 * math.pi * self.lowpass_hz * h)
            self._lp = self._lp + alpha * (x - self._lp)
            x = self._lp
        self._y = x
        return x.copy()

    def value(self) -> Optional[np.ndarray]:
        return None if self._y is None else self._y.copy()


class _Raw:
    """'none': the latest sample as it is."""

    def __init__(self, dim: int):
        self.dim = dim
        self._y: Optional[np.ndarray] = None
        self._t: Optional[float] = None

    def reset(self):
        self._y, self._t = None, None

    def add(self, t: float, x):
        if self._t is not None and t < self._t:
            raise ValueError(f't_s = {t:.6g} is earlier than the previous sample {self._t:.6g} '
                             f'(allowed range [{self._t:.6g}, inf))')
        self._t, self._y = float(t), np.asarray(x, dtype=float).reshape(self.dim).copy()

    def value(self):
        return None if self._y is None else self._y.copy()


class VectorFilter:
    """One of the three filter kinds on a vector signal, retuned to the flapping frequency."""

    def __init__(self, dim: int, config: 'FilterConfig'):
        self.config = config
        self.dim = dim
        if config.kind == 'cycle_average':
            self._f = CycleAverage(dim, config.window_for(None), config.max_window_s)
        elif config.kind == 'notch':
            self._f = HarmonicNotch(dim, config.frequency_for(None), config.notch_harmonics, config.notch_q,
                                    config.lowpass_hz)
        else:
            self._f = _Raw(dim)

    def retune(self, frequency_hz: float):
        if isinstance(self._f, CycleAverage):
            self._f.window_s = 1.0 / frequency_hz
        elif isinstance(self._f, HarmonicNotch):
            self._f.frequency_hz = frequency_hz

    def reset(self):
        self._f.reset()

    def add(self, t: float, x):
        self._f.add(t, x)

    def value(self) -> Optional[np.ndarray]:
        return self._f.value()


class AttitudeFilter:
    """The filter kind on an attitude: the quaternion chordal mean for 'cycle_average'; for
    'notch', the ZYX Euler angles (yaw unwrapped) pass the notches and are recombined
    (valid away from +-90 deg pitch, i.e. wherever hover and transition flight live)."""

    def __init__(self, config: 'FilterConfig'):
        self.config = config
        if config.kind == 'cycle_average':
            self._avg = AttitudeAverage(config.window_for(None), config.max_window_s)
        else:
            self._avg = None
            self._vec = VectorFilter(3, config)
            self._yaw_prev: Optional[float] = None
            self._yaw_unwrapped = 0.0

    def retune(self, frequency_hz: float):
        if self._avg is not None:
            self._avg.window_s = 1.0 / frequency_hz
        else:
            self._vec.retune(frequency_hz)

    def reset(self):
        if self._avg is not None:
            self._avg.reset()
        else:
            self._vec.reset()
            self._yaw_prev = None
            self._yaw_unwrapped = 0.0

    def add(self, t: float, q):
        if self._avg is not None:
            self._avg.add(t, q)
            return
        r, p, y = quat_to_euler(quat_normalise(q))
        if self._yaw_prev is None:
            self._yaw_unwrapped = y
        else:
            self._yaw_unwrapped += wrap_pi(y - self._yaw_prev)
        self._yaw_prev = y
        self._vec.add(t, (r, p, self._yaw_unwrapped))

    def value(self) -> Optional[np.ndarray]:
        if self._avg is not None:
            return self._avg.value()
        e = self._vec.value()
        return None if e is None else quat_from_euler(*e)


# ============================================================================ configuration
def _check_ranges(section: str, cfg, ranges) -> None:
    """ValueError naming `section.field` for the first field outside its (lo, hi) range."""
    for name, lo, hi in ranges:
        check_range(f'{section}.{name}', getattr(cfg, name), lo, hi)


def _vec3(name: str, v, lo: float, hi: float) -> Tuple[float, float, float]:
    arr = check_vector(name, v, 3, lo, hi, labels=AXES)
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class VehicleConfig:
    """Mass properties the loops scale with (defaults: Table I, the sim's inertia estimate)."""

    mass_kg: float = 0.030
    inertia_kgm2: Tuple[float, float, float] = (2.99e-5, 2.54e-5, 1.72e-5)
    gravity_mps2: float = G0

    def __post_init__(self):
        check_range('vehicle.mass_kg', self.mass_kg, 1e-3, 10.0)
        object.__setattr__(self, 'inertia_kgm2', _vec3('vehicle.inertia_kgm2', self.inertia_kgm2, 1e-9, 1.0))
        check_range('vehicle.gravity_mps2', self.gravity_mps2, 0.0, 20.0)


@dataclass(frozen=True)
class FilterConfig:
    """Filtering of every measurement against the flapping oscillation.

    ``kind``:

    * 'cycle_average': sliding mean over exactly one flapping period (the PLL's measured
      frequency; ``nominal_frequency_hz`` until it reports one): zero gain at every
      harmonic, linear phase, a pure delay of half a period (~50 ms);
    * 'notch': a cascade of second-order notches at f, 2f, ... (``notch_harmonics``,
      quality ``notch_q``) that follow the PLL frequency, discretised per sample with the
      actual interval; far less delay at the loop frequencies (a few ms at 1-2 Hz for
      Q = 2), but only the tuned harmonics are removed;
    * 'none': raw samples (a body without flapping vibration: rig, tests).

    ``lowpass_hz`` > 0 adds a first-order low-pass after the notches (harmonics above the
    last notch). The frequency is clamped to [min_frequency_hz, max_frequency_hz].

    ``raw_weight`` [roll, pitch, yaw]: per axis, the share of the latest unfiltered IMU sample
    in the attitude error and the body rate the loops act on (0: the filter's output only, 1:
    the raw sample). The in-phase wings swing the body in pitch within each stroke but hardly
    in roll, so roll can skip the filter's half-period delay while pitch keeps it.
    ``raw_window_cycles`` > 0 makes that share the mean over this fraction of a flapping period
    instead of the latest sample (0.25: ~12 ms of delay, and the ripple at 4f and above gone).
    """

    kind: str = 'cycle_average'
    nominal_frequency_hz: float = 10.0
    min_frequency_hz: float = 4.0
    max_frequency_hz: float = 30.0
    frequency_timeout_s: float = 0.5
    notch_q: float = 2.0
    notch_harmonics: int = 3
    lowpass_hz: float = 0.0
    derivative_tau_s: float = 0.0
    raw_weight: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    raw_window_cycles: float = 0.0

    def __post_init__(self):
        check_range('filter.raw_window_cycles', self.raw_window_cycles, 0.0, 1.0)
        object.__setattr__(self, 'raw_weight', _vec3('filter.raw_weight', self.raw_weight, 0.0, 1.0))
        check_choice('filter.kind', self.kind, ('cycle_average', 'notch', 'none'))
        check_range('filter.min_frequency_hz', self.min_frequency_hz, 0.5, 100.0)
        check_range('filter.max_frequency_hz', self.max_frequency_hz, self.min_frequency_hz, 200.0)
        check_range('filter.nominal_frequency_hz', self.nominal_frequency_hz, self.min_frequency_hz,
                    self.max_frequency_hz)
        check_range('filter.frequency_timeout_s', self.frequency_timeout_s, 1e-3, 60.0)
        check_range('filter.notch_q', self.notch_q, 0.1, 50.0)
        check_range('filter.notch_harmonics', self.notch_harmonics, 1, 10)
        check_range('filter.lowpass_hz', self.lowpass_hz, 0.0, 1000.0)
        check_range('filter.derivative_tau_s', self.derivative_tau_s, 0.0, 1.0)

    def frequency_for(self, frequency_hz: Optional[float]) -> float:
        f = self.nominal_frequency_hz if frequency_hz is None else frequency_hz
        return min(max(f, self.min_frequency_hz), self.max_frequency_hz)

    def window_for(self, frequency_hz: Optional[float]) -> float:
        if self.kind != 'cycle_average':
            return 0.0
        return 1.0 / self.frequency_for(frequency_hz)

    @property
    def max_window_s(self) -> float:
        return 1.0 / self.min_frequency_hz


@dataclass(frozen=True)
class AttitudeLoopConfig:
    """Attitude loop: rate setpoint = -kp * (rotation-vector error), per body axis."""

    kp_per_s: Tuple[float, float, float] = (5.0, 5.0, 3.0)
    max_rate_rad_s: Tuple[float, float, float] = (5.0, 5.0, 3.0)

    def __post_init__(self):
        object.__setattr__(self, 'kp_per_s', _vec3('attitude.kp_per_s', self.kp_per_s, 0.0, 100.0))
        object.__setattr__(self, 'max_rate_rad_s', _vec3('attitude.max_rate_rad_s', self.max_rate_rad_s, 0.0, 50.0))


@dataclass(frozen=True)
class RateLoopConfig:
    """Rate loop: angular acceleration demand from a PID (D on the measurement), times inertia.

    ``kp_per_s`` (rad/s^2 per rad/s), ``ki_per_s2`` (rad/s^2 per rad), ``kd`` (rad/s^2 per
    rad/s^2 of measured angular acceleration); the torque is ``I * alpha``, limited to
    ``torque_limit_nm``; the integral part alone to ``integral_limit_nm``.

    ``output_matrix`` (3x3, row-major): the published moment demand is ``M @ torque``, i.e.
    column j says which wrench axes (the mixer's roll, pitch, yaw) carry loop j's moment.
    Identity: each loop on its own axis. It exists because the mixer's rig model and the free
    body disagree: in free flight the antisymmetric tilt (the mixer's yaw channel) rolls the
    body fast and the split-cycle differential (its roll channel) rolls it slowly, so the roll
    loop is routed to the yaw channel (bench/identify_free_flight.py, docs/flight_control.md).
    """

    kp_per_s: Tuple[float, float, float] = (14.0, 14.0, 8.0)
    ki_per_s2: Tuple[float, float, float] = (10.0, 10.0, 4.0)
    kd: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_limit_nm: Tuple[float, float, float] = (0.008, 0.008, 0.01)
    integral_limit_nm: Tuple[float, float, float] = (0.003, 0.004, 0.004)
    output_matrix: Tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

    def __post_init__(self):
        m = check_vector('rate.output_matrix', self.output_matrix, 9, -10.0, 10.0)
        if abs(np.linalg.det(m.reshape(3, 3))) < 1e-6:
            raise ValueError('rate.output_matrix is singular (|det| < 1e-6): every loop needs its own direction')
        object.__setattr__(self, 'output_matrix', tuple(float(x) for x in m))
        for name, lo, hi in (('kp_per_s', 0.0, 1000.0), ('ki_per_s2', 0.0, 1e4), ('kd', 0.0, 10.0),
                             ('torque_limit_nm', 0.0, 1.0), ('integral_limit_nm', 0.0, 1.0)):
            object.__setattr__(self, name, _vec3(f'rate.{name}', getattr(self, name), lo, hi))


@dataclass(frozen=True)
class AltitudeLoopConfig:
    """Altitude: climb-rate setpoint = kp * error (limited), then a PI on the climb rate."""

    kp_per_s: float = 1.5
    velocity_kp_per_s: float = 4.0
    velocity_ki_per_s2: float = 2.0
    max_climb_mps: float = 0.5
    max_sink_mps: float = 0.5
    max_accel_mps2: float = 4.0
    integral_limit_mps2: float = 3.0
    thrust_min_n: float = 0.0
    thrust_max_n: float = 0.5
    max_tilt_compensation_rad: float = math.radians(45.0)

    def __post_init__(self):
        _check_ranges('altitude', self, (
            ('kp_per_s', 0.0, 100.0), ('velocity_kp_per_s', 0.0, 100.0), ('velocity_ki_per_s2', 0.0, 100.0),
            ('max_climb_mps', 0.0, 20.0), ('max_sink_mps', 0.0, 20.0), ('max_accel_mps2', 0.0, 50.0),
            ('integral_limit_mps2', 0.0, 50.0), ('thrust_min_n', 0.0, 5.0),
            ('thrust_max_n', self.thrust_min_n, 5.0), ('max_tilt_compensation_rad', 0.0, math.radians(80.0))))


@dataclass(frozen=True)
class HorizontalLoopConfig:
    """Horizontal: velocity setpoint = kp * position error (limited), PI on the velocity -> tilt."""

    kp_per_s: float = 0.8
    velocity_kp_per_s: float = 3.0
    velocity_ki_per_s2: float = 0.5
    max_speed_mps: float = 1.0
    max_accel_mps2: float = 2.0
    integral_limit_mps2: float = 1.0
    max_tilt_rad: float = math.radians(15.0)

    def __post_init__(self):
        _check_ranges('horizontal', self, (
            ('kp_per_s', 0.0, 100.0), ('velocity_kp_per_s', 0.0, 100.0), ('velocity_ki_per_s2', 0.0, 100.0),
            ('max_speed_mps', 0.0, 50.0), ('max_accel_mps2', 0.0, 50.0), ('integral_limit_mps2', 0.0, 50.0),
            ('max_tilt_rad', 0.0, math.radians(60.0))))


@dataclass(frozen=True)
class ModeBehaviourConfig:
    """How the loops follow the flight mode (see FlightController.update)."""

    takeoff_height_m: float = 0.0
    spin_up_hold_s: float = 0.1
    max_yaw_rate_setpoint_rad_s: float = 1.0
    setpoint_timeout_s: float = 0.5
    directional_approach: str = 'B'
    cruise_tilt_rad: float = math.radians(45.0)
    directional_blend_s: float = 1.5
    glide_pitch_rad: float = 0.0
    unallocated_threshold: float = 0.05
    imu_timeout_s: float = 0.1
    odometry_timeout_s: float = 0.3

    def __post_init__(self):
        check_choice('modes.directional_approach', self.directional_approach, ('A', 'B'))
        _check_ranges('modes', self, (
            ('takeoff_height_m', -10.0, 100.0), ('spin_up_hold_s', 0.0, 60.0),
            ('max_yaw_rate_setpoint_rad_s', 0.0, 20.0), ('setpoint_timeout_s', 1e-3, 3600.0),
            ('cruise_tilt_rad', 0.0, math.radians(85.0)), ('directional_blend_s', 0.0, 60.0),
            ('glide_pitch_rad', -math.pi / 4, math.pi / 4), ('unallocated_threshold', 0.0, 1.0),
            ('imu_timeout_s', 1e-3, 60.0), ('odometry_timeout_s', 1e-3, 60.0)))


@dataclass(frozen=True)
class FlightControlConfig:
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    attitude: AttitudeLoopConfig = field(default_factory=AttitudeLoopConfig)
    rate: RateLoopConfig = field(default_factory=RateLoopConfig)
    altitude: AltitudeLoopConfig = field(default_factory=AltitudeLoopConfig)
    horizontal: HorizontalLoopConfig = field(default_factory=HorizontalLoopConfig)
    modes: ModeBehaviourConfig = field(default_factory=ModeBehaviourConfig)

    def replace(self, **sections) -> 'FlightControlConfig':
        """A copy with whole sections or 'section.field' values replaced (validated)."""
        changes: Dict[str, object] = {}
        for key, value in sections.items():
            if '.' in key:
                sec, fld = key.split('.', 1)
                base = changes.get(sec, getattr(self, sec))
                changes[sec] = dataclasses.replace(base, **{fld: value})
            else:
                changes[key] = value
        return dataclasses.replace(self, **changes)


# ============================================================================ PID axis
class RateAxis:
    """One rate-loop axis: PID on the rate error, D on the measured (filtered) rate.

    Anti-windup: the integral is clamped to its own limit and is not integrated further in
    the direction that pushes an already saturated output (own torque limit, or the mixer
    reporting that part of the demand on this axis was not allocated).
    """

    def __init__(self):
        self.reset()

    def reset(self, integral: float = 0.0):
        self.integral = float(integral)       # rad/s^2 (the I part of the acceleration demand)
        self._prev_meas: Optional[float] = None
        self._deriv = 0.0

    def update(self, dt: float, setpoint: float, measured: float, kp: float, ki: float, kd: float,
               inertia: float, limit_nm: float, integral_limit_nm: float, integrate: bool,
               blocked_sign: int = 0, derivative_tau_s: float = 0.0) -> Tuple[float, bool]:
        err = setpoint - measured
        if self._prev_meas is not None and dt > 0.0:
            raw = (measured - self._prev_meas) / dt
            a = 1.0 if derivative_tau_s <= 0.0 else dt / (derivative_tau_s + dt)
            self._deriv += a * (raw - self._deriv)
        self._prev_meas = measured
        p_part = kp * err
        d_part = -kd * self._deriv
        unsat = inertia * (p_part + self.integral + d_part)
        sat = abs(unsat) > limit_nm
        if integrate and dt > 0.0 and ki > 0.0:
            push = ki * err * dt
            pushes_out = (sat and push * unsat > 0.0) or (blocked_sign != 0 and push * blocked_sign > 0.0)
            if not pushes_out:
                ilim = integral_limit_nm / inertia
                self.integral = min(max(self.integral + push, -ilim), ilim)
        torque = inertia * (p_part + self.integral + d_part)
        torque = min(max(torque, -limit_nm), limit_nm)
        return torque, sat


# ============================================================================ controller
@dataclass(frozen=True)
class ControlOutput:
    t_s: float
    active: bool
    wrench: Tuple[float, float, float, float]        # force_z N, torque x/y/z N*m (REP-103)
    attitude_setpoint: Tuple[float, float, float, float]   # (x, y, z, w), odom <- base_link
    rate_setpoint_rad_s: Tuple[float, float, float]
    attitude_error_rad: Tuple[float, float, float]    # rotation vector, body frame
    attitude: Optional[Tuple[float, float, float, float]]  # cycle-averaged measurement
    rate_rad_s: Optional[Tuple[float, float, float]]
    position_m: Optional[Tuple[float, float, float]]
    velocity_mps: Optional[Tuple[float, float, float]]
    position_setpoint_m: Tuple[float, float, float]
    yaw_setpoint_rad: float
    horizontal_mode: str                              # 'position' | 'velocity' | 'attitude' | 'off'
    window_s: float
    saturated: Tuple[str, ...]
    state: str                                        # 'idle' | 'spin_up' | 'flying' | 'glide' | 'no_attitude'


class FlightController:
    """Cascaded flight controller (stateful, time explicit). See the module docstring.

    Feed measurements as they arrive (``add_imu``, ``add_odometry``), the PLL frequency
    (``set_flapping_frequency``), the flight mode (``set_flight_mode``), setpoints, and the
    mixer's unallocated wrench (``set_unallocated``, for anti-windup); call ``update(t)`` at
    the control rate for the wrench demand.
    """

    def __init__(self, config: Optional[FlightControlConfig] = None):
        self.config = config or FlightControlConfig()
        c = self.config.filter
        self._att = AttitudeFilter(c)
        self._rate = VectorFilter(3, c)
        self._pos = VectorFilter(3, c)
        self._vel = VectorFilter(3, c)
        self._raw_avg = self._raw_filters(c)
        self._axes = [RateAxis(), RateAxis(), RateAxis()]
        self._mode, self._target = IDLE, IDLE
        self._mode_t: Optional[float] = None
        self._freq: Optional[float] = None
        self._freq_t: Optional[float] = None
        self._unalloc = np.zeros(4)
        self._unalloc_t: Optional[float] = None
        self._t: Optional[float] = None
        self._imu_t: Optional[float] = None
        self._imu_raw = None     # latest IMU sample as measured (filter.raw_weight)
        self._odom_t: Optional[float] = None
        self._reset_setpoints()
        self._alt_int = 0.0
        self._hor_int = np.zeros(2)
        self._was_active = False

    # ------------------------------------------------------------------ state
    def _reset_setpoints(self):
        self._pos_sp: Optional[np.ndarray] = None      # odom, m
        self._z_ref: Optional[float] = None             # rate-limited altitude reference
        self._yaw_sp: Optional[float] = None
        self._vel_sp: Optional[np.ndarray] = None       # odom x, y, z (m/s)
        self._vel_sp_t: Optional[float] = None
        self._yaw_rate_sp = 0.0
        self._att_sp: Optional[np.ndarray] = None
        self._att_sp_t: Optional[float] = None

    @staticmethod
    def _raw_filters(c: 'FilterConfig'):
        """Short means for the raw share (filter.raw_window_cycles), or None: latest sample."""
        if c.raw_window_cycles <= 0.0:
            return None
        w = c.raw_window_cycles / c.frequency_for(None)
        return (AttitudeAverage(w, c.max_window_s), CycleAverage(3, w, c.max_window_s))

    def set_config(self, config: FlightControlConfig) -> None:
        """New gains/limits; a different filter section rebuilds (and restarts) the filters."""
        old = self.config
        self.config = config
        if config.filter != old.filter:
            c = config.filter
            self._att, self._rate = AttitudeFilter(c), VectorFilter(3, c)
            self._pos, self._vel = VectorFilter(3, c), VectorFilter(3, c)
            self._raw_avg = self._raw_filters(c)

    def reset(self) -> None:
        """Forget the integrators, filters and setpoints (the flight mode is kept)."""
        for f in (self._att, self._rate, self._pos, self._vel) + (self._raw_avg or ()):
            f.reset()
        for a in self._axes:
            a.reset()
        self._alt_int = 0.0
        self._hor_int = np.zeros(2)
        self._reset_setpoints()
        self._t = None
        self._imu_t = self._odom_t = None
        self._imu_raw = None
        self._was_active = False

    def reset_integrators(self) -> None:
        for a in self._axes:
            a.reset(0.0)
        self._alt_int = 0.0
        self._hor_int = np.zeros(2)

    # ------------------------------------------------------------------ inputs
    def add_imu(self, t_s: float, orientation_xyzw: Sequence[float], angular_velocity_rad_s: Sequence[float]) -> None:
        t = check_time('imu.t_s', t_s)
        q = check_vector('imu.orientation', orientation_xyzw, 4, -1.0 - 1e-6, 1.0 + 1e-6, labels=('x', 'y', 'z', 'w'))
        w = check_vector('imu.angular_velocity', angular_velocity_rad_s, 3, -1000.0, 1000.0, labels=('x', 'y', 'z'))
        if np.linalg.norm(q) < 0.5:
            raise ValueError(f'imu.orientation norm {np.linalg.norm(q):.3g} outside the allowed range [0.5, 1.5] '
                             '(not a unit quaternion)')
        self._att.add(t, q)
        self._rate.add(t, w)
        if self._raw_avg is None:
            self._imu_raw = (quat_normalise(q), w.copy())
        else:
            self._raw_avg[0].add(t, q)
            self._raw_avg[1].add(t, w)
            self._imu_raw = (self._raw_avg[0].value(), self._raw_avg[1].value())
        self._imu_t = t

    def add_odometry(self, t_s: float, position_m: Sequence[float], velocity_world_mps: Sequence[float]) -> None:
        t = check_time('odom.t_s', t_s)
        p = check_vector('odom.position', position_m, 3, -1e4, 1e4, labels=('x', 'y', 'z'))
        v = check_vector('odom.velocity', velocity_world_mps, 3, -100.0, 100.0, labels=('x', 'y', 'z'))
        self._pos.add(t, p)
        self._vel.add(t, v)
        self._odom_t = t

    def set_flapping_frequency(self, t_s: float, frequency_hz: float, valid: bool = True) -> None:
        t = check_time('wing_sync.t_s', t_s)
        f = check_range('wing_sync.frequency_hz', frequency_hz, 0.0, 1000.0)
        if valid and f > 0.0:
            self._freq, self._freq_t = f, t
            self._retune(self.config.filter.frequency_for(f))

    def _retune(self, frequency_hz: float) -> None:
        for flt in (self._att, self._rate, self._pos, self._vel):
            flt.retune(frequency_hz)
        if self._raw_avg is not None:
            for flt in self._raw_avg:
                flt.window_s = self.config.filter.raw_window_cycles / frequency_hz

    def set_unallocated(self, t_s: float, unallocated: Sequence[float]) -> None:
        """Part of the last demand the mixer could not produce [force_z, roll, pitch, yaw]."""
        t = check_time('unallocated.t_s', t_s)
        self._unalloc = check_vector('unallocated', unallocated, 4, -1e3, 1e3,
                                     labels=('force_z', 'roll', 'pitch', 'yaw')).copy()
        self._unalloc_t = t

    def set_flight_mode(self, t_s: float, mode: int, target_mode: int) -> None:
        t = check_time('flight_mode.t_s', t_s)
        for name, m in (('flight_mode.mode', mode), ('flight_mode.target_mode', target_mode)):
            if isinstance(m, bool) or int(m) != m or int(m) not in (IDLE, HOVER, DIRECTIONAL, GLIDE):
                raise ValueError(f'{name} = {m!r} is not one of 0=IDLE, 1=HOVER, 2=DIRECTIONAL, 3=GLIDE')
        mode, target_mode = int(mode), int(target_mode)
        if (mode, target_mode) != (self._mode, self._target):
            self._mode_t = t
        self._mode, self._target = mode, target_mode

    # ------------------------------------------------------------------ setpoints
    def set_position_setpoint(self, t_s: float, position_m: Sequence[float]) -> None:
        """Hold this point (odom, m); ends velocity and attitude setpoints."""
        check_time('position_setpoint.t_s', t_s)
        p = check_vector('position_setpoint', position_m, 3, -1e4, 1e4, labels=('x', 'y', 'z'))
        self._pos_sp = p.copy()
        self._vel_sp = None
        self._att_sp = None

    def set_yaw_setpoint(self, t_s: float, yaw_rad: float) -> None:
        check_time('yaw_setpoint.t_s', t_s)
        self._yaw_sp = wrap_pi(check_finite('yaw_setpoint', yaw_rad))
        self._yaw_rate_sp = 0.0

    def set_velocity_setpoint(self, t_s: float, velocity_mps: Sequence[float], yaw_rate_rad_s: float = 0.0,
                              frame: str = 'world') -> None:
        """Fly at this velocity (m/s; 'world' = odom axes, 'heading' = x along the current
        heading, horizontal) and yaw rate (rad/s) until ``modes.setpoint_timeout_s`` after the
        last call; then hold the position reached."""
        t = check_time('velocity_setpoint.t_s', t_s)
        c = self.config
        v = check_vector('velocity_setpoint.linear', velocity_mps, 3, -50.0, 50.0, labels=('x', 'y', 'z')).copy()
        mx = c.modes.max_yaw_rate_setpoint_rad_s
        r = check_range('velocity_setpoint.angular.z', yaw_rate_rad_s, -mx, mx)
        check_choice('velocity_setpoint.frame', frame, ('world', 'heading'))
        if frame == 'heading':
            yaw = self._current_yaw()
            cy, sy = math.cos(yaw), math.sin(yaw)
            v = np.array([cy * v[0] - sy * v[1], sy * v[0] + cy * v[1], v[2]])
        self._vel_sp = v
        self._vel_sp_t = t
        self._yaw_rate_sp = r
        self._att_sp = None

    def set_attitude_setpoint(self, t_s: float, orientation_xyzw: Sequence[float]) -> None:
        """Attitude setpoint (odom <- base_link). A pure heading (no tilt) only sets the yaw
        setpoint and keeps the position/velocity hold; any tilt flies that attitude (the
        horizontal loop pauses) until ``modes.setpoint_timeout_s`` after the last call."""
        t = check_time('attitude_setpoint.t_s', t_s)
        q = check_vector('attitude_setpoint', orientation_xyzw, 4, -1.0 - 1e-6, 1.0 + 1e-6, labels=('x', 'y', 'z', 'w'))
        if abs(np.linalg.norm(q) - 1.0) > 0.01:
            raise ValueError(f'attitude_setpoint norm {np.linalg.norm(q):.4g} outside the allowed range [0.99, 1.01] '
                             '(a unit quaternion)')
        q = quat_normalise(q)
        self._yaw_sp = yaw_of(q)
        self._yaw_rate_sp = 0.0
        if tilt_of(q) < 1e-6:
            self._att_sp = None
            return
        max_tilt = self.config.horizontal.max_tilt_rad
        if tilt_of(q) > max_tilt:
            raise ValueError(f'attitude_setpoint tilt {math.degrees(tilt_of(q)):.3g} deg outside the allowed range '
                             f'[0, {math.degrees(max_tilt):.3g}] deg (horizontal.max_tilt_rad)')
        self._att_sp = q
        self._att_sp_t = t

    # ------------------------------------------------------------------ helpers
    def _current_yaw(self) -> float:
        q = self._att.value()
        return 0.0 if q is None else yaw_of(q)

    @property
    def flight_mode(self) -> Tuple[int, int]:
        return self._mode, self._target

    def _frequency(self, t: float) -> float:
        """Flapping frequency the filters are tuned to (PLL's, or nominal when stale), Hz."""
        c = self.config.filter
        f = self._freq if (self._freq_t is not None and t - self._freq_t <= c.frequency_timeout_s) else None
        return c.frequency_for(f)

    def _window(self, t: float) -> float:
        return self.config.filter.window_for(self._frequency(t))

    def filtered(self):
        """(attitude, rate, position, velocity) cycle averages (None until measured)."""
        return self._att.value(), self._rate.value(), self._pos.value(), self._vel.value()

    # ------------------------------------------------------------------ control
    def update(self, t_s: float) -> ControlOutput:
        c = self.config
        t = check_time('t_s', t_s, self._t)
        dt = 0.0 if self._t is None else min(t - self._t, 0.1)
        self._t = t
        win = self._window(t)
        self._retune(self._frequency(t))
        q, w, p, v = self.filtered()
        if self._imu_t is None or t - self._imu_t > c.modes.imu_timeout_s:
            q = w = None
        if self._odom_t is None or t - self._odom_t > c.modes.odometry_timeout_s:
            p = v = None
        mode, target = self._mode, self._target
        flapping_target = target in FLAPPING
        glide = mode == GLIDE and target == GLIDE
        active = (flapping_target or glide) and q is not None and w is not None
        if not active:
            # IDLE, stopping, entering/leaving glide: no demand; the next activation starts clean.
            self._was_active = False
            self.reset_integrators()
            state = 'idle' if q is not None else 'no_attitude'
            return self._output(t, False, (0.0, 0.0, 0.0, 0.0), q, w, p, v, np.array([0, 0, 0, 1.0]),
                                np.zeros(3), np.zeros(3), 'off', win, (), state)
        steady = mode == target and mode in FLAPPING
        if not self._was_active:
            self._activate(t, q, p)
        self._was_active = True

        # Anti-windup information from the mixer (fresh only), mapped back to the loops' axes
        # (the transpose inverts a signed permutation, the intended use of the output matrix).
        unalloc = self._unalloc if (self._unalloc_t is not None and t - self._unalloc_t <= 0.5) else np.zeros(4)
        out_m = np.array(c.rate.output_matrix).reshape(3, 3)
        if not glide:
            unalloc = np.concatenate([unalloc[:1], out_m.T @ unalloc[1:]])
        thr = c.modes.unallocated_threshold
        limits = np.array(c.rate.torque_limit_nm)

        # ---------------------------------------------------------- setpoints and outer loops
        if self._vel_sp is not None and self._vel_sp_t is not None and t - self._vel_sp_t > c.modes.setpoint_timeout_s:
            self._vel_sp = None
            self._yaw_rate_sp = 0.0
            if p is not None:
                self._pos_sp = p.copy()
                self._z_ref = p[2]
        if self._att_sp is not None and self._att_sp_t is not None and t - self._att_sp_t > c.modes.setpoint_timeout_s:
            self._att_sp = None
            if p is not None:
                self._pos_sp = np.array([p[0], p[1], self._pos_sp[2] if self._pos_sp is not None else p[2]])
                self._hor_int[:] = 0.0
        if self._yaw_sp is None:
            self._yaw_sp = yaw_of(q)
        if self._yaw_rate_sp != 0.0 and dt > 0.0:
            self._yaw_sp = wrap_pi(self._yaw_sp + self._yaw_rate_sp * dt)

        integrate = steady
        sat: list = []
        hmode = 'off'
        thrust = 0.0
        if glide:
            q_sp = quat_from_euler(0.0, c.modes.glide_pitch_rad, yaw_of(q)) if self._att_sp is None else self._att_sp
            hmode = 'attitude' if self._att_sp is not None else 'off'
        else:
            acc, hmode, thrust_axis_cos = self._outer(t, dt, q, p, v, unalloc, integrate)
            m, g = c.vehicle.mass_kg, c.vehicle.gravity_mps2
            f_world = m * np.array([acc[0], acc[1], g + acc[2]])
            r_b = quat_to_matrix(q)
            if hmode == 'attitude':
                q_sp = self._att_sp.copy()
            elif self._directional_b() > 0.0:
                q_sp = quat_from_euler(0.0, 0.0, self._yaw_sp)
                f_world[:2] = 0.0
            else:
                q_sp = self._attitude_from_thrust(f_world, self._yaw_sp)
            # Collective thrust: the demanded vertical force over cos(tilt) (limited), along
            # the mode's thrust axis (approach B: the cruise axis, tilted by the stroke planes).
            cos_tilt = max(r_b[2, 2], math.cos(c.altitude.max_tilt_compensation_rad))
            thrust = f_world[2] / (cos_tilt * thrust_axis_cos)
            lo, hi = c.altitude.thrust_min_n, c.altitude.thrust_max_n
            if thrust > hi or thrust < lo:
                sat.append('thrust')
            thrust = min(max(thrust, lo), hi)

        # ---------------------------------------------------------- attitude loop
        err = tilt_first_error(q, q_sp)
        raw_w = np.array(c.filter.raw_weight)
        w_loop = w
        if self._imu_raw is not None and np.any(raw_w > 0.0):
            err = (1.0 - raw_w) * err + raw_w * tilt_first_error(self._imu_raw[0], q_sp)
            w_loop = (1.0 - raw_w) * w + raw_w * self._imu_raw[1]
        kp_att = np.array(c.attitude.kp_per_s)
        rmax = np.array(c.attitude.max_rate_rad_s)
        rate_sp = np.clip(-kp_att * err, -rmax, rmax)
        if glide:
            rate_sp[2] = 0.0

        # ---------------------------------------------------------- rate loop
        torque = np.zeros(3)
        inertia = c.vehicle.inertia_kgm2
        for i in range(3):
            blocked = 0
            if abs(unalloc[i + 1]) > thr * limits[i]:
                blocked = 1 if unalloc[i + 1] > 0 else -1
            torque[i], s = self._axes[i].update(
                dt, rate_sp[i], w_loop[i], c.rate.kp_per_s[i], c.rate.ki_per_s2[i], c.rate.kd[i], inertia[i],
                c.rate.torque_limit_nm[i], c.rate.integral_limit_nm[i], integrate or glide, blocked,
                c.filter.derivative_tau_s)
            if s:
                sat.append(AXES[i])
        if glide:
            torque[2] = 0.0          # yaw is not an axis of the glide mixer
        if self._in_spin_up(t):
            # IDLE -> HOVER motor ramp: no moment demands (the blended IDLE model has a zero
            # Jacobian, so the mixer over-corrects small moments by 1/sigma; see
            # docs/flight_control.md); the attitude barely moves while the wings spin up from a
            # stroke reversal.
            torque[:] = 0.0
        if not glide:
            torque = out_m @ torque      # the flapping mixers' channels (identified in hover)
        state = 'glide' if glide else ('flying' if steady else 'spin_up')
        return self._output(t, True, (float(thrust), *map(float, torque)), q, w, p, v, q_sp, rate_sp, err, hmode,
                            win, tuple(sat), state)

    def _activate(self, t: float, q: np.ndarray, p: Optional[np.ndarray]):
        """First active update (take-off, or a mode that needs control): hold where we are."""
        self.reset_integrators()
        for a in self._axes:
            a._prev_meas = None
        if self._yaw_sp is None:
            self._yaw_sp = yaw_of(q)
        if self._pos_sp is None and p is not None:
            self._pos_sp = np.array([p[0], p[1], p[2] + self.config.modes.takeoff_height_m])
        if p is not None:
            self._z_ref = float(p[2])

    def _in_spin_up(self, t: float) -> bool:
        return (self._mode == IDLE and self._target in FLAPPING and self._mode_t is not None
                and t - self._mode_t < self.config.modes.spin_up_hold_s)

    def _directional_b(self) -> float:
        """Weight (0..1) of the approach-B thrust axis: DIRECTIONAL with approach B, blended
        over ``directional_blend_s`` like the mixer does."""
        c = self.config.modes
        if c.directional_approach != 'B' or DIRECTIONAL not in (self._mode, self._target):
            return 0.0
        if self._mode == self._target:
            return 1.0
        if self._mode_t is None or self._t is None or c.directional_blend_s <= 0.0:
            return 1.0 if self._target == DIRECTIONAL else 0.0
        s = min(1.0, (self._t - self._mode_t) / c.directional_blend_s)
        return s if self._target == DIRECTIONAL else 1.0 - s

    def _outer(self, t, dt, q, p, v, unalloc, integrate):
        """Desired acceleration (odom, m/s^2) from the altitude and horizontal loops."""
        c = self.config
        acc = np.zeros(3)
        b = self._directional_b()
        thrust_axis_cos = 1.0 - b * (1.0 - math.cos(c.modes.cruise_tilt_rad))
        if p is None or v is None:
            return acc, 'off', thrust_axis_cos        # no odometry: thrust = weight, attitude level
        a = c.altitude
        # --- altitude (z): rate-limited reference toward the setpoint
        if self._pos_sp is None:
            self._pos_sp = p.copy()
        if self._z_ref is None:
            self._z_ref = float(p[2])
        vz_ff = 0.0
        if self._vel_sp is not None:
            vz_ff = float(np.clip(self._vel_sp[2], -a.max_sink_mps, a.max_climb_mps))
            self._z_ref += vz_ff * dt
            self._pos_sp[2] = self._z_ref
        else:
            step = np.clip(self._pos_sp[2] - self._z_ref, -a.max_sink_mps * dt, a.max_climb_mps * dt)
            self._z_ref += float(step)
            if abs(self._pos_sp[2] - self._z_ref) > 1e-9:
                vz_ff = float(step / dt) if dt > 0 else 0.0
        vz_sp = float(np.clip(a.kp_per_s * (self._z_ref - p[2]) + vz_ff, -a.max_sink_mps, a.max_climb_mps))
        ev = vz_sp - v[2]
        az_unsat = a.velocity_kp_per_s * ev + self._alt_int
        if integrate and dt > 0.0:
            push = a.velocity_ki_per_s2 * ev * dt
            thrust_blocked = abs(unalloc[0]) > 1e-3 and push * unalloc[0] > 0.0
            if not ((abs(az_unsat) > a.max_accel_mps2 and push * az_unsat > 0.0) or thrust_blocked):
                self._alt_int = float(np.clip(self._alt_int + push, -a.integral_limit_mps2, a.integral_limit_mps2))
        acc[2] = float(np.clip(a.velocity_kp_per_s * ev + self._alt_int, -a.max_accel_mps2, a.max_accel_mps2))

        # --- horizontal (x, y)
        h = c.horizontal
        if self._att_sp is not None:
            return acc, 'attitude', thrust_axis_cos
        if b >= 1.0:
            return acc, 'off', thrust_axis_cos          # approach B: speed from the cruise tilt
        if self._vel_sp is not None:
            v_sp = self._vel_sp[:2].copy()
            hmode = 'velocity'
            self._pos_sp[:2] = p[:2]
        else:
            v_sp = h.kp_per_s * (self._pos_sp[:2] - p[:2])
            hmode = 'position'
        n = float(np.linalg.norm(v_sp))
        if n > h.max_speed_mps:
            v_sp *= h.max_speed_mps / n
        ev = v_sp - v[:2]
        a_unsat = h.velocity_kp_per_s * ev + self._hor_int
        a_max = min(h.max_accel_mps2, c.vehicle.gravity_mps2 * math.tan(h.max_tilt_rad))
        if integrate and dt > 0.0:
            push = h.velocity_ki_per_s2 * ev * dt
            if not (np.linalg.norm(a_unsat) > a_max and float(push @ a_unsat) > 0.0):
                self._hor_int = np.clip(self._hor_int + push, -h.integral_limit_mps2, h.integral_limit_mps2)
        a_h = h.velocity_kp_per_s * ev + self._hor_int
        n = float(np.linalg.norm(a_h))
        if n > a_max:
            a_h *= a_max / n
        acc[:2] = a_h * (1.0 - b)
        return acc, hmode, thrust_axis_cos

    def _attitude_from_thrust(self, f_world: np.ndarray, yaw: float) -> np.ndarray:
        """Attitude whose body z axis points along the desired force (tilt limited), heading yaw."""
        c = self.config
        fz = max(f_world[2], 1e-6)
        fh = f_world[:2].copy()
        max_tilt = c.horizontal.max_tilt_rad
        nh = float(np.linalg.norm(fh))
        if nh > fz * math.tan(max_tilt):
            fh *= fz * math.tan(max_tilt) / nh
        b3 = np.array([fh[0], fh[1], fz])
        b3 /= np.linalg.norm(b3)
        b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        b1 = np.cross(b2, b3)
        return matrix_to_quat(np.column_stack([b1, b2, b3]))

    def _output(self, t, active, wrench, q, w, p, v, q_sp, rate_sp, err, hmode, win, sat, state) -> ControlOutput:
        tup = (lambda a: None if a is None else tuple(float(x) for x in a))
        pos_sp = self._pos_sp if self._pos_sp is not None else (p if p is not None else np.zeros(3))
        return ControlOutput(t, active, tuple(float(x) for x in wrench), tuple(float(x) for x in q_sp),
                             tuple(float(x) for x in rate_sp), tuple(float(x) for x in err), tup(q), tup(w), tup(p),
                             tup(v), tuple(float(x) for x in pos_sp),
                             float(self._yaw_sp) if self._yaw_sp is not None else 0.0, hmode, float(win), sat, state)


# ============================================================================ parameter table
# The ROS parameters of attitude_controller: one per config field, 'section.field', with the
# description (unit) and the range the node declares. Defaults are the dataclass defaults, so
# the core, the descriptors and config/control_attitude.yaml cannot drift apart
# (test/flight/test_attitude.py checks the YAML against this table).
_SECTIONS = {'vehicle': VehicleConfig, 'filter': FilterConfig, 'attitude': AttitudeLoopConfig,
             'rate': RateLoopConfig, 'altitude': AltitudeLoopConfig, 'horizontal': HorizontalLoopConfig,
             'modes': ModeBehaviourConfig}
_DEG = math.pi / 180.0
_DESC = {
    'vehicle.mass_kg': ('vehicle mass (Table I: 30 g), kg', 1e-3, 10.0),
    'vehicle.inertia_kgm2': ('principal inertia [Ixx, Iyy, Izz] about the CoM, kg m^2', 1e-9, 1.0),
    'vehicle.gravity_mps2': ('gravitational acceleration, m/s^2', 0.0, 20.0),
    'filter.kind': ("'cycle_average' (mean over one flapping period), 'notch' (notches at k f) or 'none'",
                    None, None, ('cycle_average', 'notch', 'none')),
    'filter.nominal_frequency_hz': ('flapping frequency until wing_sync reports one, Hz', 0.5, 200.0),
    'filter.min_frequency_hz': ('lowest flapping frequency the filters follow, Hz', 0.5, 100.0),
    'filter.max_frequency_hz': ('highest flapping frequency the filters follow, Hz', 0.5, 200.0),
    'filter.frequency_timeout_s': ('an older wing_sync frequency is replaced by the nominal one, s', 1e-3, 60.0),
    'filter.notch_q': ("'notch': quality factor of each notch", 0.1, 50.0),
    'filter.notch_harmonics': ("'notch': notches at f, 2f, ... n f", 1, 10),
    'filter.lowpass_hz': ("extra first-order low-pass after the notches, Hz (0: off)", 0.0, 1000.0),
    'filter.derivative_tau_s': ('low-pass of the rate derivative (D term), s (0: none)', 0.0, 1.0),
    'filter.raw_weight': ('share of the unfiltered IMU sample in the attitude error and rate [roll, pitch, yaw] '
                          '(0: filtered, 1: raw)', 0.0, 1.0),
    'filter.raw_window_cycles': ('raw share: mean over this fraction of a flapping period (0: the latest sample)',
                                 0.0, 1.0),
    'attitude.kp_per_s': ('attitude loop gain [roll, pitch, yaw]: rate setpoint per rad of error, 1/s', 0.0, 100.0),
    'attitude.max_rate_rad_s': ('rate setpoint limit [roll, pitch, yaw], rad/s', 0.0, 50.0),
    'rate.kp_per_s': ('rate loop P [roll, pitch, yaw]: angular acceleration per rad/s of error, 1/s', 0.0, 1000.0),
    'rate.ki_per_s2': ('rate loop I [roll, pitch, yaw], 1/s^2', 0.0, 1e4),
    'rate.kd': ('rate loop D on the measured angular acceleration [roll, pitch, yaw], -', 0.0, 10.0),
    'rate.torque_limit_nm': ('moment demand limit [roll, pitch, yaw], N m', 0.0, 1.0),
    'rate.integral_limit_nm': ('limit of the integral part [roll, pitch, yaw], N m', 0.0, 1.0),
    'rate.output_matrix': ('3x3 row-major: published moment [roll, pitch, yaw] = M @ loop moments '
                           '(column j: the wrench axes that carry loop j)', -10.0, 10.0),
    'altitude.kp_per_s': ('climb-rate setpoint per m of altitude error, 1/s', 0.0, 100.0),
    'altitude.velocity_kp_per_s': ('vertical acceleration per m/s of climb-rate error, 1/s', 0.0, 100.0),
    'altitude.velocity_ki_per_s2': ('integral of the climb-rate error (learns the thrust trim), 1/s^2', 0.0, 100.0),
    'altitude.max_climb_mps': ('climb-rate limit, m/s', 0.0, 20.0),
    'altitude.max_sink_mps': ('sink-rate limit, m/s', 0.0, 20.0),
    'altitude.max_accel_mps2': ('vertical acceleration demand limit, m/s^2', 0.0, 50.0),
    'altitude.integral_limit_mps2': ('limit of the altitude integral, m/s^2', 0.0, 50.0),
    'altitude.thrust_min_n': ('lowest collective thrust demand, N', 0.0, 5.0),
    'altitude.thrust_max_n': ('highest collective thrust demand, N', 0.0, 5.0),
    'altitude.max_tilt_compensation_rad': ('thrust is divided by cos(tilt) up to this tilt, rad', 0.0, 80 * _DEG),
    'horizontal.kp_per_s': ('velocity setpoint per m of position error, 1/s', 0.0, 100.0),
    'horizontal.velocity_kp_per_s': ('horizontal acceleration per m/s of velocity error, 1/s', 0.0, 100.0),
    'horizontal.velocity_ki_per_s2': ('integral of the velocity error, 1/s^2', 0.0, 100.0),
    'horizontal.max_speed_mps': ('horizontal speed setpoint limit, m/s', 0.0, 50.0),
    'horizontal.max_accel_mps2': ('horizontal acceleration demand limit, m/s^2', 0.0, 50.0),
    'horizontal.integral_limit_mps2': ('limit of the horizontal integral, m/s^2', 0.0, 50.0),
    'horizontal.max_tilt_rad': ('tilt limit of the attitude setpoint (also of control/attitude_setpoint), rad', 0.0, 60 * _DEG),
    'modes.takeoff_height_m': ('take-off: hold this far above the altitude where control starts, m', -10.0, 100.0),
    'modes.spin_up_hold_s': ('no moment demands this long after IDLE -> HOVER starts (mixer blend), s', 0.0, 60.0),
    'modes.max_yaw_rate_setpoint_rad_s': ('largest yaw rate accepted on control/velocity_setpoint, rad/s', 0.0, 20.0),
    'modes.setpoint_timeout_s': ('velocity / tilted attitude setpoints expire after this, s', 1e-3, 3600.0),
    'modes.directional_approach': ("must match the mode manager's mixer.directional_approach", None, None, ('A', 'B')),
    'modes.cruise_tilt_rad': ("must match the mode manager's mixer.cruise_tilt_rad, rad", 0.0, 85 * _DEG),
    'modes.directional_blend_s': ("must match the mode manager's modes.directional_blend_s, s", 0.0, 60.0),
    'modes.glide_pitch_rad': ('attitude setpoint pitch in GLIDE (REP-103: + nose down), rad', -math.pi / 4, math.pi / 4),
    'modes.unallocated_threshold': ('unallocated moment (fraction of its limit) that stops the integral', 0.0, 1.0),
    'modes.imu_timeout_s': ('no IMU sample for this long: no demand (the mode manager falls back), s', 1e-3, 60.0),
    'modes.odometry_timeout_s': ('no odometry for this long: outer loops off (level, weight thrust), s', 1e-3, 60.0),
}


def attitude_controller_table():
    """[(name, section, field, default (ROS type), description, lo, hi, choices)] for every field."""
    rows = []
    for sec, cls in _SECTIONS.items():
        inst = cls()
        for f in dataclasses.fields(cls):
            name = f'{sec}.{f.name}'
            d = _DESC[name]
            desc, lo, hi = d[0], d[1], d[2]
            choices = d[3] if len(d) > 3 else None
            v = getattr(inst, f.name)
            if isinstance(v, tuple):
                v = [float(x) for x in v]
            rows.append((name, sec, f.name, v, desc, lo, hi, choices))
    return rows


def flight_control_config(values: Dict[str, object]) -> FlightControlConfig:
    """FlightControlConfig from flat 'section.field' values (missing ones: defaults).

    Raises ValueError naming the parameter and its allowed range (the sections validate)."""
    known = {r[0]: r for r in attitude_controller_table()}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f'unknown flight-control parameter(s): {", ".join(unknown)}')
    groups: Dict[str, Dict[str, object]] = {}
    for name, (_, sec, fld, default, *_rest) in known.items():
        v = values.get(name, default)
        if isinstance(default, list):
            v = tuple(float(x) for x in v)
        elif isinstance(default, bool):
            v = bool(v)
        elif isinstance(default, int):
            v = int(v)
        elif isinstance(default, float):
            v = float(v)
        groups.setdefault(sec, {})[fld] = v
    return FlightControlConfig(**{sec: cls(**groups[sec]) for sec, cls in _SECTIONS.items()})
