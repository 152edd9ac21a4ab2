#!/usr/bin/env python3
"""Probe a change of the flight controller's parameters in the free-flight hover harness.

    source scripts/setup.sh && python bench/probe_hover.py '<json overrides>' [hover_s] [seeds] [timings] [latency_ms]

e.g. ``python bench/probe_hover.py '{"attitude.kp_per_s": [30, 12, 2]}' 15 1,3 event``. The
overrides are 'section.field' values applied to config/control_attitude.yaml
(FlightControlConfig.replace); the flight is test/flight/hover_harness.fly_hover (take-off
from the cradle, SETTLE_S, then hover_s of hover) per timing ('event': today's graph, the
harness default; 'tick': mixing on the 100 Hz tick, wing_sync at 250 Hz) and seed, with
``latency_ms`` (default 0) of added command latency (HoverSim.command_latency_s). Prints one
line: per flight the max / 99th percentile / rms of the cycle-averaged attitude error (whole
rotation, heading included, deg) and the max altitude error (cm), or DIV@t when the tilt
passed 60 deg at simulated time t. The tuning figures in docs/flight_control.md ("Hover
design", session 4) are from this script. One flight at a time (about 0.7 s of wall time per
simulated second on this 2-core machine).
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test'))

import numpy as np  # noqa: E402

from flight.hover_harness import controller_config_from_yaml, fly_hover  # noqa: E402
from tiltwing_control.attitude import attitude_error  # noqa: E402

TIMING = {'event': {}, 'tick': {'mix_on_arrival': False, 'sync_rate_hz': 250.0}}


def probe(overrides: dict, hover_s: float, seeds, timings, latency_s: float = 0.0):
    cfg = controller_config_from_yaml().replace(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()})
    out = []
    for tm in timings:
        for s in seeds:
            sim, rep = fly_hover(hover_s, seed=s, controller_config=cfg, command_latency_s=latency_s, **TIMING[tm])
            a = sim.log.arrays()
            m = (a['t'] >= rep.window_s[0]) & (a['t'] <= rep.window_s[1])
            if not rep.completed or not m.any():
                out.append(f'{tm}{s}:DIV@{sim.t:.1f}')
                continue
            e = np.degrees([np.linalg.norm(attitude_error(q, qs)) for q, qs in zip(a['q_true_avg'][m], a['q_sp'][m])])
            out.append(f'{tm}{s}:max {e.max():.1f}/p99 {np.percentile(e, 99):.1f}/rms {np.sqrt(np.mean(e ** 2)):.2f}'
                       f'/alt {100 * rep.max_altitude_error_m:.1f}cm')
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print(__doc__)
        return 2
    try:
        overrides = json.loads(argv[0])
        hover_s = float(argv[1]) if len(argv) > 1 else 8.0
        seeds = [int(x) for x in (argv[2] if len(argv) > 2 else '1,2').split(',')]
        timings = (argv[3] if len(argv) > 3 else 'event,tick').split(',')
        latency_s = float(argv[4]) * 1e-3 if len(argv) > 4 else 0.0
    except ValueError as exc:
        print(f'bad arguments: {exc}', file=sys.stderr)
        return 2
    if not isinstance(overrides, dict) or any(t not in TIMING for t in timings) or not 0.5 <= hover_s <= 600:
        print('overrides must be a JSON object, timings event/tick, hover_s in [0.5, 600]', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    print(' '.join(probe(overrides, hover_s, seeds, timings, latency_s)), json.dumps(overrides),
          f'wall={time.perf_counter() - t0:.0f}s', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
