#!/usr/bin/env python3
"""Free-flight hover report: the 30 s acceptance flight and the measured reasons it fails.

    source scripts/setup.sh && python bench/report_hover.py [--hover-s 30] [--quick] [--json out.json]

Pure Python (no ROS): tiltwing_sim's Plant in 'free' mode, the mode manager's mixer and mode
machine, the wing_sync PLL and the flight controller at the graph's rates
(test/flight/hover_harness.py). Prints

1. the acceptance flight (issue 5): take-off from the plant's launch cradle 1 m up, then
   hover (seeds ``--seeds``, and one start tilted in the cradle); max cycle-averaged attitude
   and altitude errors over ``--hover-s`` seconds after take-off (or up to the moment the
   cycle-averaged tilt passes 60 deg and the run is stopped);
1b. the manoeuvres (issue 5): a 90 deg yaw turn and a 0.5 m/s forward dash of 2 s from
   hover, per seed (``--no-manoeuvres`` skips them);
2. the measured figures of the plant and the actuation behind the result (docs/flight_control.md,
   "Why hover fails"): trim, thrust-to-weight, intra-cycle swing, the sideslip ("keel")
   moment derivatives and the divergence they imply, the open-loop roll divergence, the roll
   effectiveness of differential throttle and its reversal, the PLL's cancellation of it, the
   start-up kick, the mixer's IDLE->HOVER blend and the ground model.

Deterministic (seeded). About 90 s of wall time per 30 s flight on this 2-core machine
(--quick: the level flights only). The identification behind the design: bench/identify_free_flight.py.
"""
import argparse
import json
import math
import os
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
sys.path.insert(0, os.path.join(ROOT, 'test'))

import numpy as np  # noqa: E402

from flight.hover_harness import (DIVERGED_DEG, SETTLE_S, fitted_unit_model,  # noqa: E402
                                  fly_dash, fly_hover, fly_yaw_turn)
from tiltwing_control.attitude import (AttitudeAverage, CycleAverage, quat_from_euler,  # noqa: E402
                                       quat_to_euler, quat_to_matrix)
from tiltwing_control.mixers import HOVER, IDLE, Geometry, Mixer, MixerConfig, body_wrench  # noqa: E402
from tiltwing_control.pll import PhaseEstimator, SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402
from tiltwing_sim.plant import Plant  # noqa: E402

G0 = 9.80665
DT = 5e-4
FRONT = (math.pi / 2, math.pi / 2)      # wings parked at the front stroke reversal


def plant(**flat):
    p = Plant(SimParams.from_flat({'plant_mode': 'free', 'dt_s': DT, **flat}))
    return p


def averaged_run(p, seconds, cmd, every_s=0.1, tilt=(0.0, 0.0), on_step=None):
    """Step with cmd(t) -> (motor, tilt); one-period means of attitude and rate every every_s."""
    att, rate, vel = AttitudeAverage(0.1, 0.5), CycleAverage(3, 0.1, 0.5), CycleAverage(3, 0.1, 0.5)
    hist = []
    rows = []
    n_every = int(round(every_s / p.dt_s))
    for i in range(int(round(seconds / p.dt_s))):
        m, tl = cmd(p.time_s)
        p.step(m, tl)
        t = p.time_s
        o = p.output(detail=False)
        crank = float(np.mean(p.crank_rad))
        hist.append((t, crank))
        while len(hist) > 2 and hist[1][1] <= crank - 2 * math.pi:
            hist.pop(0)
        win = (t - hist[0][0]) if hist[0][1] <= crank - 2 * math.pi else 0.1
        for f in (att, rate, vel):
            f.window_s = min(max(win, 0.02), 0.5)
        att.add(t, o.orientation_xyzw)
        rate.add(t, o.angular_velocity_body_rad_s)
        vel.add(t, o.velocity_world_mps)
        if on_step is not None:
            on_step(p, o)
        if (i + 1) % n_every == 0:
            rows.append((t, np.degrees(quat_to_euler(att.value())), rate.value(), vel.value()))
    return rows


