"""Cycle-averaged aerodynamics of the propulsion units on the rig (paper Sec. IV).

``run_rig`` runs the plant in 'rig' mode with constant commands until the
motion is periodic, then averages the wrench of each unit (frame S) over
whole crank cycles.  The average integrates the per-step samples with the
trapezoid rule, except across a pitch-stop impact, where the wrench jumps:
there both sides are extrapolated to the impact instant reported by the
plant, with the Euler-Maclaurin end correction of each smooth piece (the
slope jumps there too), so the cycle means converge at second order in dt
with a small constant (sim_model.md).

Sweeps (``tilt_sweep``, ``throttle_sweep``, ``pitch_limit_sweep``) and the
drive calibration (``calibrate_resistance``) build on it.  The left unit is
the reference unit of the paper (architecture.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence

import numpy as np

from .aero import TERMS, quasi_steady_validity
from .params import SimParams
from .plant import Plant

TWO_PI = 2.0 * math.pi
N_PER_GF = 9.80665e-3


@dataclass
class RigResult:
    """Cycle means of one rig run.  Wrench arrays are (left, right) x [F_x, F_y, F_z, T_x, T_y, T_z], frame S."""

    frequency_hz: np.ndarray
    mean_wrench: np.ndarray
    mean_terms: Optional[Dict[str, np.ndarray]]
    cycles: int
    periodicity: float
    mean_power_w: np.ndarray
    half_stroke: Dict[str, np.ndarray]
    trace: Optional[Dict[str, np.ndarray]] = None
    validity: Optional[Dict[str, float]] = None
    extra: Dict[str, float] = field(default_factory=dict)

    def force(self, unit: int = 0) -> np.ndarray:
        return self.mean_wrench[unit, :3]

    def torque(self, unit: int = 0) -> np.ndarray:
        return self.mean_wrench[unit, 3:]

    def as_json(self, unit: int = 0) -> dict:
        f, t = self.force(unit), self.torque(unit)
        return {'frequency_hz': float(self.frequency_hz[unit]),
                'mean_force_n': {'x': float(f[0]), 'y': float(f[1]), 'z': float(f[2])},
                'mean_torque_nm': {'x': float(t[0]), 'y': float(t[1]), 'z': float(t[2])}}


def _cumulative(t: np.ndarray, Y: np.ndarray, tau: np.ndarray, impulses=None) -> np.ndarray:
    """Cumulative integral of samples Y (N, 2, m) at times t; tau (N-1, 2) impact fractions per step;
    impulses (N-1, 2, m) impulsive loads within each step (added to the integral)."""
    dt = np.diff(t)
    contrib = 0.5 * (Y[1:] + Y[:-1]) * dt[:, None, None]
    N = len(t)
    for k, w in zip(*np.nonzero(tau >= 0.0)):
        if k < 1 or k + 2 >= N:
            continue
        f = tau[k, w]
        y0, y1 = Y[k, w], Y[k + 1, w]
        ym = y0 + f * (y0 - Y[k - 1, w])                 # just before the impact
        yp = y1 - (1.0 - f) * (Y[k + 2, w] - y1)         # just after
        contrib[k, w] = dt[k] * (f * 0.5 * (y0 + ym) + (1.0 - f) * 0.5 * (yp + y1))
        # Euler-Maclaurin end corrections of the two smooth pieces: the trapezoid sum of
        # each is off by dt^2/12 times the slope where it ends, and the slope jumps here
        contrib[k, w] -= dt[k] * ((y0 - Y[k - 1, w]) - (Y[k + 2, w] - y1)) / 12.0
    if impulses is not None:
        contrib += impulses
    out = np.zeros_like(Y)
    out[1:] = np.cumsum(contrib, axis=0)
    return out


def _crossings(t: np.ndarray, psi: np.ndarray, levels: np.ndarray):
    """Times and (index, fraction) where the increasing signal psi crosses each level."""
    idx = np.searchsorted(psi, levels) - 1
    idx = np.clip(idx, 0, len(psi) - 2)
    frac = (levels - psi[idx]) / (psi[idx + 1] - psi[idx])
    return t[idx] + frac * (t[idx + 1] - t[idx]), idx, frac


def _interp_cum(C, idx, frac):
    return C[idx] + frac[:, None, None] * (C[idx + 1] - C[idx])


def run_rig(params: SimParams = None, motor_cmd=1.0, tilt_rad=0.0, wind_mps=None,
            settle_cycles: int = 3, average_cycles: int = 5, terms: bool = False,
            trace: bool = False, max_time_s: float = 10.0) -> RigResult:
    """Run the rig until periodic and average over whole crank cycles of the left wing.

    motor_cmd and tilt_rad: scalars (both units) or (left, right).
    """
    p = params if params is not None else SimParams()
    p = dataclasses.replace(p, plant_mode='rig')
    if wind_mps is not None:
        p = dataclasses.replace(p, wind_mps=tuple(float(x) for x in wind_mps))
    p.validate()
    u = (float(motor_cmd),) * 2 if np.isscalar(motor_cmd) else tuple(map(float, motor_cmd))
    b = (float(tilt_rad),) * 2 if np.isscalar(tilt_rad) else tuple(map(float, tilt_rad))
    if (abs(u[0]) <= p.motor.deadband and p.motor_model == 'dc') or u[0] == 0.0:
        raise ValueError('the left motor command does not drive the wing')
    plant = Plant(p)
    dt = p.dt_s
    # tilt the units before flapping starts (the rig is set by hand in the paper)
    plant.reset(tilt_rad=b)
    n_total = settle_cycles + average_cycles
    direction = 1.0 if u[0] > 0 else -1.0
    ts, psis, Ys, taus, phis, pw, imps, ths = [], [], [], [], [], [], [], []

    def record():
        ts.append(plant.time_s)
        psis.append(plant.crank_rad)
        Ys.append(plant.term_wrenches() if terms else plant.unit_wrench()[None])
        taus.append(plant.impact_fraction)
        imp = plant.impact_impulse
        if any(x is not None for x in imp):
            # (J, 2, 6): the impulse is added-mass only (total and the added_mass term)
            blk = np.zeros((Ys[-1].shape[0], 2, 6))
            for k in (0, 1):
                if imp[k] is not None:
                    blk[0, k] = imp[k]
                    if terms:
                        blk[4, k] = imp[k]
            imps.append((len(ts) - 2, blk))
        o = plant._motor_aux
        if p.motor_model == 'dc':
            pw.append([0.0 if o[k][0] != o[k][0] else o[k][0] * o[k][1] for k in (0, 1)])
        else:
            pw.append([o[k][2] * plant._psid[k] for k in (0, 1)])
        phis.append([plant._phi0[k] + plant._h * math.sin(plant._psi[k]) for k in (0, 1)])
        ths.append(plant._th[0])

    record()
    target = TWO_PI * (n_total + 0.05)
    n_max = int(max_time_s / dt)
    for _ in range(n_max):
        plant.step(u, b)
        record()
        if direction * plant.crank_rad[0] >= target:
            break
    else:
        raise RuntimeError(f'the crank did not complete {n_total} cycles within {max_time_s} s (stuck or too slow?)')
    t = np.array(ts)
    psi = direction * np.array(psis)                 # (N, 2), increasing
    Y = np.stack(Ys)                                  # (N, J, 2, 6)
    J = Y.shape[1]
    Yw = Y.transpose(0, 2, 1, 3).reshape(len(t), 2, J * 6)
    tau = np.array(taus)[1:]
    Iw = np.zeros((len(t) - 1, 2, J * 6))
    for i, blk in imps:
        Iw[i] += blk.transpose(1, 0, 2).reshape(2, J * 6)
    C = _cumulative(t, Yw, tau, Iw)
    levels = TWO_PI * np.arange(settle_cycles, n_total + 1)
    tc, idx, frac = _crossings(t, psi[:, 0], levels)
    Cc = _interp_cum(C, idx, frac)
    T_tot = tc[-1] - tc[0]
    mean = (Cc[-1] - Cc[0]) / T_tot                   # (2, J*6)
    half = average_cycles // 2
    if average_cycles >= 2:
        m1 = (Cc[half] - Cc[0]) / (tc[half] - tc[0])
        m2 = (Cc[-1] - Cc[half]) / (tc[-1] - tc[half])
        scale = max(np.linalg.norm(mean[0, :3]), 1e-9)
        periodicity = float(np.linalg.norm(m1[0, :3] - m2[0, :3]) / scale)
    else:
        periodicity = float('nan')
    mean = mean.reshape(2, J, 6).transpose(1, 0, 2)
    freq = np.empty(2)
    for k in (0, 1):
        lv = TWO_PI * np.arange(settle_cycles, n_total + 1)
        if direction * np.sign(u[k]) <= 0 or psi[-1, k] < lv[-1]:
            freq[k] = float('nan')
            continue
        tk, _, _ = _crossings(t, psi[:, k], lv)
        freq[k] = average_cycles / (tk[-1] - tk[0])
    # mean electrical (dc) or crank (ideal) power over the averaging window
    P = np.array(pw)
    sel = (t >= tc[0]) & (t <= tc[-1])
    power = P[sel].mean(axis=0)
    # half strokes of the left wing: 'down' = forward stroke, psi in (-pi/2, pi/2) (phidot > 0), 'up' = backward
    lv_d = TWO_PI * settle_cycles + np.array([-0.5 * math.pi + TWO_PI * i for i in range(average_cycles + 1)])
    lv_d = lv_d[lv_d >= TWO_PI * settle_cycles - 0.5 * math.pi]
    lv_u = lv_d + math.pi
    td, idd, fd = _crossings(t, psi[:, 0], lv_d)
    tu, iu, fu = _crossings(t, psi[:, 0], lv_u)
    Cd, Cu = _interp_cum(C, idd, fd), _interp_cum(C, iu, fu)
    n_h = min(len(td), len(tu)) - 1
    down = [(Cu[i] - Cd[i]) / (tu[i] - td[i]) for i in range(n_h)]
    up = [(Cd[i + 1] - Cu[i]) / (td[i + 1] - tu[i]) for i in range(n_h)]
    half_stroke = {
        'down_duration_s': np.mean(tu[:n_h] - td[:n_h]),
        'up_duration_s': np.mean(td[1:n_h + 1] - tu[:n_h]),
        'down_mean_wrench': np.mean(down, axis=0).reshape(2, J, 6)[0, 0],
        'up_mean_wrench': np.mean(up, axis=0).reshape(2, J, 6)[0, 0],
    }
    res = RigResult(frequency_hz=freq, mean_wrench=mean[0], cycles=average_cycles, periodicity=periodicity,
                    mean_terms=({name: mean[j + 1] for j, name in enumerate(TERMS)} if terms else None),
                    mean_power_w=power, half_stroke=half_stroke)
    phi = np.array(phis)
    # validity flags over the averaging window (mirror-synchronised wings assumed)
    wp = p.wing
    phid = np.gradient(phi[:, 0], t)
    v = quasi_steady_validity(phi[sel, 0], phi[sel, 0], phid[sel], phid[sel],
                              wp.root_offset_m + wp.span_m, p.body.d_y_m, wp.chord_m, b[0], b[0])
    res.validity = {'min_tip_gap_m': float(v['tip_gap_m'].min()), 'clap_fraction': float(v['clap'].mean()),
                    'wake_capture_fraction': float(v['wake_capture'].mean())}
    if trace:
        a, e = idx[-2], idx[-1] + 1
        T = tc[-1] - tc[-2]
        res.trace = {'t_norm': (t[a:e + 1] - tc[-2]) / T, 'phi_rad': phi[a:e + 1, 0],
                     'wrench': Y[a:e + 1, :, 0, :], 'terms': list(('total',) + TERMS)[:J],
                     'pitch_rad': np.array(ths[a:e + 1])}
    return res


def tilt_sweep(params: SimParams = None, tilts_deg: Sequence[float] = tuple(range(-90, 91, 15)),
               motor_cmd: float = 0.9, **kw) -> List[RigResult]:
    """Paper Fig. tiltresults: tilt the left unit from -90 to +90 deg."""
    return [run_rig(params, motor_cmd, math.radians(b), **kw) for b in tilts_deg]


def throttle_sweep(params: SimParams = None, throttles: Sequence[float] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0), **kw):
    """Paper Fig. throttletest (DC motor)."""
    p = dataclasses.replace(params if params is not None else SimParams(), motor_model='dc')
    return [run_rig(p, u, 0.0, **kw) for u in throttles]


def pitch_limit_sweep(params: SimParams = None, limits_deg: Sequence[float] = (35, 40, 45, 50, 55),
                      motor_cmd: float = 0.9, **kw):
    """Paper Fig. pitchlimit (90 % throttle)."""
    p = params if params is not None else SimParams()
    out = []
    for lim in limits_deg:
        q = dataclasses.replace(p, wing=dataclasses.replace(p.wing, pitch_limit_rad=math.radians(lim)))
        out.append(run_rig(q, motor_cmd, 0.0, **kw))
    return out


def calibrate_resistance(params: SimParams = None, target_hz: float = 10.5, motor_cmd: float = 1.0,
                         bounds=(0.2, 3.0), xtol: float = 1e-3) -> float:
    """Winding+ESC resistance (ohm) that makes the DC drive settle at target_hz."""
    from scipy.optimize import brentq
    p = dataclasses.replace(params if params is not None else SimParams(), motor_model='dc')

    def err(R):
        q = dataclasses.replace(p, motor=dataclasses.replace(p.motor, resistance_ohm=R))
        return run_rig(q, motor_cmd, 0.0, settle_cycles=4, average_cycles=3).frequency_hz[0] - target_hz

    return brentq(err, *bounds, xtol=xtol)


def thrust_vector(res: RigResult, unit: int = 0) -> float:
    """Magnitude of the vectored thrust (F_y, F_z) in the stroke-normal plane (paper F_T)."""
    f = res.force(unit)
    return float(math.hypot(f[1], f[2]))


@dataclass
class GlideResult:
    """Static glide point of the left unit (paper Table glidetest): wing held at phi_0 by the drive."""

    tilt_rad: float
    aoa_rad: float
    lift_n: float
    drag_n: float
    resultant_n: float
    glide_angle_rad: float
    pitch_rad: float
    mean_wrench: np.ndarray

    @property
    def glide_ratio(self) -> float:
        return self.lift_n / self.drag_n if self.drag_n > 0 else float('inf')

    def supported_mass_kg(self, wings: int = 2) -> float:
        return wings * self.lift_n / 9.80665


def glide_point(params: SimParams = None, tilt_rad: float = math.radians(40), airspeed_mps: float = 6.0,
                settle_s: float = 0.3, average_s: float = 0.2) -> GlideResult:
    """Head wind of ``airspeed_mps`` along -x of base_link (the paper's fan); crank held at psi = 0.

    Lift is +z and drag -x of base_link (rig = world); the geometric angle of
    attack is 90 deg - theta_max - beta (paper Fig. glidechord).
    """
    p = params if params is not None else SimParams()
    p = dataclasses.replace(p, plant_mode='rig', motor_model='ideal', wind_mps=(-airspeed_mps, 0.0, 0.0)).validate()
    plant = Plant(p)
    plant.reset(crank_rad=(0.0, 0.0), tilt_rad=(tilt_rad, tilt_rad))   # at phi_0, not the parked reversal
    dt = p.dt_s
    plant.run(int(settle_s / dt), (0.0, 0.0), (tilt_rad, tilt_rad))
    n = int(average_s / dt)
    acc = np.zeros((2, 6))
    th = 0.0
    for _ in range(n):
        plant.step((0.0, 0.0), (tilt_rad, tilt_rad))
        acc += plant.unit_wrench()
        th += plant._th[0]
    W = acc / n
    # left unit frame S -> base_link: X_S = +y, Y_S = -x, Z_S = +z
    F = W[0, :3]
    fb = (-F[1], F[0], F[2])
    lift, drag = fb[2], -fb[0]
    return GlideResult(tilt_rad=tilt_rad, aoa_rad=0.5 * math.pi - p.wing.pitch_limit_rad - tilt_rad,
                       lift_n=lift, drag_n=drag, resultant_n=math.hypot(lift, drag),
                       glide_angle_rad=math.atan2(drag, lift), pitch_rad=th / n, mean_wrench=W)


CONVERGENCE_CASES = (
    ('hover, ideal drive 10 Hz', {'motor_model': 'ideal'}, 1.0, 0.0, (0.0, 0.0, 0.0)),
    ('full throttle, dc drive', {'motor_model': 'dc'}, 1.0, 0.0, (0.0, 0.0, 0.0)),
    ('90 % throttle, tilt 60 deg', {'motor_model': 'dc'}, 0.9, math.radians(60), (0.0, 0.0, 0.0)),
    ('ideal 10 Hz, tilt -45 deg, 3 m/s wind', {'motor_model': 'ideal'}, 1.0, math.radians(-45), (-3.0, 0.0, 0.0)),
)


def convergence_study(dt_s: float = None, n_elements: int = None, cases=CONVERGENCE_CASES,
                      settle_cycles: int = 5, average_cycles: int = 5):
    """Change of the cycle means when dt is halved and when n_elements is doubled.

    Returns rows (case, base result, |dF|/|F| and |dT|/|T| for dt/2 and 2n, and
    the per-component changes relative to |F|, |T|).
    """
    d = SimParams()
    dt_s = dt_s if dt_s is not None else d.dt_s
    n_elements = n_elements if n_elements is not None else d.wing.n_elements
    rows = []
    for name, flat, u, tilt, wind in cases:
        p = SimParams.from_flat({**flat, 'dt_s': dt_s, 'wing.n_elements': n_elements})
        kw = dict(settle_cycles=settle_cycles, average_cycles=average_cycles, wind_mps=wind)
        base = run_rig(p, u, tilt, **kw)
        half = run_rig(dataclasses.replace(p, dt_s=dt_s / 2), u, tilt, **kw)
        dbl = run_rig(dataclasses.replace(p, wing=dataclasses.replace(p.wing, n_elements=2 * n_elements)), u, tilt, **kw)

        def change(other):
            F, T = base.force(0), base.torque(0)
            dF, dT = other.force(0) - F, other.torque(0) - T
            return {'force': float(np.linalg.norm(dF) / np.linalg.norm(F)),
                    'torque': float(np.linalg.norm(dT) / np.linalg.norm(T)),
                    'force_xyz': dF / np.linalg.norm(F), 'torque_xyz': dT / np.linalg.norm(T),
                    'frequency': float(other.frequency_hz[0] / base.frequency_hz[0] - 1.0)}

        rows.append({'case': name, 'base': base, 'half_dt': change(half), 'double_n': change(dbl)})
    return rows


def free_flight_convergence(dts_s=(2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4), throttle: float = 0.85, duration_s: float = 0.2):
    """Free body, zero g, step spin-up from the parked wings: linear and angular momentum (odom)
    after ``duration_s`` for each step, and their change against the finest step (relative)."""
    out = {}
    for dt in dts_s:
        plant = Plant(SimParams.from_flat({'plant_mode': 'free', 'gravity': False, 'dt_s': dt}))
        plant.run(int(round(duration_s / dt)), (throttle, throttle), (0.0, 0.0))
        o = plant.output(detail=False)
        out[dt] = (o.linear_momentum_world_ns.copy(), o.angular_momentum_world_nms.copy())
    P0, L0 = out[min(dts_s)]
    return [(dt, P, L, float(np.linalg.norm(P - P0) / np.linalg.norm(P0)), float(np.linalg.norm(L - L0) / np.linalg.norm(L0)))
            for dt, (P, L) in out.items()]


def glide_sweep(params: SimParams = None, tilts_deg=(25, 30, 35, 40, 45, 50), airspeed_mps: float = 6.0):
    """Paper Table glidetest: tilt 25..50 deg in a 6 m/s head wind, wing held at zero dihedral."""
    return [glide_point(params, math.radians(b), airspeed_mps) for b in tilts_deg]


def static_backdrive_estimate(mu_gear: float = 0.35, mu_bearing: float = 0.25, teeth=((10, 44), (10, 44)),
                              pinion_teeth: int = 16, shafts: int = 3, shaft_to_pitch: float = 1.0 / 6.0,
                              guide_offset_to_span: float = 0.5):
    """Static backdrive efficiency of the paper's train, element by element (the default of
    ``motor.static_load_friction`` is 1 minus it, rounded; sim_model.md, Drive).

    Each element's static loss fraction e (forward efficiency 1 - e; backward 2 - 1/(1 - e),
    the single-friction-contact rule: backdriving loses more than driving):
    spur meshes e = pi mu (1/z1 + 1/z2) (sliding loss along the path of contact); the
    rack-and-pinion the same with z_rack = inf; each shaft's sleeve bearings e = mu_b r_shaft /
    r_pitch; the linear guide, pushed off its axis by the yoke, e = 2 mu_b a/L (edge-loaded
    bushings, offset a, span L); the Scotch-yoke pin rolls (nylon sleeve) and slides little near
    mid-stroke: none.  Defaults: module 0.5 toy gears (19x ~ two 10:44 stages), 16-tooth
    pinion (8 mm), 2 mm brass shafts in iglidur bushings, static coefficients of dry polymer
    pairs (0.3-0.4) and polymer on brass (0.2-0.3).  Returns (rows (name, e, eta_backward),
    total backward efficiency)."""
    rows = []
    for i, (z1, z2) in enumerate(teeth):
        rows.append((f'spur mesh {i + 1} ({z1}:{z2})', math.pi * mu_gear * (1.0 / z1 + 1.0 / z2)))
    rows.append((f'rack and pinion ({pinion_teeth} teeth)', math.pi * mu_gear / pinion_teeth))
    for i in range(shafts):
        rows.append((f'sleeve bearings, shaft {i + 1}', mu_bearing * shaft_to_pitch))
    rows.append(('linear guide (yoke force off axis)', 2.0 * mu_bearing * guide_offset_to_span))
    out, total = [], 1.0
    for name, e in rows:
        eta_b = max(0.0, 2.0 - 1.0 / (1.0 - e))
        out.append((name, e, eta_b))
        total *= eta_b
    return out, total
