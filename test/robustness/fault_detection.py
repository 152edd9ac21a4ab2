"""How fast the stack's own PLL notices each simulated sensor fault (no ROS; deterministic).

The plant (rig, DC drive) under the wing-synchronisation loop as in test/control/sim_harness.py,
with tiltwing_sim.faults between the plant's measured angle and the phase estimators, i.e.
what wing_sync sees on wings/joint_states. Prints the measured figures of docs/safety.md:

    python test/robustness/fault_detection.py
"""
from __future__ import annotations

import copy

import numpy as np
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tiltwing_control.pll import EstimatorConfig, PhaseEstimator, SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_control.sync_health import ERROR, SyncHealthMonitor  # noqa: E402
from tiltwing_sim.faults import FaultInjector  # noqa: E402

from control.sim_harness import make_plant  # noqa: E402

T_ON_S = 4.0
HEALTH_RATE_HZ = 50.0      # wing_sync's status_rate_hz: the health monitor runs there
THROTTLE = 0.8


_LOCKED = {}


def _locked_rig(sample_rate_hz: float):
    """Plant, estimators and synchroniser run to T_ON_S (locked), once per rate; copies are handed out."""
    if sample_rate_hz not in _LOCKED:
        plant = make_plant()
        est = (PhaseEstimator(EstimatorConfig()), PhaseEstimator(EstimatorConfig()))
        sync = WingSynchroniser(SyncConfig())
        every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
        cmd = [THROTTLE, THROTTLE]
        st = None
        for i in range(int(round(T_ON_S / plant.dt_s))):
            plant.step(cmd, (0.0, 0.0))
            if (i + 1) % every:
                continue
            st = _sample(plant, est, sync)
            cmd = list(st.motor)
        _LOCKED[sample_rate_hz] = (plant, est, sync, cmd, bool(st and st.locked))
    return copy.deepcopy(_LOCKED[sample_rate_hz])


def _sample(plant, est, sync, enabled: bool = True):
    """One wing-angle sample of the plant's measured angles into both estimators and the
    synchroniser (at the fixed throttle), as wing_sync does per sample; its status."""
    t = plant.time_s
    out = plant.output(detail=False)
    for k in (0, 1):
        est[k].update(t, float(out.flap_measured_rad[k]))
    return sync.update(t, est[0].estimate(t), est[1].estimate(t), [THROTTLE, THROTTLE], enabled=enabled)


def _advance(plant, est, sync, cmd, duration_s, every):
    for i in range(int(round(duration_s / plant.dt_s))):
        plant.step(cmd, (0.0, 0.0))
        if (i + 1) % every:
            continue
        cmd = list(_sample(plant, est, sync).motor)
    return cmd


def run(fault: str, after_s: float = 2.0, sample_rate_hz: float = 500.0, seed: int = 1,
        onset_delay_s: float = 0.0):
    """Inject `fault` (a fault_command text) at T_ON_S + onset_delay_s on a locked rig (the
    delay picks the phase of the stroke at the onset); return what the PLL saw.

    {'locked_before': bool, 'invalid_s': first time the left estimate went invalid after the
    onset (s after onset, None if never), 'unlocked_s': same for the lock flag,
    'relocked_s': time after the fault's end until locked again (None if not within the run),
    'max_true_error_rad': worst true crank phase error after the onset,
    'locked_at_end': the lock flag at the end of the run,
    'error_s': first wing_sync health ERROR (a wing without an estimate) after the onset,
    'weak_s' / 'weak_side': when and which weak motor the health monitor reported (None / '')}

    The health monitor runs at wing_sync's status rate (HEALTH_RATE_HZ), as in the node.
    """
    plant, est, sync, cmd, locked = _locked_rig(sample_rate_hz)
    every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
    if onset_delay_s > 0.0:
        cmd = _advance(plant, est, sync, cmd, onset_delay_s, every)
        locked = sync.locked
    inj = FaultInjector(seed=seed)
    inj.command(fault, plant.time_s)
    f = inj.faults[0]
    end_s = f.start_s + f.duration_s if f.duration_s > 0 else None
    res = {'locked_before': locked, 'invalid_s': None, 'unlocked_s': None, 'relocked_s': None,
           'max_true_error_rad': 0.0, 'locked_at_end': False, 'error_s': None, 'weak_s': None, 'weak_side': ''}
    t_on = plant.time_s
    health = SyncHealthMonitor()
    every_health = max(1, round(sample_rate_hz / HEALTH_RATE_HZ))
    n_sample = 0
    for i in range(int(round(after_s / plant.dt_s))):
        plant.step(inj.apply_motor(cmd, plant.time_s), inj.apply_tilt((0.0, 0.0), plant.time_s, plant.dt_s))
        if (i + 1) % every:
            continue
        t = plant.time_s
        out = plant.output(detail=False)
        for k in (0, 1):
            m = inj.apply_flap(k, float(out.flap_measured_rad[k]), 0.0, t)
            if m is None or not math.isfinite(m[0]) or abs(m[0]) > math.pi:   # joint_samples' check
                continue
            try:
                est[k].update(t, m[0])
            except ValueError:
                est[k].reset()
        el, er = est[0].estimate(t), est[1].estimate(t)
        st = sync.update(t, el, er, [THROTTLE, THROTTLE], enabled=True)
        cmd = list(st.motor)
        dt_on = t - t_on
        n_sample += 1
        if n_sample % every_health == 0:
            h = health.update(t, True, el.valid, er.valid, st.locked, st.state, st.trim, st.mismatch_trim, st.mean_demand)
            if res['error_s'] is None and h.level == ERROR:
                res['error_s'] = dt_on
            if res['weak_s'] is None and h.weak_motor:
                res['weak_s'], res['weak_side'] = dt_on, h.weak_motor
        err = abs((out.crank_rad[0] - out.crank_rad[1] + math.pi) % (2 * math.pi) - math.pi)
        res['max_true_error_rad'] = max(res['max_true_error_rad'], err)
        if res['invalid_s'] is None and not el.valid:
            res['invalid_s'] = dt_on
        if res['unlocked_s'] is None and not st.locked:
            res['unlocked_s'] = dt_on
        res['locked_at_end'] = st.locked
        if end_s is not None and t >= end_s and res['relocked_s'] is None and st.locked \
                and res['unlocked_s'] is not None:
            res['relocked_s'] = t - end_s
    return res


