"""Identify the hovering body's attitude dynamics in simulation, per axis, on a gimbal and free.

The graph's actuator path below the mixer, as the ROS graph runs it (plant dt 0.5 ms,
``wings/joint_states`` 500 Hz into the two phase estimators, wing_sync at 250 Hz with the
split-cycle roll modulation), and three inputs applied directly:

* roll: the mixer differential d = (u_l - u_r)/2 (wing_sync turns it into the modulation),
* pitch: symmetric stroke-plane tilt b (both tilts +b),
* yaw: antisymmetric tilt (left +b, right -b).

The body is spun up at hover throttle held level and at rest (a virtual stand) and then
either released (``free``) or kept on a ``gimbal`` (centre of mass pinned, rotation free).
The input step starts at the release; each response is the half-difference of a +step and a
-step run (the common release transient and, to first order, the intra-cycle swing cancel).
Printed:

1. per mount and input: the cycle-mean (one true crank period) and the instantaneous body
   rates per unit input at 0.02 ... 0.3 s, the common part (the release kick), and a
   first-order-with-delay fit of the cycle-mean rate of the axis the input mainly moves;
2. the split-cycle phase scan on the gimbal: roll and yaw rate per unit d against the
   modulation phase (is there a phase that yaws instead of rolling?).

    python bench/identify_free_flight.py [--quick] [--json out.json]    (about 1 min)
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stand import DT_S, FRONT, JOINT_EVERY, SYNC_EVERY, hold  # noqa: E402
from tiltwing_control.attitude import quat_to_euler  # noqa: E402
from tiltwing_control.pll import PhaseEstimator, SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402
from tiltwing_sim.plant import Plant  # noqa: E402

U0 = 0.72            # hover trim throttle (docs/flight_control.md, item 1)
T_ON_S = 1.0         # spin-up on the stand, s
LEAD_S = 0.15        # logged before the release (cycle means exist from the step on)


def run(axis: str, amp: float, sync_cfg: SyncConfig, mount: str = 'free', after_s: float = 0.4,
        u0: float = U0, seed: int = 1, feedback=None) -> dict:
    """One run: stand until T_ON_S, then ``mount`` ('free' or 'gimbal') with the ``axis`` input
    ('roll' d, 'pitch' / 'yaw' tilt in rad) stepped to ``amp``. ``feedback(t, o)`` (optional)
    returns extra (d, b_pitch, b_yaw) added after the release (closed-loop checks).
    Returns 1 kHz samples of t, euler, body rate, crank, position, velocity."""
    plant = Plant(SimParams.from_flat({'plant_mode': 'free', 'dt_s': DT_S, 'seed': seed}))
    plant.reset(position_m=(0.0, 0.0, 1.0), crank_rad=FRONT)
    est = [PhaseEstimator(), PhaseEstimator()]
    sync = WingSynchroniser(sync_cfg)
    cmd, tilt = [u0, u0], [0.0, 0.0]
    log = {k: [] for k in ('t', 'rpy', 'w', 'crank', 'x', 'v', 'q')}
    d = bp = by = 0.0
    for i in range(int(round((T_ON_S + after_s) / DT_S))):
        plant.step(cmd, tilt)
        t = plant.time_s
        if t < T_ON_S:
            hold(plant, True)
        elif mount == 'gimbal':
            hold(plant, False)
        o = plant.output(detail=False)
        on = t >= T_ON_S
        if (i + 1) % JOINT_EVERY == 0:
            for k in (0, 1):
                est[k].update(t, float(o.flap_measured_rad[k]))
        if (i + 1) % SYNC_EVERY == 0:
            d = bp = by = 0.0
            if on:
                d, bp, by = {'roll': (amp, 0, 0), 'pitch': (0, amp, 0), 'yaw': (0, 0, amp), 'none': (0, 0, 0)}[axis]
                if feedback is not None:
                    fd, fp, fy = feedback(t, o)
                    d, bp, by = d + fd, bp + fp, by + fy
            cmd = list(sync.update(t, est[0].estimate(t), est[1].estimate(t), [u0 + d, u0 - d]).motor)
            tilt = [bp + by, bp - by]
        if t >= T_ON_S - LEAD_S and (i + 1) % 2 == 0:
            log['t'].append(t - T_ON_S)
            log['rpy'].append(quat_to_euler(o.orientation_xyzw))
            log['q'].append(tuple(o.orientation_xyzw))
            log['w'].append(tuple(o.angular_velocity_body_rad_s))
            log['crank'].append(float(np.mean(o.crank_rad)))
            log['x'].append(tuple(o.position_m))
            log['v'].append(tuple(o.velocity_world_mps))
    return {k: np.asarray(v) for k, v in log.items()}


def cycle_mean(log: dict, key: str) -> np.ndarray:
    """One-period (true crank) trailing mean of log[key] at every sample; NaN before a cycle."""
    t, c, x = log['t'], log['crank'], log[key]
    out = np.full(x.shape, np.nan)
    dt = np.diff(t).reshape((-1,) + (1,) * (x.ndim - 1))
    cs = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(0.5 * (x[1:] + x[:-1]) * dt, axis=0)])
    for i in range(len(t)):
        j = np.searchsorted(c, c[i] - 2 * math.pi)
        if c[i] - 2 * math.pi < c[0] or j >= i:
            continue
        out[i] = (cs[i] - cs[j]) / (t[i] - t[j])
    return out


def half_difference(axis: str, amp: float, cfg: SyncConfig, mount: str, after_s: float = 0.4) -> dict:
    """Cycle-mean responses (angles deg, rates rad/s) to +amp minus to -amp, halved, plus the
    common part (the release transient, the mean of the two)."""
    a, b = run(axis, amp, cfg, mount, after_s), run(axis, -amp, cfg, mount, after_s)
    res = {'t': a['t'], 'w_inst': 0.5 * (a['w'] - b['w'])}
    for key in ('rpy', 'w'):
        ma, mb = cycle_mean(a, key), cycle_mean(b, key)
        scale = 180.0 / math.pi if key == 'rpy' else 1.0
        res[key] = 0.5 * (ma - mb) * scale
        res[key + '_common'] = 0.5 * (ma + mb) * scale
    return res


def fit_rate_model(t: np.ndarray, rate: np.ndarray, t_max: float) -> tuple:
    """First-order rate response to a unit step, with delay: r(t) = K (1 - exp(-(t-T)/tau)),
    least squares over a grid of (T, tau); returns (K, tau, T, rms)."""
    sel = np.isfinite(rate) & (t <= t_max)
    tt, rr = t[sel], rate[sel]
    best = None
    for T in np.arange(0.0, 0.15, 0.005):
        for tau in np.arange(0.01, 0.6, 0.01):
            basis = np.where(tt > T, 1.0 - np.exp(-(tt - T) / tau), 0.0)
            den = basis @ basis
            if den <= 0:
                continue
            K = (basis @ rr) / den
            rms = math.sqrt(np.mean((rr - K * basis) ** 2))
            if best is None or rms < best[3]:
                best = (float(K), float(tau), float(T), rms)
    return best


AXIS_INDEX = {'roll': 0, 'pitch': 1, 'yaw': 2}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='skip the split-cycle phase scan')
    ap.add_argument('--json', type=Path, help='write the figures as JSON here')
    a = ap.parse_args(argv)
    out = {}
    base = SyncConfig(roll_actuation='split_cycle', split_cycle_gain=10.0, split_cycle_phase_rad=math.radians(90.0))
    steps = {'roll': 0.01, 'pitch': math.radians(5.0), 'yaw': math.radians(5.0)}
    names = {'roll': 'split-cycle d (gain 10, phase 90 deg), per unit d',
             'pitch': 'symmetric tilt, per rad', 'yaw': 'antisymmetric tilt (left +, right -), per rad'}
    print(f'1. step responses at u0 = {U0} (d = {steps["roll"]}, tilts {math.degrees(steps["pitch"]):.0f} deg), '
          'half-difference of +/- runs, body rates per unit input (rad/s)')
    times = (0.02, 0.04, 0.06, 0.1, 0.15, 0.2, 0.3)
    for mount in ('gimbal', 'free'):
        for axis in ('roll', 'pitch', 'yaw'):
            r = half_difference(axis, steps[axis], base, mount, after_s=0.3)
            t, k = r['t'], steps[axis]
            rows = [int(np.argmin(np.abs(t - s))) for s in times]
            i = AXIS_INDEX[axis]
            fit = fit_rate_model(t, r['w'][:, 0 if axis == 'yaw' else i] / k, 0.3 if mount == 'gimbal' else 0.2)
            out[f'{mount}_{axis}'] = {'t': t[rows].tolist(), 'cycle_mean_rate_per_unit': (r['w'][rows] / k).tolist(),
                                      'instantaneous_rate_per_unit': (r['w_inst'][rows] / k).tolist(),
                                      'response_deg': r['rpy'][rows].tolist(),
                                      'release_common_deg': r['rpy_common'][rows].tolist(), 'fit': fit}
            print(f'   {mount}, {names[axis]}:  t (s) | cycle-mean roll/pitch/yaw rate | instantaneous roll/pitch/yaw rate'
                  ' | release kick (common part) roll/pitch/yaw deg')
            for q in rows:
                wm, wi, c = r['w'][q] / k, r['w_inst'][q] / k, r['rpy_common'][q]
                print(f'      {t[q]:4.2f} | {wm[0]:7.1f} {wm[1]:7.1f} {wm[2]:7.1f} | {wi[0]:7.1f} {wi[1]:7.1f} {wi[2]:7.1f}'
                      f' | {c[0]:6.1f} {c[1]:6.1f} {c[2]:6.1f}')
            ax = 'roll' if axis == 'yaw' else axis
            print(f'      first-order fit of the cycle-mean {ax} rate: K = {fit[0]:.4g} rad/s per unit, '
                  f'tau = {fit[1]:.3f} s, delay = {fit[2]:.3f} s incl. the averaging\'s T/2 (rms {fit[3]:.3g})')
    if not a.quick:
        print('2. split-cycle phase scan on the gimbal, d = 0.01, gain 10: mean cycle-mean rate 0.15-0.3 s per unit d')
        scan = []
        for ph in range(0, 360, 30):
            cfg = SyncConfig(roll_actuation='split_cycle', split_cycle_gain=10.0, split_cycle_phase_rad=math.radians(ph))
            r = half_difference('roll', 0.01, cfg, 'gimbal', after_s=0.3)
            sel = (r['t'] > 0.15) & (r['t'] <= 0.3)
            m = r['w'][sel].mean(axis=0) / 0.01
            scan.append({'phase_deg': ph, 'rate_per_unit': m.tolist()})
            print(f'   phase {ph:3d} deg: roll {m[0]:7.1f}  pitch {m[1]:5.1f}  yaw {m[2]:6.1f}')
        out['split_cycle_phase_scan'] = scan
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
