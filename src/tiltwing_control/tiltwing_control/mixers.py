"""Per-mode control allocation (mixers) of the tiltwing robot. Pure core: numpy/scipy only.

The mixer maps a wrench demand ``[force_z, roll, pitch, yaw]`` (N, N*m; REP-103 body frame
``base_link``: x forward, y left, z up) to the actuator vector

    x = [motor_left, motor_right, tilt_left, tilt_right]

(normalised ESC commands in [-1, 1]; stroke-plane tilts beta in rad, +beta tilts that unit's
thrust toward +x). It is not a table of hand-tuned gains: every mode has an explicit
*effectiveness model* ``y = h_mode(x)`` built from

* the geometry (units at ``(0, +-D_y, +D_z)``, Table I: D_y = 20 mm, D_z = 30 mm),
* an injectable per-unit wrench model (``PolynomialUnitModel`` by default: cycle-averaged thrust
  ``T(u)`` nearly linear in throttle, per the paper's throttle test, and the unit torques
  ``T_y = -xbar*F_z``, ``T_z = xbar*F_y`` of a lift centre ``xbar`` outboard along X_S),
* the paper's Eqs. 12-14, which sum the two unit wrenches (frame S) into body moments; they
  are evaluated in the paper's Z-down body frame and converted to REP-103
  (roll unchanged, pitch and yaw negated) -- see ``body_wrench`` and docs/control.md,
* for glide, an aerodynamic model of the wings held at their pitch limit, with the paper's
  incidence ``alpha = 90deg - theta_max - beta`` and lift/drag slopes fitted to Table II.

Allocation solves ``h(x) = y*`` by a few Gauss-Newton steps, each a bounded weighted
least-squares problem (scipy ``lsq_linear``/BVLS) on the local effectiveness matrix
``J = dh/dx`` re-evaluated at the current point ("tilt-dependent mixing"). The weights encode
each mode's priorities, so when the demand is not attainable within the actuator box
(static limits intersected with the rate limits) the lowest-priority axis yields first; the
part of the demand that could not be produced is returned as ``unallocated``. During a
transition the *effectiveness models* (h, J), trims, bounds and weights of the two modes are
blended with the transition parameter sigma -- never the actuator outputs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Optional, Protocol, Sequence, Tuple

import numpy as np
from scipy.optimize import lsq_linear

from .validation import (check_choice, check_finite, check_positive, check_range, check_time,
                         check_vector)

# Actuator vector layout.
MOTOR_LEFT, MOTOR_RIGHT, TILT_LEFT, TILT_RIGHT = range(4)
ACTUATORS = ('motor_left', 'motor_right', 'tilt_left', 'tilt_right')
# Output (wrench demand) vector layout.
AXES = ('thrust', 'roll', 'pitch', 'yaw')
THRUST, ROLL, PITCH, YAW = range(4)

# Flight-mode constants (equal to tiltwing_msgs/FlightMode).
IDLE, HOVER, DIRECTIONAL, GLIDE = 0, 1, 2, 3

TILT_LIMIT_RAD = math.pi / 2.0


# ----------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Geometry:
    """Body geometry (Table I). Left unit centre at (0, +d_y, +d_z) of base_link, right at (0, -d_y, +d_z)."""

    d_y_m: float = 0.020
    d_z_m: float = 0.030

    def __post_init__(self):
        check_range('d_y_m', self.d_y_m, 0.0, 0.5)
        check_range('d_z_m', self.d_z_m, -0.5, 0.5)


# ----------------------------------------------------------------------------- unit model
class UnitModel(Protocol):
    """Cycle-averaged wrench of one propulsion unit; the lead may inject a rig-fitted one.

    ``wrench_s`` returns the (force, torque) of the LEFT unit in its frame S (N, N*m) for a
    throttle and a tilt in the contract convention; the right unit is its mirror image.
    """

    def thrust_n(self, throttle: float) -> float: ...

    def throttle_for_thrust(self, thrust_n: float) -> float: ...

    def wrench_s(self, throttle: float, tilt_rad: float) -> Tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class PolynomialUnitModel:
    """Thrust ``T(u) = sum_k c_k |u|^k`` (u = throttle) with a lift centre ``xbar`` along X_S.

    Defaults: linear through the origin with 0.207 N at full throttle (the paper's throttle
    test: 0.207 N at 100 %, nearly linear), ``xbar = 17.4 N*mm / 0.192 N = 0.0906 m`` (the
    measured T_y at zero tilt over the lift). Frame S of the left unit: X_S outboard (+y of
    base_link), Y_S = -x, Z_S = +z; tilt beta turns the thrust toward +x, so
    ``F_S = (c_x*T, -T sin(beta), T cos(beta))`` and, with the lift acting at ``xbar*X_S``,
    ``T_S = (c_tx*T, -xbar*F_z, xbar*F_y)``. ``c_x`` (spanwise force) and ``c_tx`` (the
    prototype's asymmetry torque about X_S) default to 0 (ideal, symmetric unit).
    """

    thrust_coeffs_n: Tuple[float, ...] = (0.0, 0.207)
    lift_centre_m: float = 0.0906
    spanwise_force_per_thrust: float = 0.0
    torque_x_per_thrust_m: float = 0.0

    def __post_init__(self):
        coeffs = tuple(check_finite(f'thrust_coeffs_n[{i}]', c) for i, c in enumerate(self.thrust_coeffs_n))
        if not coeffs:
            raise ValueError('thrust_coeffs_n must have at least one coefficient')
        object.__setattr__(self, 'thrust_coeffs_n', coeffs)
        check_range('lift_centre_m', self.lift_centre_m, 0.0, 0.5)
        check_range('spanwise_force_per_thrust', self.spanwise_force_per_thrust, -1.0, 1.0)
        check_range('torque_x_per_thrust_m', self.torque_x_per_thrust_m, -0.5, 0.5)
        # The thrust curve must be non-negative and strictly increasing over the throttle range,
        # otherwise it cannot be inverted (and is not a physical throttle curve).
        us = np.linspace(0.0, 1.0, 101)
        ts = np.array([self._poly(u) for u in us])
        if np.any(ts < -1e-12) or np.any(np.diff(ts) <= 0.0):
            raise ValueError('thrust_coeffs_n must give a non-negative, strictly increasing thrust on '
                             'throttle [0, 1]')

    def _poly(self, u: float) -> float:
        acc = 0.0
        for c in reversed(self.thrust_coeffs_n):     # Horner
            acc = acc * u + c
        return acc

    @property
    def max_thrust_n(self) -> float:
        return self._poly(1.0)

    def thrust_n(self, throttle: float) -> float:
        u = min(abs(float(throttle)), 1.0)
        return max(self._poly(u) - self.thrust_coeffs_n[0], 0.0) if u > 0.0 else 0.0

    def throttle_for_thrust(self, thrust_n: float) -> float:
        """Inverse of ``thrust_n`` on [0, 1] (bisection; monotonic by construction), clamped."""
        t = float(thrust_n)
        if t <= 0.0:
            return 0.0
        if t >= self.thrust_n(1.0):
            return 1.0
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if self.thrust_n(mid) < t:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def wrench_s_derivatives(self, throttle: float, tilt_rad: float):
        """d(force, torque)/d(throttle) and d(force, torque)/d(tilt) of ``wrench_s``, or None
        for the throttle part where T(u) is not smooth (u within 1e-6 of 0 or 1, or clipped
        at zero thrust): there the caller differences numerically."""
        u = abs(float(throttle))
        thrust = self.thrust_n(throttle)
        sb, cb = math.sin(tilt_rad), math.cos(tilt_rad)
        xbar = self.lift_centre_m
        d_tilt = (np.array([0.0, -thrust * cb, -thrust * sb]),
                  np.array([0.0, xbar * thrust * sb, -xbar * thrust * cb]))
        if not (1e-6 < u < 1.0 - 1e-6) or thrust <= 0.0:
            return None, d_tilt
        slope = 0.0
        for k in range(len(self.thrust_coeffs_n) - 1, 0, -1):    # Horner on the derivative
            slope = slope * u + k * self.thrust_coeffs_n[k]
        slope = math.copysign(slope, float(throttle))
        d_u = (np.array([self.spanwise_force_per_thrust * slope, -slope * sb, slope * cb]),
               np.array([self.torque_x_per_thrust_m * slope, -xbar * slope * cb, -xbar * slope * sb]))
        return d_u, d_tilt

    def wrench_s(self, throttle: float, tilt_rad: float) -> Tuple[np.ndarray, np.ndarray]:
        thrust = self.thrust_n(throttle)
        f = np.array([self.spanwise_force_per_thrust * thrust,
                      -thrust * math.sin(tilt_rad),
                      thrust * math.cos(tilt_rad)])
        xbar = self.lift_centre_m
        tq = np.array([self.torque_x_per_thrust_m * thrust, -xbar * f[2], xbar * f[1]])
        return f, tq

    @classmethod
    def fit(cls, throttle: Sequence[float], force_z_n: Sequence[float],
            torque_y_nm: Optional[Sequence[float]] = None, degree: int = 1,
            through_origin: bool = True) -> 'PolynomialUnitModel':
        """Least-squares fit of the thrust curve (and ``xbar`` from T_y = -xbar*F_z) to rig data
        taken at zero tilt (e.g. the simulated rig's throttle sweep)."""
        u = check_vector('throttle', throttle, len(throttle), 0.0, 1.0)
        fz = check_vector('force_z_n', force_z_n, len(u), 0.0, 100.0)
        if len(u) < degree + 1:
            raise ValueError(f'need at least {degree + 1} throttle points to fit degree {degree}')
        powers = range(1, degree + 1) if through_origin else range(0, degree + 1)
        a = np.column_stack([u ** k for k in powers])
        sol, *_ = np.linalg.lstsq(a, fz, rcond=None)
        coeffs = ([0.0] if through_origin else []) + list(sol)
        kwargs = {}
        if torque_y_nm is not None:
            ty = check_vector('torque_y_nm', torque_y_nm, len(u), -10.0, 10.0)
            kwargs['lift_centre_m'] = float(-np.dot(ty, fz) / np.dot(fz, fz))
        return cls(thrust_coeffs_n=tuple(float(c) for c in coeffs), **kwargs)


def mirror_wrench_to_right(force_left_s: np.ndarray, torque_left_s: np.ndarray):
    """Wrench of the right unit (in its frame S) from the left unit's at the same throttle/tilt.

    The right unit is the mirror image of the left through the x-z plane of base_link. Its S
    frame (X_S = -y, Y_S = +x, Z_S = +z) is the mirror of the left's with Y_S flipped to stay
    right-handed, so forces map ``(Fx, Fy, Fz) -> (Fx, -Fy, Fz)`` and torques (pseudo-vectors)
    ``(Tx, Ty, Tz) -> (-Tx, Ty, -Tz)``.
    """
    f = np.array([force_left_s[0], -force_left_s[1], force_left_s[2]])
    t = np.array([-torque_left_s[0], torque_left_s[1], -torque_left_s[2]])
    return f, t


def unit_force_to_base(force_s: np.ndarray, side: str) -> np.ndarray:
    """A unit-frame (S) vector expressed in base_link. Left: X_S=+y, Y_S=-x, Z_S=+z; right: X_S=-y, Y_S=+x."""
    fx, fy, fz = force_s
    if side == 'left':
        return np.array([-fy, fx, fz])
    return np.array([fy, -fx, fz])


def body_wrench(geometry: Geometry, f_left_s, t_left_s, f_right_s, t_right_s) -> np.ndarray:
    """Body wrench [Fx, Fy, Fz, Mx, My, Mz] (REP-103, base_link, about the CoM) from the unit wrenches.

    The moments are the paper's Eqs. 12-14, written in its body frame B (x forward, y right,
    z down), then converted: B is base_link rotated by pi about x, so roll is unchanged and
    pitch and yaw change sign.
    """
    dy, dz = geometry.d_y_m, geometry.d_z_m
    fxl, fyl, fzl = f_left_s
    txl, tyl, tzl = t_left_s
    fxr, fyr, fzr = f_right_s
    txr, tyr, tzr = t_right_s
    roll_b = (-tyl - fxl * dz + fzl * dy) + (tyr + fxr * dz - fzr * dy)      # Eq. 12
    pitch_b = (-txl + fyl * dz) + (txr - fyr * dz)                            # Eq. 13
    yaw_b = (-tzl - fyl * dy) + (-tzr - fyr * dy)                             # Eq. 14
    force = unit_force_to_base(f_left_s, 'left') + unit_force_to_base(f_right_s, 'right')
    return np.array([force[0], force[1], force[2], roll_b, -pitch_b, -yaw_b])


def flapping_body_wrench(geometry: Geometry, unit: UnitModel, x: Sequence[float]) -> np.ndarray:
    """Body wrench (REP-103) of the two flapping units at actuator vector x."""
    fl, tl = unit.wrench_s(x[MOTOR_LEFT], x[TILT_LEFT])
    fr0, tr0 = unit.wrench_s(x[MOTOR_RIGHT], x[TILT_RIGHT])
    fr, tr = mirror_wrench_to_right(fr0, tr0)
    return body_wrench(geometry, fl, tl, fr, tr)


# ----------------------------------------------------------------------------- glide model
def _table2_fit():
    """Linear fits of the single-wing lift and drag of Table II (6 m/s) against alpha."""
    aoa = np.radians([25.0, 20.0, 15.0, 10.0, 5.0, 0.0])
    lift = np.array([0.174, 0.157, 0.163, 0.167, 0.152, 0.138])
    resultant = np.array([0.223, 0.204, 0.197, 0.189, 0.169, 0.152])
    drag = np.sqrt(resultant ** 2 - lift ** 2)
    lift_slope, lift0 = np.polyfit(aoa, lift, 1)
    drag_slope, drag0 = np.polyfit(aoa, drag, 1)
    return float(lift0), float(lift_slope), float(drag0), float(drag_slope)


_L0, _LA, _D0, _DA = _table2_fit()


@dataclass(frozen=True)
class GlideAeroModel:
    """Quasi-static aerodynamics of the two wings in glide (each held at its pitch limit).

    Incidence (paper, Fig. 'glidechord'): ``alpha = pi/2 - theta_max - beta``. Lift and drag per
    wing are linear in alpha, fitted to Table II (6 m/s) and scaled with the dynamic pressure.
    Each wing's aerodynamic centre sits ``span_m`` outboard of its unit (along the dihedral
    direction), ``x_m`` ahead of the CoM (negative: aft) and at the units' height D_z. Lift is
    perpendicular to the span and to the flow (flow along -x), drag along -x.
    """

    pitch_limit_rad: float = math.radians(40.0)
    lift_at_zero_aoa_n: float = _L0
    lift_slope_n_per_rad: float = _LA
    drag_at_zero_aoa_n: float = _D0
    drag_slope_n_per_rad: float = _DA
    reference_airspeed_mps: float = 6.0
    aero_centre_span_m: float = 0.0906
    aero_centre_x_m: float = -0.015

    def __post_init__(self):
        check_range('pitch_limit_rad', self.pitch_limit_rad, 0.0, math.pi / 2)
        for name in ('lift_at_zero_aoa_n', 'lift_slope_n_per_rad', 'drag_at_zero_aoa_n', 'drag_slope_n_per_rad'):
            check_range(name, getattr(self, name), -100.0, 100.0)
        check_positive('reference_airspeed_mps', self.reference_airspeed_mps, 100.0)
        check_range('aero_centre_span_m', self.aero_centre_span_m, 0.0, 1.0)
        check_range('aero_centre_x_m', self.aero_centre_x_m, -1.0, 1.0)

    def aoa_rad(self, tilt_rad: float) -> float:
        return math.pi / 2.0 - self.pitch_limit_rad - tilt_rad

    def tilt_for_aoa(self, aoa_rad: float) -> float:
        return math.pi / 2.0 - self.pitch_limit_rad - aoa_rad

    def wing_lift_drag(self, tilt_rad: float, airspeed_mps: float) -> Tuple[float, float]:
        q = (airspeed_mps / self.reference_airspeed_mps) ** 2
        a = self.aoa_rad(tilt_rad)
        return (q * (self.lift_at_zero_aoa_n + self.lift_slope_n_per_rad * a),
                q * max(self.drag_at_zero_aoa_n + self.drag_slope_n_per_rad * a, 0.0))


def glide_body_wrench(geometry: Geometry, aero: GlideAeroModel, tilts: Sequence[float],
                      airspeed_mps: float, dihedral_rad: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """Body wrench [Fx, Fy, Fz, Mx, My, Mz] (REP-103) of the gliding wings about the CoM."""
    total = np.zeros(6)
    for side, s, beta, gam in (('left', 1.0, tilts[0], dihedral_rad[0]), ('right', -1.0, tilts[1], dihedral_rad[1])):
        lift, drag = aero.wing_lift_drag(beta, airspeed_mps)
        r = (aero.aero_centre_x_m,
             s * (geometry.d_y_m + aero.aero_centre_span_m * math.cos(gam)),
             geometry.d_z_m + aero.aero_centre_span_m * math.sin(gam))
        f = (-drag, -s * lift * math.sin(gam), lift * math.cos(gam))
        total[0] += f[0]
        total[1] += f[1]
        total[2] += f[2]
        total[3] += r[1] * f[2] - r[2] * f[1]
        total[4] += r[2] * f[0] - r[0] * f[2]
        total[5] += r[0] * f[1] - r[1] * f[0]
    return total


# ----------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class ModePriorities:
    """Relative weights of the four axes (thrust, roll, pitch, yaw) on the normalised errors.

    Ratios of ~30 or more make the allocation nearly lexicographic: under saturation the axis
    with the smallest weight yields first. Weight 0 = axis not controlled in that mode.
    """

    thrust: float
    roll: float
    pitch: float
    yaw: float

    def __post_init__(self):
        for a in AXES:
            check_range(f'priority.{a}', getattr(self, a), 0.0, 1e6)

    def as_array(self) -> np.ndarray:
        return np.array([self.thrust, self.roll, self.pitch, self.yaw], dtype=float)


# Hover / approach A: attitude (roll, pitch) first, then collective thrust; yaw yields first.
HOVER_PRIORITIES = ModePriorities(thrust=30.0, roll=1000.0, pitch=1000.0, yaw=1.0)
# Approach B: same order (yaw = differential throttle there, and yields first).
DIRECTIONAL_B_PRIORITIES = ModePriorities(thrust=30.0, roll=1000.0, pitch=1000.0, yaw=1.0)
# Glide: pitch (longitudinal stability of the tailless glider) before roll; no thrust, no yaw.
GLIDE_PRIORITIES = ModePriorities(thrust=0.0, roll=30.0, pitch=1000.0, yaw=0.0)


@dataclass(frozen=True)
class MixerConfig:
    geometry: Geometry = field(default_factory=Geometry)
    unit: UnitModel = field(default_factory=PolynomialUnitModel)
    glide: GlideAeroModel = field(default_factory=GlideAeroModel)
    # Flapping modes: motor range while flapping (a minimum keeps the wings flapping and the PLL fed).
    motor_min_flapping: float = 0.15
    motor_max: float = 1.0
    tilt_limit_rad: float = TILT_LIMIT_RAD
    # Directional flight.
    directional_approach: str = 'B'
    cruise_tilt_rad: float = math.radians(45.0)
    cruise_trim_moment_balanced: bool = True
    # Glide.
    glide_trim_aoa_rad: float = math.radians(10.0)
    glide_aoa_min_rad: float = 0.0
    glide_aoa_max_rad: float = math.radians(25.0)
    glide_airspeed_mps: float = 6.0
    glide_trim_moment_balanced: bool = True
    # Rate limits (applied inside the allocation, as bounds).
    motor_rate_per_s: float = 5.0
    tilt_rate_rad_per_s: float = 6.0
    # Demand sanity limits (beyond these a demand is rejected as invalid, not saturated).
    max_force_demand_n: float = 5.0
    max_moment_demand_nm: float = 0.5
    # Solver.
    newton_iterations: int = 4
    regularisation: float = 1e-3
    hover_priorities: ModePriorities = HOVER_PRIORITIES
    directional_b_priorities: ModePriorities = DIRECTIONAL_B_PRIORITIES
    glide_priorities: ModePriorities = GLIDE_PRIORITIES

    def __post_init__(self):
        check_range('motor_min_flapping', self.motor_min_flapping, 0.0, 1.0)
        check_range('motor_max', self.motor_max, self.motor_min_flapping, 1.0)
        check_range('tilt_limit_rad', self.tilt_limit_rad, 0.0, TILT_LIMIT_RAD)
        check_choice('directional_approach', self.directional_approach, ('A', 'B'))
        check_range('cruise_tilt_rad', self.cruise_tilt_rad, 0.0, min(self.tilt_limit_rad, math.radians(85.0)))
        check_range('glide_aoa_min_rad', self.glide_aoa_min_rad, -math.pi / 4, math.pi / 2)
        check_range('glide_aoa_max_rad', self.glide_aoa_max_rad, self.glide_aoa_min_rad, math.pi / 2)
        check_range('glide_trim_aoa_rad', self.glide_trim_aoa_rad, self.glide_aoa_min_rad, self.glide_aoa_max_rad)
        check_range('glide_airspeed_mps', self.glide_airspeed_mps, 0.0, 100.0)
        check_positive('motor_rate_per_s', self.motor_rate_per_s, 1e3)
        check_positive('tilt_rate_rad_per_s', self.tilt_rate_rad_per_s, 1e3)
        check_positive('max_force_demand_n', self.max_force_demand_n, 1e3)
        check_positive('max_moment_demand_nm', self.max_moment_demand_nm, 1e2)
        if not (1 <= int(self.newton_iterations) <= 20):
            raise ValueError(f'newton_iterations = {self.newton_iterations} outside the allowed range [1, 20]')
        check_range('regularisation', self.regularisation, 0.0, 1.0)
        g = self.glide
        aoa_lo = math.pi / 2 - g.pitch_limit_rad - self.tilt_limit_rad
        aoa_hi = math.pi / 2 - g.pitch_limit_rad + self.tilt_limit_rad
        check_range('glide_aoa_min_rad (reachable with tilt_limit_rad)', self.glide_aoa_min_rad, aoa_lo, aoa_hi)
        check_range('glide_aoa_max_rad (reachable with tilt_limit_rad)', self.glide_aoa_max_rad, aoa_lo, aoa_hi)

    def replace(self, **changes) -> 'MixerConfig':
        return dataclasses.replace(self, **changes)


# ----------------------------------------------------------------------------- mode models
@dataclass
class ModeModel:
    """Effectiveness model of one mode at one demand: everything the allocator needs."""

    name: str
    kind: str                     # 'flapping' | 'glide' | 'idle'
    thrust_axis_tilt_rad: float   # thrust row = thrust along (sin b, 0, cos b) in base_link
    trim: np.ndarray              # preferred actuator vector (regularisation target)
    lower: np.ndarray
    upper: np.ndarray
    weights: np.ndarray           # per axis
    reference_moment: np.ndarray  # moment taken as trimmed out (demands are about it)
    thrust_target_scale: float = 1.0   # 0: the mode ignores the thrust demand (glide, idle)
    airspeed_mps: float = 0.0
    dihedral_rad: Tuple[float, float] = (0.0, 0.0)


class Mixer:
    """Stateful (previous output for the rate limits) but time-explicit allocator.

    ``allocate(demand, t_s, mode, target_mode=None, sigma=0.0)``: with no transition, pass the
    current mode only; during a transition from ``mode`` to ``target_mode`` pass ``sigma`` in
    [0, 1] (0 = all ``mode``, 1 = all ``target_mode``).
    """

    def __init__(self, config: Optional[MixerConfig] = None):
        self.config = config or MixerConfig()
        self._prev: Optional[np.ndarray] = None
        self._prev_t: Optional[float] = None

    # -------------------------------------------------------------- state
    def reset(self, actuators: Optional[Sequence[float]] = None, t_s: Optional[float] = None) -> None:
        """Forget (or set) the previous output used by the rate limits."""
        if actuators is None:
            self._prev, self._prev_t = None, None
            return
        self._prev = _check_actuators('actuators', actuators)
        self._prev_t = None if t_s is None else check_time('t_s', t_s)

    @property
    def previous(self) -> Optional[np.ndarray]:
        return None if self._prev is None else self._prev.copy()

    # -------------------------------------------------------------- models
    def mode_model(self, mode: int, thrust_demand_n: float, approach: Optional[str] = None,
                   airspeed_mps: Optional[float] = None,
                   dihedral_rad: Sequence[float] = (0.0, 0.0)) -> ModeModel:
        """Effectiveness model of ``mode`` (FlightMode constant) at a thrust demand."""
        c = self.config
        approach = check_choice('directional_approach', approach or c.directional_approach, ('A', 'B'))
        tl = c.tilt_limit_rad
        flap_lo = np.array([c.motor_min_flapping, c.motor_min_flapping, -tl, -tl])
        flap_hi = np.array([c.motor_max, c.motor_max, tl, tl])
        if mode == IDLE:
            z = np.zeros(4)
            return ModeModel('idle', 'idle', 0.0, z.copy(), z.copy(), z.copy(),
                             HOVER_PRIORITIES.as_array(), np.zeros(3), thrust_target_scale=0.0)
        if mode == HOVER or (mode == DIRECTIONAL and approach == 'A'):
            u = c.unit.throttle_for_thrust(max(thrust_demand_n, 0.0) / 2.0)
            trim = np.clip(np.array([u, u, 0.0, 0.0]), flap_lo, flap_hi)
            return ModeModel('hover' if mode == HOVER else 'directional_a', 'flapping', 0.0, trim,
                             flap_lo, flap_hi, c.hover_priorities.as_array(), np.zeros(3))
        if mode == DIRECTIONAL:
            b = c.cruise_tilt_rad
            u = c.unit.throttle_for_thrust(max(thrust_demand_n, 0.0) / 2.0)
            trim = np.clip(np.array([u, u, b, b]), flap_lo, flap_hi)
            ref = np.zeros(3)
            if c.cruise_trim_moment_balanced:
                ref = flapping_body_wrench(c.geometry, c.unit, trim)[3:]
            return ModeModel('directional_b', 'flapping', b, trim, flap_lo, flap_hi,
                             c.directional_b_priorities.as_array(), ref)
        if mode == GLIDE:
            g = c.glide
            v = c.glide_airspeed_mps if airspeed_mps is None else check_range('airspeed_mps', airspeed_mps, 0.0, 100.0)
            dih = tuple(check_vector('dihedral_rad', dihedral_rad, 2, -math.pi / 2, math.pi / 2))
            bt = g.tilt_for_aoa(c.glide_trim_aoa_rad)
            lo_t, hi_t = g.tilt_for_aoa(c.glide_aoa_max_rad), g.tilt_for_aoa(c.glide_aoa_min_rad)
            trim = np.array([0.0, 0.0, bt, bt])
            ref = np.zeros(3)
            if c.glide_trim_moment_balanced:
                ref = glide_body_wrench(c.geometry, g, trim[2:], v, dih)[3:]
            return ModeModel('glide', 'glide', 0.0, trim, np.array([0.0, 0.0, lo_t, lo_t]),
                             np.array([0.0, 0.0, hi_t, hi_t]), c.glide_priorities.as_array(), ref,
                             thrust_target_scale=0.0, airspeed_mps=v, dihedral_rad=dih)
        raise ValueError(f'mode = {mode!r} is not a known flight mode (allowed: 0=IDLE, 1=HOVER, 2=DIRECTIONAL, 3=GLIDE)')

    def outputs(self, model: ModeModel, x: np.ndarray) -> np.ndarray:
        """y = [thrust along the mode's thrust axis, roll, pitch, yaw] (moments absolute)."""
        c = self.config
        if model.kind == 'glide':
            w = glide_body_wrench(c.geometry, c.glide, x[2:], model.airspeed_mps, model.dihedral_rad)
            return np.array([0.0, w[3], w[4], w[5]])
        w = flapping_body_wrench(c.geometry, c.unit, x)
        b = model.thrust_axis_tilt_rad
        return np.array([w[0] * math.sin(b) + w[2] * math.cos(b), w[3], w[4], w[5]])

    def jacobian(self, model: ModeModel, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """Effectiveness matrix dy/dx (4x4) of ``model`` at ``x`` (central differences).

        Glide has no motor columns (the motors are not its actuators). IDLE is the flapping
        physics with a zero box, so its Jacobian is the flapping one: output and Jacobian must
        come from the same model, or a blend with it overshoots by 1/sigma."""
        jac = np.zeros((4, 4))
        cols = (2, 3) if model.kind == 'glide' else range(4)
        unit = self.config.unit
        if model.kind != 'glide' and hasattr(unit, 'wrench_s_derivatives'):
            # Analytic where the unit model is smooth: the body wrench is linear in the unit
            # wrenches, so each column is the body wrench of one unit's derivative (a third
            # of the allocation's cost went to differencing, docs/performance.md).
            cols = self._analytic_columns(model, x, jac)
        for j in cols:
            dx = np.zeros(4)
            dx[j] = step
            jac[:, j] = (self.outputs(model, x + dx) - self.outputs(model, x - dx)) / (2 * step)
        return jac

    def _analytic_columns(self, model: ModeModel, x: np.ndarray, jac: np.ndarray):
        """Fill the columns of the flapping Jacobian the unit model differentiates; return the others."""
        c = self.config
        b = model.thrust_axis_tilt_rad
        zero = np.zeros(3)
        left = c.unit.wrench_s_derivatives(x[MOTOR_LEFT], x[TILT_LEFT])
        right = c.unit.wrench_s_derivatives(x[MOTOR_RIGHT], x[TILT_RIGHT])
        rest = []
        for j, (derivs, k, side) in ((MOTOR_LEFT, (left, 0, 'l')), (TILT_LEFT, (left, 1, 'l')),
                                     (MOTOR_RIGHT, (right, 0, 'r')), (TILT_RIGHT, (right, 1, 'r'))):
            d = derivs[k]
            if d is None:
                rest.append(j)
                continue
            if side == 'l':
                w = body_wrench(c.geometry, d[0], d[1], zero, zero)
            else:
                w = body_wrench(c.geometry, zero, zero, *mirror_wrench_to_right(d[0], d[1]))
            jac[:, j] = (w[0] * math.sin(b) + w[2] * math.cos(b), w[3], w[4], w[5])
        return rest

    def effectiveness(self, mode: int, thrust_demand_n: float, approach: Optional[str] = None) -> np.ndarray:
        """The mode's control-effectiveness matrix at its trim for a thrust demand (for reports/tests)."""
        m = self.mode_model(mode, thrust_demand_n, approach)
        return self.jacobian(m, m.trim)

    # -------------------------------------------------------------- allocation
    def allocate(self, demand: Sequence[float], t_s: Optional[float], mode: int,
                 target_mode: Optional[int] = None, sigma: float = 0.0,
                 approach: Optional[str] = None, airspeed_mps: Optional[float] = None,
                 dihedral_rad: Sequence[float] = (0.0, 0.0),
                 pinned: Optional[Mapping[str, float]] = None) -> 'Allocation':
        """Allocate ``demand`` [force_z, roll, pitch, yaw] at time ``t_s`` (None: no rate limits).

        ``pinned`` maps actuator names (``ACTUATORS``, e.g. ``{'tilt_left': 0.12}``) to the value
        a faulty actuator is known to hold (a stuck servo's measured angle): its box becomes
        that single value (lower = upper, past the static and rate limits: it is where the
        hardware is), so the other actuators allocate what they can in the mode's priority
        order and the rest is ``unallocated``. The previous output, hence the rate limits of
        the next call, starts from the pinned value.
        """
        c = self.config
        pins = _check_pins(pinned)
        d = check_vector('demand', demand, 4, labels=('force_z', 'roll', 'pitch', 'yaw'))
        check_range('demand[force_z]', d[0], -c.max_force_demand_n, c.max_force_demand_n)
        for i, lab in ((1, 'roll'), (2, 'pitch'), (3, 'yaw')):
            check_range(f'demand[{lab}]', d[i], -c.max_moment_demand_nm, c.max_moment_demand_nm)
        sigma = check_range('sigma', sigma, 0.0, 1.0)
        t = None
        if t_s is not None:
            t = check_time('t_s', t_s, self._prev_t)
        models = [self.mode_model(mode, d[0], approach, airspeed_mps, dihedral_rad)]
        wts = [1.0]
        if target_mode is not None and target_mode != mode:
            models.append(self.mode_model(target_mode, d[0], approach, airspeed_mps, dihedral_rad))
            wts = [1.0 - sigma, sigma]
        elif target_mode is not None:
            sigma = 0.0

        def blend(attr):
            return sum(w * np.asarray(getattr(m, attr), dtype=float) for w, m in zip(wts, models))

        trim, lower, upper = blend('trim'), blend('lower'), blend('upper')
        weights, ref = blend('weights'), blend('reference_moment')
        thrust_scale = float(blend('thrust_target_scale'))

        def h(x):
            return sum(w * self.outputs(m, x) for w, m in zip(wts, models) if w > 0.0)

        def jac(x):
            return sum(w * self.jacobian(m, x) for w, m in zip(wts, models) if w > 0.0)

        # Box: static limits intersected with the rate limits around the previous output.
        lo, hi = lower.copy(), upper.copy()
        rate_limited = np.zeros(4, dtype=bool)
        if self._prev is not None and t is not None and self._prev_t is not None:
            dt = t - self._prev_t
            rates = np.array([c.motor_rate_per_s] * 2 + [c.tilt_rate_rad_per_s] * 2)
            rlo, rhi = self._prev - rates * dt, self._prev + rates * dt
            rate_limited = (rlo > lo) | (rhi < hi)
            lo = np.minimum(np.maximum(lo, rlo), upper)
            hi = np.maximum(np.minimum(hi, rhi), lo)
        for i, v in pins.items():
            lo[i] = hi[i] = v
            rate_limited[i] = False
        target = np.concatenate([[thrust_scale * d[0]], ref + d[1:]])

        # Normalisation: actuator ranges, and the axes by their authority at the trim.
        act_range = np.array([1.0, 1.0, TILT_LIMIT_RAD, TILT_LIMIT_RAD])
        x = np.clip(trim, lo, hi)
        j0 = jac(np.clip(trim, lower, upper))
        span = np.maximum(upper - lower, 0.0) / 2.0 + 1e-3 * act_range
        authority = np.abs(j0) @ span
        axis_w = np.where(authority > 1e-12, weights / np.maximum(authority, 1e-12), 0.0)
        reg = c.regularisation / act_range
        free = (hi - lo) > 1e-12
        levels = _priority_levels(weights)
        for _ in range(int(c.newton_iterations)):
            if not np.any(free):
                break
            r = target - h(x)
            jm = jac(x)
            dx = _lexicographic_step(jm, r, axis_w, levels, reg, trim - x, lo - x, hi - x, free)
            x = np.clip(x + dx, lo, hi)
            if np.max(np.abs(dx) / act_range) < 1e-9:
                break

        achieved_abs = h(x)
        achieved = np.concatenate([[achieved_abs[0]], achieved_abs[1:] - ref])
        if thrust_scale == 0.0:
            achieved[THRUST] = 0.0
        unallocated = d - achieved
        if weights[THRUST] == 0.0 or thrust_scale == 0.0:
            unallocated[THRUST] = 0.0   # thrust is not an axis of this mode
        tol = 1e-6 * act_range
        saturated = tuple(ACTUATORS[i] for i in range(4)
                          if (x[i] <= lower[i] + tol[i] or x[i] >= upper[i] - tol[i]) and upper[i] - lower[i] > tol[i]
                          and i not in pins)
        limited = tuple(ACTUATORS[i] for i in range(4)
                        if rate_limited[i] and (x[i] <= lo[i] + tol[i] or x[i] >= hi[i] - tol[i]))
        self._prev = x.copy()
        if t is not None:
            self._prev_t = t
        return Allocation(motor=(float(x[0]), float(x[1])), tilt_rad=(float(x[2]), float(x[3])),
                          achieved=tuple(float(v) for v in achieved),
                          unallocated=tuple(float(v) for v in unallocated),
                          reference_moment_nm=tuple(float(v) for v in ref),
                          trim=tuple(float(v) for v in trim), saturated=saturated, rate_limited=limited,
                          mode_names=tuple(m.name for m in models), sigma=float(sigma if len(models) > 1 else 0.0),
                          pinned=tuple(ACTUATORS[i] for i in sorted(pins)))


@dataclass(frozen=True)
class Allocation:
    motor: Tuple[float, float]
    tilt_rad: Tuple[float, float]
    achieved: Tuple[float, float, float, float]      # thrust N, roll/pitch/yaw N*m (about the reference)
    unallocated: Tuple[float, float, float, float]   # demand - achieved
    reference_moment_nm: Tuple[float, float, float]  # trim moment taken as balanced (B / glide)
    trim: Tuple[float, float, float, float]
    saturated: Tuple[str, ...]                       # actuators at a static limit
    rate_limited: Tuple[str, ...]                    # actuators held by a rate limit
    mode_names: Tuple[str, ...]
    sigma: float
    pinned: Tuple[str, ...] = ()                     # actuators held at a given value (faulty)

    @property
    def actuators(self) -> np.ndarray:
        return np.array(list(self.motor) + list(self.tilt_rad))

    @property
    def unallocated_moment_nm(self) -> Tuple[float, float, float]:
        return self.unallocated[1:]


_PIN_WEIGHT = 1e4


def _priority_levels(weights: np.ndarray):
    """Axes grouped by equal weight, highest first (weight 0: not an axis)."""
    levels = []
    for w in sorted({float(v) for v in weights if v > 0.0}, reverse=True):
        levels.append(np.array([i for i in range(len(weights)) if weights[i] == w]))
    return levels


def _bounded_lsq(a, b, lo, hi) -> np.ndarray:
    """BVLS, falling back to TRF when its SVD fails to converge (seen on ill-conditioned
    blends); if both fail, no change (the actuators hold) rather than an exception in a
    control callback.

    The problem is convex and the regulariser rows give `a` full column rank, so when the
    unconstrained minimiser lies inside the box it is the bounded one: that case (most
    allocations away from saturation) skips scipy's solver, about 10x its cost."""
    try:
        x = np.linalg.lstsq(a, b, rcond=None)[0]
        if np.all(np.isfinite(x)) and np.all(x >= lo) and np.all(x <= hi):
            return x
    except np.linalg.LinAlgError:
        pass
    for method in ('bvls', 'trf'):
        try:
            res = lsq_linear(a, b, bounds=(lo, hi), method=method)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if res.status >= 0 and np.all(np.isfinite(res.x)):
            return res.x
    return np.clip(np.zeros(a.shape[1]), lo, hi)


def _lexicographic_step(jm, r, axis_w, levels, reg, to_trim, dlo, dhi, free):
    """One linearised, bounded, prioritised allocation step.

    Level by level: minimise the (normalised) error of this level's axes, with every
    higher level pinned (heavily weighted) to what it achieved in its own stage, so a
    lower level can never take authority from a higher one; lower levels are ignored
    until their stage. A small regulariser toward the trim resolves redundancy.
    """
    n = jm.shape[1]
    dx = np.zeros(n)
    pinned = []                      # (axis indices, achieved linearised change)
    fidx = np.flatnonzero(free)
    for lev in levels:
        rows, rhs = [], []
        for ax, val in pinned:
            rows.append(_PIN_WEIGHT * axis_w[ax, None] * jm[ax])
            rhs.append(_PIN_WEIGHT * axis_w[ax] * val)
        rows.append(axis_w[lev, None] * jm[lev])
        rhs.append(axis_w[lev] * r[lev])
        rows.append(np.diag(reg))
        rhs.append(reg * to_trim)
        a = np.vstack(rows)[:, fidx]
        b = np.concatenate(rhs)
        dx = np.zeros(n)
        dx[fidx] = _bounded_lsq(a, b, dlo[fidx], dhi[fidx])
        pinned.append((lev, jm[lev] @ dx))
    return dx


def _check_pins(pinned) -> dict:
    """{actuator index: value} from ``{name: value}``; ValueError naming the entry."""
    if not pinned:
        return {}
    out = {}
    for name, v in pinned.items():
        if name not in ACTUATORS:
            raise ValueError(f'pinned[{name!r}]: not an actuator (allowed: {", ".join(ACTUATORS)})')
        i = ACTUATORS.index(name)
        lim = 1.0 if i in (MOTOR_LEFT, MOTOR_RIGHT) else TILT_LIMIT_RAD
        out[i] = check_range(f'pinned[{name}]', v, -lim, lim)
    return out


def _check_actuators(name: str, x) -> np.ndarray:
    arr = check_vector(name, x, 4, labels=ACTUATORS)
    for i in (0, 1):
        check_range(f'{name}[{ACTUATORS[i]}]', arr[i], -1.0, 1.0)
    for i in (2, 3):
        check_range(f'{name}[{ACTUATORS[i]}]', arr[i], -TILT_LIMIT_RAD, TILT_LIMIT_RAD)
    return arr