# ----------------------------------------------------------------------------- 1. the flight
#: graph timing of the flights: 'event' = today's graph (mode_manager mixes each wrench on
#: arrival, wing_sync commands on every wing sample), for which the gains are tuned; 'tick' =
#: the graph before that (mixing on the 100 Hz tick, one tick of latency; wing_sync at 250 Hz)
TIMING = {'event': {}, 'tick': {'mix_on_arrival': False, 'sync_rate_hz': 250.0}}


def acceptance_flight(hover_s, initial_rpy_rad, seed=1, timing='event'):
    t0 = time.perf_counter()
    sim, rep = fly_hover(hover_s, seed=seed, initial_rpy_rad=initial_rpy_rad, **TIMING[timing])
    wall = time.perf_counter() - t0
    a = sim.log.arrays()
    e = np.degrees(np.array([quat_to_euler(q) for q in a['q_true_avg']]))

    def first(th, col):
        i = np.flatnonzero(np.abs(e[:, col]) > th)
        return round(float(a['t'][i[0]]), 3) if i.size else None
    late = a['t'] > 0.3
    win = (a['t'] >= rep.window_s[0]) & (a['t'] <= rep.window_s[1])
    tilt = np.degrees(np.array([math.acos(min(1.0, abs(float(quat_to_matrix(q)[2, 2])))) for q in a['q_true_avg'][win]])) \
        if np.any(win) and rep.window_s[1] > rep.window_s[0] else np.array([np.nan])
    return {
        'seed': seed, 'graph timing': timing,
        'initial roll, pitch, deg': tuple(round(math.degrees(x), 1) for x in initial_rpy_rad[:2]),
        'cradle released at s': sim.plant.cradle_release_s,
        'simulated s (stopped at divergence)': round(sim.t, 3), 'wall s': round(wall, 1),
        'take-off s (HOVER reported)': rep.takeoff_s,
        'hover completed without divergence': rep.completed,
        'max |cycle-averaged pitch| (take-off kick), deg': round(float(np.abs(e[:, 1]).max()), 1),
        'cycle-averaged |roll| > 10 deg first at s': first(10.0, 0),
        f'cycle-averaged tilt > {DIVERGED_DEG:.0f} deg at s': None if rep.completed else round(sim.t, 3),
        'evaluated window s': rep.window_s if rep.window_s[1] > rep.window_s[0] else 'none (diverged before it)',
        'max attitude error in the window, deg': rep.max_attitude_error_deg if rep.window_s[1] > rep.window_s[0] else None,
        'max tilt error in the window, deg': rep.max_tilt_error_deg if rep.window_s[1] > rep.window_s[0] else None,
        'max yaw error in the window, deg': rep.max_yaw_error_deg if rep.window_s[1] > rep.window_s[0] else None,
        'tilt (cycle-averaged) in the window, median / 90th percentile, deg':
            (round(float(np.median(tilt)), 1), round(float(np.percentile(tilt, 90)), 1)),
        'max altitude error in the window, m': rep.max_altitude_error_m if rep.window_s[1] > rep.window_s[0] else None,
        'PLL locked fraction of the window': rep.locked_fraction,
        'intra-cycle pitch swing p-p (median), deg': round(float(np.degrees(np.median(a['pitch_swing'][late]))), 1)
        if np.any(late) else None,
        'mean motor command after 0.3 s': round(float(a['motor'][late].mean()), 3) if np.any(late) else None,
    }


def manoeuvres(seed=1, timing='event'):
    """1b: the yaw turn and the forward dash from hover (test/flight/test_hover_manoeuvres.py)."""
    out = {}
    for name, fly in (('yaw turn 90 deg', lambda: fly_yaw_turn(math.radians(90.0), seed=seed, **TIMING[timing])),
                      ('forward dash 0.5 m/s for 2 s', lambda: fly_dash(0.5, 2.0, seed=seed, **TIMING[timing]))):
        t0 = time.perf_counter()
        _, r = fly()
        out[name] = {'completed without divergence': r.completed,
                     'max cycle-averaged tilt from the command on, deg': round(r.max_tilt_deg, 2),
                     'max altitude error from the command on, m': round(r.max_altitude_error_m, 4),
                     'heading change, deg': round(r.heading_change_deg, 1),
                     'heading error at the end, deg': round(r.final_heading_error_deg, 1),
                     'displacement along / across the heading, m': (round(r.forward_m, 3), round(r.lateral_m, 3)),
                     'last 2 s: max tilt error, deg': round(r.final_max_tilt_error_deg, 2),
                     'last 0.5 s: horizontal speed, m/s': round(r.final_speed_mps, 3),
                     'wall s': round(time.perf_counter() - t0, 1)}
    return out


