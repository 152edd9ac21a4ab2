"""Ground contact and take-off of the free body, printed (docs/sim_model.md, "Ground").

    PYTHONPATH=src/tiltwing_sim python -m tiltwing_sim.ground_study [--throttle 0.85]

No attitude control anywhere: this is what the plant does on its own.  Prints
(a) resting with the motors off, (b) a level drop onto the gear, (c) a spin-up ramp
on the landing gear alone, (d) a step spin-up in the launch cradle: release, the
attitude after it, and (e) the landing back with the motors cut.
"""
import argparse
import math

import numpy as np

from .params import SimParams
from .plant import Plant

BASE = {'plant_mode': 'free', 'body.ground_enabled': True}


def _tilt_deg(q_xyzw):
    """Angle between base_link z and the vertical, deg."""
    x, y = q_xyzw[0], q_xyzw[1]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def _pitch_deg(q_xyzw):
    x, y, z, w = q_xyzw
    return math.degrees(math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))))


def rest(seconds=2.0):
    plant = Plant(SimParams.from_flat(BASE))
    o0 = plant.output(detail=False)
    plant.run(int(seconds / plant.dt_s), (0.0, 0.0), (0.0, 0.0))
    o = plant.output(detail=False)
    return {'drift_m': float(np.linalg.norm(o.position_m - o0.position_m)), 'tilt_deg': _tilt_deg(o.orientation_xyzw),
            'sag_mm': 1e3 * (plant.params.body.gear_height_m - o.position_m[2])}


def drop(height_m=0.05, seconds=1.5):
    plant = Plant(SimParams.from_flat(BASE))
    z_rest = plant.output(detail=False).position_m[2]
    plant.reset(position_m=(0.0, 0.0, z_rest + height_m))
    peak = 0.0
    for _ in range(int(seconds / plant.dt_s)):
        plant.step((0.0, 0.0), (0.0, 0.0))
        peak = max(peak, plant.ground_contact_world[0][2])
    o = plant.output(detail=False)
    return {'peak_normal_force_n': peak, 'speed_mps': float(np.linalg.norm(o.velocity_world_mps)),
            'tilt_deg': _tilt_deg(o.orientation_xyzw), 'slide_mm': 1e3 * float(np.linalg.norm(o.position_m[:2])),
            'feet': plant.ground_contact_points}


def gear_ramp(throttle, ramp_s=1.0, seconds=1.5):
    """Ramp to `throttle` on the gear alone: first throttle with a foot off the ground, largest tilt."""
    plant = Plant(SimParams.from_flat(BASE))
    dt = plant.dt_s
    first_rock, max_tilt = None, 0.0
    for i in range(int(seconds / dt)):
        u = throttle * min(1.0, (i + 1) * dt / ramp_s)
        plant.step((u, u), (0.0, 0.0))
        if first_rock is None and 0 < plant.ground_contact_points < 4:
            first_rock = u
        max_tilt = max(max_tilt, _tilt_deg(plant.output(detail=False).orientation_xyzw))
    return {'first_foot_off_at_throttle': first_rock, 'max_tilt_deg': max_tilt}


def cradle_take_off(throttle, hop_s=0.03, fall_s=1.5):
    plant = Plant(SimParams.from_flat({**BASE, 'body.launch_cradle': True}))
    dt = plant.dt_s
    while plant.cradle_release_s is None and plant.time_s < 2.0:
        plant.step((throttle, throttle), (0.0, 0.0))
    out = {'release_s': plant.cradle_release_s}
    if plant.cradle_release_s is None:
        return out
    z0 = plant.output(detail=False).position_m[2]
    pitch, wins = [], {}
    for i in range(int(0.1 / dt)):
        plant.step((throttle, throttle), (0.0, 0.0))
        o = plant.output(detail=False)
        pitch.append(_pitch_deg(o.orientation_xyzw))
        if i + 1 == int(0.05 / dt):
            out['rise_50ms_mm'] = 1e3 * (o.position_m[2] - z0)
    p = np.array(pitch)
    n = len(p) // 2
    wins = {'pitch_0_50ms_mean_deg': float(p[:n].mean()), 'pitch_0_50ms_range_deg': (float(p[:n].min()), float(p[:n].max())),
            'pitch_50_100ms_mean_deg': float(p[n:].mean())}
    out.update(wins)
    # landing: a fresh take-off, motors cut hop_s after the release
    plant = Plant(SimParams.from_flat({**BASE, 'body.launch_cradle': True}))
    while plant.cradle_release_s is None:
        plant.step((throttle, throttle), (0.0, 0.0))
    plant.run(int(hop_s / dt), (throttle, throttle), (0.0, 0.0))
    plant.run(int(fall_s / dt), (0.0, 0.0), (0.0, 0.0))
    o = plant.output(detail=False)
    out.update({'landed_speed_mps': float(np.linalg.norm(o.velocity_world_mps)),
                'landed_tilt_deg': _tilt_deg(o.orientation_xyzw), 'landed_contact_points': plant.ground_contact_points})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--throttle', type=float, default=0.85, help='spin-up throttle (default 0.85)')
    a = ap.parse_args(argv)
    if not 0.0 <= a.throttle <= 1.0:
        raise SystemExit(f'ground_study: --throttle = {a.throttle:g} is out of range; allowed [0, 1]')
    r = rest()
    print(f'(a) resting 2 s, motors off: drift {r["drift_m"]:.1e} m, tilt {r["tilt_deg"]:.1e} deg, sag {r["sag_mm"]:.3f} mm')
    d = drop()
    print(f'(b) level drop from 50 mm, motors off: peak normal force {d["peak_normal_force_n"]:.2f} N, after 1.5 s speed '
          f'{d["speed_mps"]:.1e} m/s, tilt {d["tilt_deg"]:.2f} deg, slid {d["slide_mm"]:.2f} mm, on {d["feet"]} feet')
    g = gear_ramp(a.throttle)
    rock = g['first_foot_off_at_throttle']
    print(f'(c) 1 s ramp to {a.throttle:g} on the gear alone: '
          + ('all feet stay down' if rock is None else f'first foot off the ground at throttle {rock:.2f}')
          + f', largest tilt {g["max_tilt_deg"]:.0f} deg within 1.5 s')
    c = cradle_take_off(a.throttle)
    if c['release_s'] is None:
        print(f'(d) launch cradle, step to {a.throttle:g}: not released within 2 s (mean lift below the weight)')
        return 0
    print(f'(d) launch cradle, step to {a.throttle:g}: released at {c["release_s"]:.3f} s (a front reversal), level; '
          f'risen {c["rise_50ms_mm"]:.1f} mm after 50 ms; pitch over 0-50 ms mean {c["pitch_0_50ms_mean_deg"]:.1f} deg '
          f'(range {c["pitch_0_50ms_range_deg"][0]:.1f}..{c["pitch_0_50ms_range_deg"][1]:.1f}), '
          f'50-100 ms mean {c["pitch_50_100ms_mean_deg"]:.1f} deg (open loop)')
    print(f'(e) motors cut 30 ms after the release: after 1.5 s speed {c["landed_speed_mps"]:.1e} m/s, '
          f'tilt {c["landed_tilt_deg"]:.0f} deg, {c["landed_contact_points"]} contact points')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
