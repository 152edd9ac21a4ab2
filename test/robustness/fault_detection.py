"""How fast the stack's own PLL notices each simulated sensor fault (no ROS; deterministic).

The plant (rig, DC drive) under the wing-synchronisation loop as in test/control/sim_harness.py,
with tiltwing_sim.faults between the plant's measured angle and the phase estimators, i.e.
what wing_sync sees on wings/joint_states. Prints the measured figures of docs/safety.md:

    python test/robustness/fault_detection.py
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tiltwing_control.pll import EstimatorConfig, PhaseEstimator, SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_sim.faults import FaultInjector  # noqa: E402

from control.sim_harness import make_plant  # noqa: E402

T_ON_S = 4.0
THROTTLE = 0.8


def run(fault: str, after_s: float = 2.0, sample_rate_hz: float = 500.0, seed: int = 1):
    """Inject `fault` (a fault_command text) at T_ON_S on a locked rig; return what the PLL saw.

    {'locked_before': bool, 'invalid_s': first time the left estimate went invalid after the
    onset (s after onset, None if never), 'unlocked_s': same for the lock flag,
    'relocked_s': time after the fault's end until locked again (None if not within the run),
    'max_true_error_rad': worst true crank phase error after the onset,
    'locked_at_end': the lock flag at the end of the run}
    """
    plant = make_plant()
    est = (PhaseEstimator(EstimatorConfig()), PhaseEstimator(EstimatorConfig()))
    sync = WingSynchroniser(SyncConfig())
    inj = FaultInjector(seed=seed)
    every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
    n = int(round((T_ON_S + after_s) / plant.dt_s))
    cmd = [THROTTLE, THROTTLE]
    injected = False
    res = {'locked_before': False, 'invalid_s': None, 'unlocked_s': None, 'relocked_s': None,
           'max_true_error_rad': 0.0, 'locked_at_end': False}
    end_s = None
    for i in range(n):
        plant.step(inj.apply_motor(cmd, plant.time_s), inj.apply_tilt((0.0, 0.0), plant.time_s, plant.dt_s))
        if (i + 1) % every:
            continue
        t = plant.time_s
        if not injected and t >= T_ON_S:
            inj.command(fault, t)
            f = inj.faults[0]
            end_s = f.start_s + f.duration_s if f.duration_s > 0 else None
            injected = True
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
        if not injected:
            res['locked_before'] = st.locked
            continue
        dt_on = t - T_ON_S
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


FAULTS = ['dropout:left/0.5', 'freeze:left/0.5', 'noise:left:0.05/0.5', 'noise:left:0.2/0.5',
          'noise:left:0.5/0.5', 'reset:left:0.5/0.05', 'reset:left:0.1/0.05',
          'weak_motor:left:0.9', 'weak_motor:left:0.7', 'weak_motor:left:0.5']


def main():
    print(f'rig, DC drive, throttle {THROTTLE}, 500 Hz samples; fault on the left wing at t = {T_ON_S} s, '
          f'run to t = {T_ON_S + 2.0} s')
    print(f"{'fault':24s} {'locked before':>13s} {'estimate invalid':>17s} {'PLL unlocked':>13s} "
          f"{'relocked after end':>19s} {'locked at end':>14s} {'worst true phase error':>23s}")
    for f in FAULTS:
        r = run(f)
        ms = lambda v: '-' if v is None else f'{v * 1e3:.0f} ms'  # noqa: E731
        print(f"{f:24s} {str(r['locked_before']):>13s} {ms(r['invalid_s']):>17s} {ms(r['unlocked_s']):>13s} "
              f"{ms(r['relocked_s']):>19s} {str(r['locked_at_end']):>14s} "
              f"{math.degrees(r['max_true_error_rad']):>19.1f} deg")


if __name__ == '__main__':
    main()