# ----------------------------------------------------------------------------- 2. figures
def trim_and_thrust():
    unit = fitted_unit_model(DT)
    weight = 0.030 * G0
    u_h = unit.throttle_for_thrust(weight / 2)
    return {'rig-fitted thrust per unit T(u), N': 'T = ' + ' + '.join(f'{c:.4f} u^{k}' for k, c in enumerate(unit.thrust_coeffs_n) if c),
            'thrust at full throttle (2 units), N': 2 * unit.thrust_n(1.0),
            'weight, N': weight, 'thrust-to-weight': 2 * unit.thrust_n(1.0) / weight,
            'hover trim throttle (model)': u_h,
            'd thrust / d throttle at trim, per unit, N': (unit.thrust_n(u_h + 1e-4) - unit.thrust_n(u_h - 1e-4)) / 2e-4,
            'paper-calibrated mixer model (config/control.yaml) at trim, N/unit': 0.207}


def intra_cycle_swing():
    p = plant(gravity=False)
    p.reset(crank_rad=FRONT)
    pitch = []
    averaged_run(p, 1.0, lambda t: ((0.72, 0.72), (0, 0)),
                 on_step=lambda pl, o: pitch.append(quat_to_euler(o.orientation_xyzw)[1]))
    pitch = np.degrees(np.array(pitch[-int(0.3 / DT):]))
    return {'intra-cycle pitch swing p-p at hover throttle (zero g), deg': float(np.ptp(pitch))}


def keel_derivatives(u=0.72, wind=0.5):
    g = Geometry()

    def mean(w):
        p = Plant(SimParams.from_flat({'plant_mode': 'rig', 'dt_s': DT}))
        p.reset(crank_rad=FRONT)
        p.wind_mps = w
        for _ in range(int(1.0 / DT)):
            p.step((u, u), (0, 0))
        c0 = p.crank_rad[0]
        acc = []
        while p.crank_rad[0] - c0 < 6 * 2 * math.pi:
            p.step((u, u), (0, 0))
            x = p.unit_wrench()
            acc.append(body_wrench(g, x[0, :3], x[0, 3:], x[1, :3], x[1, 3:]))
        return np.mean(acc, axis=0)
    base = mean((0, 0, 0))
    ly = (mean((0, wind, 0)) - mean((0, -wind, 0)))[3] / (2 * wind)
    mx = (mean((wind, 0, 0)) - mean((-wind, 0, 0)))[4] / (2 * wind)
    ixx, iyy = SimParams().body.inertia_kgm2[:2]
    # body tilted -> thrust tilted -> it accelerates, the air comes from ahead of the motion;
    # a moment that tilts further with that airflow closes a third-order loop s^3 = k g / I
    return {'mean lift at u=0.72 (rig), N': base[2],
            'roll moment per lateral air speed L_v (rig, air toward +y), mN m/(m/s)': ly * 1e3,
            'pitch moment per fore-aft air speed M_u (rig, air toward +x), mN m/(m/s)': mx * 1e3,
            'implied roll divergence (|L_v| g / Ixx)^(1/3), 1/s': (abs(ly) * G0 / ixx) ** (1 / 3),
            'implied pitch divergence (|M_u| g / Iyy)^(1/3), 1/s': (abs(mx) * G0 / iyy) ** (1 / 3)}


def open_loop_roll(gravity):
    p = plant(gravity=gravity, motor_model='ideal')
    p.reset(crank_rad=FRONT, orientation_xyzw=tuple(quat_from_euler(math.radians(5), 0, 0)))
    rows = averaged_run(p, 0.5, lambda t: ((0.75, 0.75), (0, 0)))
    rolls = [float(r[1][0]) for r in rows]
    growth = math.log(abs(rolls[-1]) / abs(rolls[1])) / (rows[-1][0] - rows[1][0]) if gravity else 0.0
    return rolls, growth


