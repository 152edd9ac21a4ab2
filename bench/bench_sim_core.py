#!/usr/bin/env python3
"""Benchmark of the pure simulation core (no ROS): real-time factor and cost per step.

    PYTHONPATH=src/tiltwing_sim .venv/bin/python bench/bench_sim_core.py [--quick]

Prints the real-time factor (simulated s per wall s) of the free-flight
two-wing model at the default step and blade-element count (DC drive, both
wings flapping), the same with a node-like output() snapshot every step and at
250 Hz, and tables of the cost per step against element count and step.
Best of several repeats (the machine is shared: the load average is printed);
``--cpu-time`` times with the process CPU clock instead of the wall clock, which a
loaded machine distorts less (the process is descheduled, not slowed).
"""
import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src', 'tiltwing_sim'))

from tiltwing_sim.params import SimParams  # noqa: E402
from tiltwing_sim.plant import Plant  # noqa: E402


CLOCK = time.perf_counter


def cost_per_step(flat, sim_s=1.0, repeats=3, output_every=0, cmd=(0.8, 0.8), detail=True):
    """Best time per step (s, CLOCK) over repeats of sim_s simulated seconds."""
    best = float('inf')
    for _ in range(repeats):
        plant = Plant(SimParams.from_flat(flat))
        n = int(round(sim_s / plant.dt_s))
        plant.run(50, cmd, (0.0, 0.0))           # warm up
        t0 = CLOCK()
        if output_every:
            for i in range(n):
                plant.step(cmd, (0.0, 0.0))
                if i % output_every == 0:
                    plant.output(detail)
        else:
            plant.run(n, cmd, (0.0, 0.0))
        best = min(best, (CLOCK() - t0) / n)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer repeats, shorter runs')
    ap.add_argument('--cpu-time', action='store_true', help='process CPU time instead of wall time')
    a = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if a.cpu_time else time.perf_counter
    sim_s, rep = (0.5, 2) if a.quick else (2.0, 3)
    d = SimParams()
    print(f'load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on {os.cpu_count()} cores; '
          f'default dt_s = {d.dt_s * 1e3:g} ms, n_elements = {d.wing.n_elements}; '
          f'{"process CPU" if a.cpu_time else "wall"} time')
    free = {'plant_mode': 'free'}
    c = cost_per_step(free, sim_s, rep)
    print(f'\nfree flight, two wings, DC drive, default dt and n: {c * 1e6:6.1f} us/step  '
          f'real-time factor {d.dt_s / c:5.1f}x   (target >= 20x)')
    every = max(1, round(1.0 / (250 * d.dt_s)))
    for label, oe, det in (('+ output(detail=False) at 250 Hz (node streams)', every, False),
                           ('+ output() full detail at 250 Hz', every, True),
                           ('+ output(detail=False) every step', 1, False)):
        c1 = cost_per_step(free, sim_s, rep, output_every=oe, detail=det)
        print(f'  {label:48s} {c1 * 1e6:6.1f} us/step  real-time factor {d.dt_s / c1:5.1f}x')
    for label, flat, cmd in (('rig, DC drive', {'plant_mode': 'rig'}, (0.8, 0.8)),
                             ('rig, ideal drive', {'plant_mode': 'rig', 'motor_model': 'ideal'}, (0.8, 0.8)),
                             ('free, ideal drive', {'plant_mode': 'free', 'motor_model': 'ideal'}, (0.8, 0.8)),
                             ('free, on the landing gear, throttle 0.3', {'plant_mode': 'free', 'body.ground_enabled': True},
                              (0.3, 0.3))):
        c = cost_per_step(flat, sim_s, rep, cmd=cmd)
        print(f'{label:50s} {c * 1e6:6.1f} us/step  real-time factor {d.dt_s / c:5.1f}x')

    print('\ncost per step vs blade elements per wing (free flight, default dt):')
    print(f'  {"n_elements":>10s} {"us/step":>8s} {"RTF":>6s}')
    for n in (4, 8, 12, 24, 48, 96):
        c = cost_per_step({**free, 'wing.n_elements': n}, sim_s / 2, rep)
        print(f'  {n:10d} {c * 1e6:8.1f} {d.dt_s / c:6.1f}')
    print('\nreal-time factor vs step (free flight, default n; the cost per step does not depend on dt):')
    print(f'  {"dt [ms]":>10s} {"us/step":>8s} {"RTF":>6s}')
    for dt in (0.25e-3, 0.5e-3, 1e-3, 2e-3):
        c = cost_per_step({**free, 'dt_s': dt}, sim_s / 2, rep)
        print(f'  {dt * 1e3:10.2f} {c * 1e6:8.1f} {dt / c:6.1f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
