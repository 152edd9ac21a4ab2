#!/usr/bin/env python3
"""Cost of the control cores per call, without ROS: what each node's callbacks compute.

    PYTHONPATH=src/tiltwing_control python bench/perf/core_costs.py [--quick] [--json]

* wing_sync, per wing-angle sample: PhaseEstimator.update for both wings, then the
  estimates and WingSynchroniser.update (one motor command), on two wings flapping at
  10 Hz, sampled at 1 kHz, defaults of config/control.yaml (the ParamSpec defaults).
* the same with one proposed change, patched in this process only (python_bool_accept).
* mode_manager, per control tick: ModeMachine.update + Mixer.allocate in HOVER at hover
  thrust with a small varying moment demand.
Best of a few repeats (median per call inside each), with the machine's load average.
"""
import argparse
import json
import math
import os
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..')
sys.path.insert(0, os.path.join(ROOT, 'src', 'tiltwing_control'))

from tiltwing_control.config import MODE_MANAGER, WING_SYNC, mode_manager_configs, wing_sync_configs  # noqa: E402
from tiltwing_control.mixers import Mixer  # noqa: E402
from tiltwing_control.modes import HOVER, ModeInputs, ModeMachine  # noqa: E402
from tiltwing_control.pll import PhaseEstimator, WingSynchroniser  # noqa: E402


def defaults(table):
    return {s.name: s.default for s in table}


def wing_sync_cost(n: int, rate_hz: float = 1000.0):
    est_cfg, sync_cfg = wing_sync_configs(defaults(WING_SYNC))
    est = [PhaseEstimator(est_cfg), PhaseEstimator(est_cfg)]
    sync = WingSynchroniser(sync_cfg)
    w = 2.0 * math.pi * 10.0
    warm = int(2.0 * rate_hz)
    per = []
    for i in range(warm + n):
        t = i / rate_hz
        t0 = time.perf_counter()
        est[0].update(t, 1.55 * math.sin(w * t))
        est[1].update(t, 1.55 * math.sin(w * t - 0.04 * math.sin(4.4 * t)))
        sync.update(t, est[0].estimate(t), est[1].estimate(t), [0.71, 0.71], enabled=True)
        if i >= warm:
            per.append(time.perf_counter() - t0)
    per.sort()
    return per[len(per) // 2], per[int(0.99 * len(per))]


def mode_manager_cost(n: int, rate_hz: float = 100.0, **overrides):
    mixer_cfg, mode_cfg = mode_manager_configs({**defaults(MODE_MANAGER), **overrides})
    mixer = Mixer(mixer_cfg)
    machine = ModeMachine(mode_cfg, t_s=0.0)
    mixer.reset([0.0, 0.0, 0.0, 0.0], 0.0)
    inputs = ModeInputs(feedback_ok=True, pll_locked=True, wings_stopped=False)
    machine.request(HOVER, 0.0, inputs)
    warm = int(3.0 * rate_hz)      # past the spin-up ramp
    per = []
    for i in range(warm + n):
        t = (i + 1) / rate_hz
        demand = [0.294, 0.0, 0.0, 2e-4 * math.sin(1.9 * t)]
        t0 = time.perf_counter()
        st = machine.update(t, inputs)
        mixer.allocate(demand, t, st.mix_from, st.mix_to, st.sigma)
        if i >= warm:
            per.append(time.perf_counter() - t0)
    per.sort()
    return per[len(per) // 2], per[int(0.99 * len(per))]


def python_bool_accept():
    """Proposal, measured here only: PhaseEstimator._correct returning a Python bool.

    It returns ``abs(innov) <= gate`` on numpy scalars, a numpy bool; the estimator keeps
    the last 64 in a deque and counts the rejects every sample, and deque.count compares
    numpy bools about 300x slower than Python bools (the profile in docs/performance.md).
    Patched in this process only: the core itself is not changed by the benchmark."""
    orig = PhaseEstimator._correct

    def _correct(self, phi):
        return bool(orig(self, phi))
    PhaseEstimator._correct = _correct
    return orig


def measure(quick: bool):
    rep = 2 if quick else 4
    n = 1000 if quick else 4000
    ws = min((wing_sync_cost(n) for _ in range(rep)), key=lambda x: x[0])
    mm = min((mode_manager_cost(200 if quick else 800) for _ in range(rep)), key=lambda x: x[0])
    orig = python_bool_accept()
    try:
        wsb = min((wing_sync_cost(n) for _ in range(rep)), key=lambda x: x[0])
    finally:
        PhaseEstimator._correct = orig
    by_iter = {}
    for it in (1, 2, 4, 8):
        c = min((mode_manager_cost(100 if quick else 400, **{'mixer.newton_iterations': it}) for _ in range(rep)),
                key=lambda x: x[0])
        by_iter[it] = c[0] * 1e6
    return {'load_average': os.getloadavg()[0],
            'mode_manager_per_tick_us_vs_newton_iterations': by_iter,
            'wing_sync_per_sample_us': {'p50': ws[0] * 1e6, 'p99': ws[1] * 1e6},
            'wing_sync_per_sample_python_bool_us': {'p50': wsb[0] * 1e6, 'p99': wsb[1] * 1e6},
            'mode_manager_per_tick_us': {'p50': mm[0] * 1e6, 'p99': mm[1] * 1e6}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--json', action='store_true', help='print one JSON line instead of the table')
    a = ap.parse_args(argv)
    r = measure(a.quick)
    if a.json:
        print(json.dumps(r))
        return 0
    ws, mm = r['wing_sync_per_sample_us'], r['mode_manager_per_tick_us']
    print(f"load average {r['load_average']:.2f}")
    print(f"wing_sync core per sample (2 estimator updates + synchroniser): p50 {ws['p50']:7.1f} us  p99 {ws['p99']:7.1f} us"
          f"  -> {ws['p50'] * 0.1:.1f} % of a core at 1 kHz")
    wb = r['wing_sync_per_sample_python_bool_us']
    print(f"  the same with the estimator's accept flag as a Python bool (proposal): p50 {wb['p50']:7.1f} us  "
          f"p99 {wb['p99']:7.1f} us  ({ws['p50'] / wb['p50']:.1f}x less)")
    print(f"mode_manager core per tick (mode machine + HOVER allocation):    p50 {mm['p50']:7.1f} us  p99 {mm['p99']:7.1f} us"
          f"  -> {mm['p50'] * 0.01:.1f} % of a core at 100 Hz")
    print('  p50 vs mixer.newton_iterations: '
          + ', '.join(f'{k}: {v:.0f} us' for k, v in r['mode_manager_per_tick_us_vs_newton_iterations'].items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