def differential_throttle_roll(du=0.05):
    p = plant(gravity=False)
    p.reset(crank_rad=FRONT)
    rows = averaged_run(p, 1.0, lambda t: ((0.8 + (du if t > 0.5 else 0), 0.8 - (du if t > 0.5 else 0)), (0, 0)),
                        every_s=0.05)
    rates = [(round(t - 0.5, 2), float(w[0])) for t, _, w, _ in rows if t > 0.5]
    peak_t = max(rates, key=lambda x: x[1])[0]
    reverse = next((t for t, w in rates if t > peak_t and w < 0), None)
    alpha0 = rates[1][1] / rates[1][0]
    unit = fitted_unit_model(DT)
    model = 2 * du * (unit.thrust_n(0.8 + 1e-4) - unit.thrust_n(0.8 - 1e-4)) / 2e-4 * (0.020 + unit.lift_centre_m)
    return {'differential +-du': du,
            'cycle-averaged roll rate after the step [s, rad/s]': rates[:8],
            'initial roll moment, mN m': alpha0 * SimParams().body.inertia_kgm2[0] * 1e3,
            'mixer model (rig-fitted) predicts, mN m': model * 1e3,
            'roll rate peaks at s': peak_t, 'roll rate reverses sign at s': reverse}


def pll_cancellation(du=0.01):
    p = plant(gravity=False)
    p.reset(crank_rad=FRONT)
    est = [PhaseEstimator(), PhaseEstimator()]
    sync = WingSynchroniser(SyncConfig())
    cmd = [0.8, 0.8]
    out = {}
    for i in range(int(1.5 / DT)):
        p.step(cmd, (0, 0))
        if (i + 1) % 4:
            continue
        t = p.time_s
        o = p.output(detail=False)
        for k in (0, 1):
            est[k].update(t, float(o.flap_rad[k]))
        d = du if t > 1.0 else 0.0
        st = sync.update(t, est[0].estimate(t), est[1].estimate(t), [0.8 + d, 0.8 - d], enabled=True)
        cmd = list(st.motor)
        for mark in (1.0, 1.1, 1.2, 1.3, 1.5):
            if abs(t - mark) < 1e-9 or (mark not in out and t >= mark):
                out[mark] = 0.5 * (cmd[0] - cmd[1])
    return {'demanded differential (u_L - u_R)/2': du, 'locked before the step': bool(sync.locked),
            'differential reaching the motors at t - t_step [s]: value': {round(k - 1.0, 2): round(v, 4) for k, v in out.items()}}


def start_kick():
    res = {}
    for name, crank in (('mid-stroke (crank 0, plant default)', (0.0, 0.0)), ('front reversal', FRONT)):
        p = plant(gravity=False)
        p.reset(crank_rad=crank)
        rows = averaged_run(p, 1.0, lambda t: ((0.75, 0.75), (0, 0)))
        res[f'cycle-mean pitch after a step spin-up from {name} (zero g), deg'] = float(np.mean([r[1][1] for r in rows[-4:]]))
    for spin in (0.2, 1.0):
        p = plant()
        p.reset(crank_rad=FRONT)
        rows = averaged_run(p, spin + 0.2, lambda t, s=spin: ((0.75 * min(1, t / s),) * 2, (0, 0)))
        res[f'cycle-mean pitch {spin + 0.2:.1f} s into a {spin} s ramp, falling (gravity), deg'] = float(rows[-1][1][1])
        res[f'... sink speed then, m/s ({spin} s ramp)'] = float(rows[-1][3][2])
    return res


def mixer_blend():
    m = Mixer(MixerConfig(unit=fitted_unit_model(DT)))
    out = {}
    for s in (0.05, 0.1, 0.3, 0.6, 1.0):
        m.reset([0, 0, 0, 0])
        a = m.allocate([0.3, -0.05e-3, 0.04e-3, 0.0], None, IDLE, HOVER, s)
        out[s] = tuple(round(x * 1e3, 3) for x in a.achieved[1:])
    return {'demand roll/pitch/yaw, mN m': (-0.05, 0.04, 0.0),
            'achieved during the IDLE->HOVER blend, sigma: (roll, pitch, yaw) mN m': out}