def weak_motor_roll(scale: float, synchronise: bool = True, settle_s: float = 2.0, window_s: float = 1.0,
                    sample_rate_hz: float = 500.0) -> dict:
    """The rig's mean body roll moment (N m, base_link x) over `window_s` after a left motor
    weakened to `scale` has had `settle_s`, with the synchroniser trimming (True) or the
    commands passed through untrimmed (False); plus whether the PLL was locked at the end.
    A weaker motor flaps its wing slower, so its lift falls behind and the body rolls; equal
    frequencies (the synchroniser's trim) mean equal lift."""
    plant, est, sync, cmd, _ = _locked_rig(sample_rate_hz)
    every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
    inj = FaultInjector(seed=1)
    inj.command(f'weak_motor:left:{scale}', plant.time_s)
    t_end = plant.time_s + settle_s + window_s
    roll, st = [], None
    while plant.time_s < t_end - 1e-9:
        plant.step(inj.apply_motor(cmd, plant.time_s), (0.0, 0.0))
        in_window = plant.time_s > t_end - window_s
        if in_window:
            roll.append(float(np.sum(plant.output().aero_torque_body_nm[:, 0])))
        if round(plant.time_s / plant.dt_s) % every:
            continue
        st = _sample(plant, est, sync, enabled=synchronise)
        cmd = list(st.motor)
    return {'mean_roll_nm': float(np.mean(roll)), 'locked': bool(st.locked),
            'frequency_hz': (float(st.left_frequency_hz), float(st.right_frequency_hz))}


FAULTS = ['dropout:left/0.5', 'freeze:left/0.5', 'noise:left:0.05/0.5', 'noise:left:0.2/0.5',
          'noise:left:0.5/0.5', 'reset:left:0.5/0.05', 'reset:left:0.1/0.05',
          'weak_motor:left:0.9', 'weak_motor:left:0.7', 'weak_motor:left:0.5']


#: onsets spread over one stroke cycle (~95 ms at throttle 0.8)
ONSET_DELAYS_S = (0.0, 0.019, 0.038, 0.057, 0.076)


def main():
    print(f'rig, DC drive, throttle {THROTTLE}, 500 Hz samples; fault on the left wing at t = {T_ON_S} s '
          f'+ {", ".join(f"{d * 1e3:.0f}" for d in ONSET_DELAYS_S)} ms (one cycle of onsets), 2 s after it')
    print('ranges over the onsets (min-max); "-": never; n/N: how many onsets')
    print(f"{'fault':24s} {'estimate invalid':>18s} {'PLL unlocked':>18s} {'relocked after end':>20s} "
          f"{'locked at end':>14s} {'worst true phase error':>23s} {'health ERROR':>14s} {'weak motor reported':>22s}")

    def span(vals, scale=1e3, unit='ms'):
        got = [v for v in vals if v is not None]
        if not got:
            return '-'
        txt = f'{min(got) * scale:.0f}-{max(got) * scale:.0f} {unit}'
        return txt if len(got) == len(vals) else f'{txt} ({len(got)}/{len(vals)})'
    for f in FAULTS:
        rs = [run(f, onset_delay_s=d) for d in ONSET_DELAYS_S]
        assert all(r['locked_before'] for r in rs)
        ends = sum(r['locked_at_end'] for r in rs)
        print(f"{f:24s} {span([r['invalid_s'] for r in rs]):>18s} {span([r['unlocked_s'] for r in rs]):>18s} "
              f"{span([r['relocked_s'] for r in rs]):>20s} {f'{ends}/{len(rs)}':>14s} "
              f"{span([r['max_true_error_rad'] for r in rs], 180 / math.pi, 'deg'):>23s} "
              f"{span([r['error_s'] for r in rs]):>14s} "
              f"{(span([r['weak_s'] for r in rs]) + ' ' + ','.join(sorted({r['weak_side'] for r in rs if r['weak_side']}))).strip():>22s}")


if __name__ == '__main__':
    main()
