"""Calibrate and check the split-cycle roll actuation of wing_sync on the simulated rig.

The synchroniser (``pll.WingSynchroniser``, ``roll_actuation: split_cycle``) turns the mixer's
differential ``d = (u_l - u_r)/2`` into an antiphase modulation at twice the flapping
frequency, locked to each wing's estimated phase. Two numbers make it a drop-in for the plain
differential the mixer models: the modulation phase (where the mean roll moment per amplitude
is largest, including the estimator's and the command path's delay) and the gain (amplitude
per unit of ``d``, so that the mean roll moment equals the plain differential's at hover trim).

This script runs the graph's pieces as the ROS graph does (plant on the rig at dt 0.5 ms,
``wings/joint_states`` at 500 Hz into the two phase estimators, the synchroniser at 250 Hz,
sample-and-hold commands) and prints, measured:

1. the phase scan: mean roll moment per modulation amplitude, phase error RMS, lock;
2. the plain differential for the same ``d`` with the PLL off (what the mixer models);
3. the resulting gain, and a check at the configured defaults: moment vs ``d`` (linearity)
   and the phase lock with a held roll demand.

    python bench/calibrate_split_cycle.py [--quick] [--json out.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stand import DT_S, FRONT, JOINT_EVERY, SYNC_EVERY, hold  # noqa: E402
from tiltwing_control.pll import PhaseEstimator, SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402
from tiltwing_sim.plant import Plant  # noqa: E402


def rig_run(u0: float, d: float, sync_cfg: SyncConfig = None, sync_on: bool = True,
            settle_s: float = 1.0, measure_s: float = 1.0, seed: int = 1) -> dict:
    """Mean body roll moment (N m, about the CoM) and phase statistics with demand u0 +- d."""
    plant = Plant(SimParams.from_flat({'plant_mode': 'rig', 'dt_s': DT_S, 'seed': seed}))
    plant.reset(crank_rad=FRONT)
    est = [PhaseEstimator(), PhaseEstimator()]
    sync = WingSynchroniser(sync_cfg or SyncConfig())
    demand = [u0 + d, u0 - d]
    cmd = [u0, u0]
    n_settle, n = int(round(settle_s / DT_S)), int(round((settle_s + measure_s) / DT_S))
    roll, err, locked, amp = [], [], [], []
    for i in range(n):
        plant.step(cmd, (0.0, 0.0))
        t = plant.time_s
        if (i + 1) % JOINT_EVERY == 0:
            o = plant.output(detail=False)
            for k in (0, 1):
                est[k].update(t, float(o.flap_measured_rad[k]))
        if (i + 1) % SYNC_EVERY == 0:
            el, er = est[0].estimate(t), est[1].estimate(t)
            # before the wings are estimated (first ~cycle) the plain demand at half differential
            if sync_on:
                st = sync.update(t, el, er, demand if i >= n_settle // 2 else [u0, u0], enabled=True)
                cmd = list(st.motor)
                if i >= n_settle:
                    err.append(st.phase_error_rad)
                    locked.append(st.locked)
                    amp.append(st.split_cycle_amplitude)
            else:
                cmd = demand if i >= n_settle // 2 else [u0, u0]
        if i >= n_settle:
            o = plant.output(detail=False)
            roll.append(float(np.sum(o.aero_torque_body_nm[..., 0])))
    crank = plant.crank_rad
    return {'roll_moment_nm': float(np.mean(roll)),
            'phase_error_rms_deg': float(np.degrees(np.sqrt(np.mean(np.square(err))))) if err else math.nan,
            'locked_fraction': float(np.mean(locked)) if locked else math.nan,
            'mean_amplitude': float(np.mean(np.abs(amp))) if amp else 0.0,
            'crank_difference_deg': float(np.degrees(crank[0] - crank[1]))}


def unit_roll_moments(u: float, settle_s: float = 1.0, cycles: int = 10) -> np.ndarray:
    """Per-unit mean body roll moment (N m, about the CoM) at symmetric throttle u, over whole
    cycles. On the rig the units do not interact, so the plain differential's moment is
    M_left(u0 + d) + M_right(u0 - d), exact and free of the phase slip."""
    plant = Plant(SimParams.from_flat({'plant_mode': 'rig', 'dt_s': DT_S}))
    plant.reset(crank_rad=FRONT)
    plant.run(int(round(settle_s / DT_S)), (u, u), (0.0, 0.0))
    c0 = float(plant.crank_rad[0])
    acc, n = np.zeros(2), 0
    while float(plant.crank_rad[0]) < c0 + cycles * 2 * math.pi:
        plant.step((u, u), (0.0, 0.0))
        acc += plant.output(detail=False).aero_torque_body_nm[:, 0]
        n += 1
    return acc / n


def free_flight_roll(d: float, cfg: SyncConfig, t_on_s: float = 1.0, after_s: float = 0.3,
                     u0: float = 0.72) -> list:
    """Free flight with gravity: spun up at u0 on a virtual stand (wings from the front
    reversal, synchroniser on), released at t_on_s with the differential d applied from then.
    Returns the one-period mean roll (deg) every 0.05 s from t_on_s (the release kick is the
    same for +d and -d, so their half-difference is the response to d)."""
    from tiltwing_control.attitude import AttitudeAverage, quat_to_euler
    plant = Plant(SimParams.from_flat({'plant_mode': 'free', 'dt_s': DT_S}))
    plant.reset(position_m=(0.0, 0.0, 1.0), crank_rad=FRONT)
    est = [PhaseEstimator(), PhaseEstimator()]
    sync = WingSynchroniser(cfg)
    att = AttitudeAverage(0.1, 0.5)
    cmd, out = [u0, u0], []
    for i in range(int(round((t_on_s + after_s) / DT_S))):
        plant.step(cmd, (0.0, 0.0))
        t = plant.time_s
        if t < t_on_s:
            hold(plant)
        o = plant.output(detail=False)
        att.add(t, o.orientation_xyzw)
        if (i + 1) % JOINT_EVERY == 0:
            for k in (0, 1):
                est[k].update(t, float(o.flap_measured_rad[k]))
        if (i + 1) % SYNC_EVERY == 0:
            dd = d if t >= t_on_s else 0.0
            cmd = list(sync.update(t, est[0].estimate(t), est[1].estimate(t), [u0 + dd, u0 - dd]).motor)
        if t >= t_on_s - 1e-9 and (i + 1) % 100 == 0:
            out.append(math.degrees(quat_to_euler(att.value())[0]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='coarser phase scan, shorter runs')
    ap.add_argument('--u0', type=float, default=0.72, help='hover trim throttle (default 0.72)')
    ap.add_argument('--json', type=Path, help='write the figures as JSON here')
    a = ap.parse_args(argv)
    if not 0.2 <= a.u0 <= 0.95:
        ap.error(f'--u0 = {a.u0} outside the allowed range [0.2, 0.95]')
    base = SyncConfig(roll_actuation='split_cycle')   # the default is the paper's differential
    step = 30 if a.quick else 15
    meas = 0.6 if a.quick else 1.0
    d_scan = 0.01
    unit_amp = dataclasses.replace(base, split_cycle_gain=1.0)     # amplitude = d
    print(f'1. phase scan at u0 = {a.u0}, amplitude {d_scan} (gain 1): mean roll moment per amplitude')
    scan = []
    for ph_deg in range(0, 360, step):
        cfg = dataclasses.replace(unit_amp, split_cycle_phase_rad=math.radians(ph_deg))
        r = rig_run(a.u0, d_scan, cfg, measure_s=meas)
        scan.append((ph_deg, r['roll_moment_nm'] / d_scan, r))
        print(f'   phase {ph_deg:3d} deg: {r["roll_moment_nm"] / d_scan * 1e3:7.2f} mN m per unit amplitude, '
              f'phase error {r["phase_error_rms_deg"]:.2f} deg RMS, locked {r["locked_fraction"]:.2f}')
    best_deg, best_k, _ = max(scan, key=lambda x: x[1])
    print(f'   largest at {best_deg} deg: {best_k * 1e3:.2f} mN m per unit amplitude '
          f'(configured split_cycle_phase_rad = {math.degrees(base.split_cycle_phase_rad):.0f} deg)')
    d_plain = 0.02
    k_plain = float(unit_roll_moments(a.u0 + d_plain)[0] + unit_roll_moments(a.u0 - d_plain)[1]) / d_plain
    print(f'2. plain differential u0 +- {d_plain} (whole cycles, each unit at its own throttle): '
          f'{k_plain * 1e3:.2f} mN m per unit d')
    gain = k_plain / best_k
    print(f'3. gain for the same moment at trim: split_cycle_gain = {gain:.2f} '
          f'(configured {base.split_cycle_gain:.2f})')
    rows = []
    print('   at the configured defaults (split_cycle, PLL on): moment vs d')
    for d in ((0.005, 0.02, 0.04) if a.quick else (0.0025, 0.005, 0.01, 0.02, 0.03, 0.045)):
        r = rig_run(a.u0, d, base, measure_s=meas)
        rows.append({'d': d, **r})
        print(f'   d = {d:6.4f}: {r["roll_moment_nm"] * 1e3:6.3f} mN m (plain model {k_plain * d * 1e3:6.3f}), '
              f'amplitude {r["mean_amplitude"]:.3f}, phase error {r["phase_error_rms_deg"]:.2f} deg RMS, '
              f'locked {r["locked_fraction"]:.2f}')
    print('4. free flight (gravity, released from a stand after spin-up; response = half-difference of +d and -d runs),'
          f' d = {d_scan}, gain 10: cycle-mean roll (deg) 0.1 / 0.2 / 0.3 s after the step')
    free = []
    for ph_deg in (['plain'] + list(range(0, 360, 30 if a.quick else 30))):
        if ph_deg == 'plain':
            cfg = dataclasses.replace(base, roll_actuation='differential')
        else:
            cfg = dataclasses.replace(base, split_cycle_phase_rad=math.radians(ph_deg), split_cycle_gain=10.0)
        rp, rm = free_flight_roll(d_scan, cfg), free_flight_roll(-d_scan, cfg)
        resp = [0.5 * (x - y) for x, y in zip(rp, rm)]
        free.append({'phase_deg': ph_deg, 'roll_response_deg': resp})
        print(f'   {str(ph_deg):>5}: ' + ' / '.join(f'{resp[k]:6.2f}' for k in (2, 4, 6) if k < len(resp)))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({
            'u0': a.u0, 'scan': [{'phase_deg': p, 'moment_per_amplitude_nm': k, **r} for p, k, r in scan],
            'best_phase_deg': best_deg, 'plain_moment_per_d_nm': k_plain, 'gain': gain, 'check': rows, 'free_flight': free}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