def ground_walk():
    p = plant(**{'body.ground_enabled': True})
    p.reset(crank_rad=FRONT)
    pitches = []

    def rec(pl, o):
        if o.position_m[2] <= 0.0:
            pitches.append(abs(quat_to_euler(o.orientation_xyzw)[1]))
    averaged_run(p, 1.2, lambda t: ((0.85 * min(1, t / 1.0),) * 2, (0, 0)), on_step=rec)
    return {'ground start (ramp to 0.85 over 1 s): largest |pitch| while resting, deg': math.degrees(max(pitches))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--hover-s', type=float, default=30.0, help='hover duration after take-off (+2 s settling)')
    ap.add_argument('--quick', action='store_true', help='the flight only')
    ap.add_argument('--json', help='also write the figures to this file')
    ap.add_argument('--seeds', default='1,2,3', help='comma-separated sensor-noise seeds of the level flights')
    ap.add_argument('--timing', choices=sorted(TIMING), default='event',
                    help="graph timing of the flights: 'event' (today's event-driven mixing and sync: the timing "
                         "the gains are tuned for) or 'tick' (mixing on the 100 Hz tick, sync at 250 Hz)")
    ap.add_argument('--no-manoeuvres', action='store_true', help='skip the yaw turn and the forward dash (1b)')
    a = ap.parse_args(argv)
    try:
        seeds = [int(x) for x in a.seeds.split(',') if x.strip()]
    except ValueError:
        ap.error(f'--seeds = {a.seeds!r}: comma-separated integers expected')
    if not seeds or not 0.5 <= a.hover_s <= 600.0:
        ap.error('--seeds must name at least one seed and --hover-s be in [0.5, 600]')
    report = {}
    print(f'== 1. acceptance flight: {a.hover_s:g} s of hover after take-off (+{SETTLE_S:g} s settling), '
          'tolerances +-5 deg, +-5 cm')
    print('   (take-off from the launch cradle 1 m up; wing_sync split-cycle at 90 deg; config/control_attitude.yaml)')
    flights = [(f'level, seed {s}', (0.0, 0.0, 0.0), s) for s in seeds]
    if not a.quick:
        flights.append(('(2, -2) deg in the cradle, seed 1', (math.radians(2.0), math.radians(-2.0), 0.0), 1))
    for name, rpy, seed in flights:
        report[f'flight, {name}'] = acceptance_flight(a.hover_s, rpy, seed, a.timing)
        print(f'   -- {name}')
        for k, v in report[f'flight, {name}'].items():
            print(f'   {k:<50} {v}')
    if not a.no_manoeuvres:
        print(f'== 1b. manoeuvres from hover ({a.timing} timing)')
        for seed in seeds:
            res = manoeuvres(seed, a.timing)
            report[f'manoeuvres, seed {seed}'] = res
            for name, figs in res.items():
                print(f'   -- {name}, seed {seed}')
                for k, v in figs.items():
                    print(f'   {k:<50} {v}')
    if not a.quick:
        sections = [('2. trim and thrust', trim_and_thrust), ('3. intra-cycle swing', intra_cycle_swing),
                    ('4. sideslip ("keel") moments, rig', keel_derivatives)]
        for title, fn in sections:
            print(f'== {title}')
            report[title] = fn()
            for k, v in report[title].items():
                print(f'   {k:<72} {v}')
        print('== 5. open-loop roll from 5 deg (ideal drive: phases stay locked), cycle means every 0.1 s')
        r_g, growth = open_loop_roll(True)
        r_0, _ = open_loop_roll(False)
        report['open-loop roll'] = {'with gravity, deg': r_g, 'growth rate, 1/s': growth, 'zero g, deg': r_0}
        print(f'   with gravity: {np.round(r_g, 1).tolist()} deg  -> growth {growth:.1f} 1/s')
        print(f'   zero g:       {np.round(r_0, 1).tolist()} deg  (neutral)')
        for title, fn in (('6. roll by differential throttle (zero g, no PLL)', differential_throttle_roll),
                          ('7. the PLL (config/control.yaml) against a differential demand', pll_cancellation),
                          ('8. start-up kick', start_kick), ('9. mixer IDLE->HOVER blend', mixer_blend),
                          ('10. ground model', ground_walk)):
            print(f'== {title}')
            report[title] = fn()
            for k, v in report[title].items():
                print(f'   {k:<72} {v}')
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(report, f, indent=1, default=str)
    return 0


if __name__ == '__main__':
    sys.exit(main())
