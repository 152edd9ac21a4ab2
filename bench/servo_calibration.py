"""Glide-mode servo calibration study: can the sim's unmeasured transmission parameters be
chosen so that the paper's P + +-10 deg deadzone servo reproduces its "under 5 deg" result?

Prints measured figures only (asserts nothing, writes nothing, changes no default):

1. ``mechanism``: why the paper controller's coast after the command cut at the deadzone edge
   is inconsistent. The report's step sequence plus a 40-step random sequence (>= 15 deg steps,
   1.0 s holds), default plant, still air and the 6 m/s head wind (tilt 40 deg, 0.2 deg noise,
   500 Hz servo): per command cut, the flap speed at the cut, the error at the cut
   (sample-and-hold), the coast until the train sticks or the command resumes, and how many
   first passes leave the deadzone on the far side; the drive's numbers behind it (no-load flap
   speed at the edge command, electromechanical time constant, Coulomb friction against the
   wind's load on the crank); one sample-by-sample trace per condition.
2. ``candidates``: parameter sets for the transmission quantities the paper does not give
   (motor.rotor_inertia_kgm2, coulomb/static/viscous friction, ESC deadband) and the paper Kp.
   For each: the resistance that restores the full-throttle frequency (rig, 1 ms, the default
   R's frequency as target), the full-throttle frequency at the default R and mean lift per wing
   at the hover trim throttle 0.72 (rig, 0.5 ms, 4 + 5 cycles as aero_study) with the R used;
   paper controller on the report's 7 large steps x 2 wings (bench/report_control.py
   SERVO_STEPS, seed 0) still / wind: count within 5 deg and max; the same on a second
   sequence (test_dihedral's paper sequence, 13 large steps, seeds 1 and 2); the improved
   default servo's max error over all report steps, still and wind.
3. ``readings``: two readings of the paper's figures on the default plant and Kp: errors taken
   in dihedral angle Gamma = asin(-sin phi sin beta) (the paper commanded dihedral angles),
   and a BLHeli-style "brake on stop" ESC (windings shorted inside the deadzone) in both winds.

Run (about 6 min on one core)::

    cd /work/main && source scripts/setup.sh >/dev/null 2>&1
    PYTHONPATH=test:test/control:bench:$PYTHONPATH python bench/servo_calibration.py [--section S]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT / 'test', ROOT / 'test' / 'control', ROOT / 'bench'):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

import report_control as rc  # noqa: E402
from control import test_dihedral as tdih  # noqa: E402
from control.sim_harness import make_plant  # noqa: E402
from tiltwing_control.dihedral import DihedralServo, DihedralServoConfig, dihedral_for_flap_angle  # noqa: E402
from tiltwing_sim import study  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402

D = math.radians
WIND = 6.0
HOVER_U = 0.72                       # hover trim throttle (docs/flight_control.md)
TEST_STEPS = [0, 25, -15, 20, 50, 30, -20, -45, -25, 10, 40, 15, -5, 30]   # test_dihedral paper test


def _random_steps(n=40, seed=1):
    rng = np.random.default_rng(seed)
    steps = [0.0]
    while len(steps) < n:
        s = float(rng.integers(-45, 46))
        if abs(s - steps[-1]) >= 15:
            steps.append(s)
    return steps


# ----------------------------------------------------------------------------- runs
def glide_plant(wind, ov=None, seed=0):
    """tdih.glide_plant with parameter overrides (identical to it for ov=None, seed=0)."""
    o = {'joint_noise_rad': D(0.2), 'seed': seed}
    o.update(ov or {})
    plant = make_plant(o, crank_rad=(0.0, 0.0))
    n = int(round(tdih.WIND_RAMP_S / plant.dt_s))
    for i in range(n):
        plant.wind_mps = (-wind * (i + 1) / n, 0.0, 0.0)
        plant.step([0.0, 0.0], tdih.GLIDE_TILT)
    plant.wind_mps = (-wind, 0.0, 0.0)
    plant.run(int(round(0.2 / plant.dt_s)), [0.0, 0.0], tdih.GLIDE_TILT)
    return plant


def servo_errors(make_servo, wind, ov=None, steps=rc.SERVO_STEPS, hold=rc.SERVO_HOLD_S, seed=0, large=True):
    """Final errors (deg, (steps, 2)) as report_control._servo_run; large: only >= 15 deg steps."""
    plant = glide_plant(wind, ov, seed)
    log = tdih.run_steps(plant, [make_servo(), make_servo()], steps, hold)
    final, _ = tdih.settle_errors(log, steps, hold)
    return final[np.abs(np.diff(steps)) >= 15] if large else final


def paper(kp):
    return lambda: DihedralServo(DihedralServoConfig(variant='paper', paper_kp_per_rad=kp))


def improved():
    return DihedralServo(DihedralServoConfig())


def rig(ov, u, dt, settle=4, cycles=5):
    o = {'motor_model': 'dc', 'dt_s': dt}
    o.update(ov)
    return study.run_rig(SimParams.from_flat(o), u, 0.0, settle_cycles=settle, average_cycles=cycles)


def calibrate_r(ov, f_target):
    """Resistance giving the default R's full-throttle frequency (rig, 1 ms, 4 + 3 cycles)."""
    f = lambda R: rig(dict(ov, **{'motor.resistance_ohm': R}), 1.0, 1e-3, 4, 3).frequency_hz[0] - f_target  # noqa: E731
    return brentq(f, 0.3, 2.5, xtol=2e-4)


def traced_run(wind, steps, hold, ov=None, kp=2.0, every=2):
    """The paper servo like sim_harness.run_servo, recording the plant state every 1 ms step."""
    plant = glide_plant(wind, ov)
    servos = [DihedralServo(DihedralServoConfig(variant='paper', paper_kp_per_rad=kp)) for _ in range(2)]
    t0, fn = plant.time_s, tdih.steps_fn(steps, hold)
    cmd, rec = [0.0, 0.0], []
    for i in range(int(round(hold * len(steps) / plant.dt_s))):
        plant.step(cmd, tdih.GLIDE_TILT)
        t = plant.time_s - t0
        sp = fn(t)
        if (i + 1) % every == 0:
            out = plant.output(detail=False)
            cmd = [servos[k].update(plant.time_s, float(out.flap_measured_rad[k]), sp[k]).command for k in (0, 1)]
        h = plant._h
        rec.append([(t, math.degrees(plant._phi0[k] + h * math.sin(plant._psi[k])), math.degrees(sp[k]), cmd[k],
                     math.degrees(h * math.cos(plant._psi[k]) * plant._psid[k]), plant._stuck[k],
                     math.degrees(plant._th[k]), plant.crank_load(k)) for k in (0, 1)])
    return rec


def cut_stats(rec, wind):
    """One row per command cut (nonzero -> 0): v (deg/s), e at cut, coast, stopped, first pass of the hold?"""
    rows = []
    for w in (0, 1):
        t = np.array([r[w][0] for r in rec])
        phi = np.array([r[w][1] for r in rec])
        sp = np.array([r[w][2] for r in rec])
        nz = np.array([r[w][3] != 0.0 for r in rec])
        v = np.array([r[w][4] for r in rec])
        stuck = np.array([r[w][5] for r in rec])
        spc = np.r_[True, np.diff(sp) != 0]
        last_sp_change = np.maximum.accumulate(np.where(spc, np.arange(len(sp)), 0))
        seen = set()
        for j in np.where(np.diff(nz.astype(int)) == -1)[0] + 1:
            rest = np.arange(j, len(nz))
            ends = rest[stuck[rest] | nz[rest]]
            je = ends[0] if len(ends) else len(nz) - 1
            hold_id = last_sp_change[j]
            first = hold_id not in seen
            seen.add(hold_id)
            # with the wind: the wind's load drives -phi on both wings here (crank near 0, head wind)
            rows.append(dict(v=v[j], e=sp[j] - phi[j], coast=phi[je] - phi[j], stopped=bool(stuck[je] and not nz[je]),
                             first=first, downwind=(v[j] < 0) if wind > 0 else None, final=sp[je] - phi[je]))
    return rows


# ----------------------------------------------------------------------------- 1. mechanism
def mechanism():
    print('\n' + '=' * 78 + '\n1. Why the coast after the cut at the deadzone edge is inconsistent (default plant, Kp 2.0)\n' + '=' * 78)
    mp = SimParams().motor
    sp = SimParams()
    kt, N = mp.k_t, mp.gear_ratio
    u_edge = 2.0 * D(10.0)
    v_edge = mp.supply_voltage_v * (u_edge - mp.deadband) / (1 - mp.deadband)
    h = 0.5 * sp.mechanism.amplitude_rad
    w_noload_phi = v_edge / kt / N * h
    plant = make_plant({})
    m11 = mp.rotor_inertia_kgm2 * N * N + (plant._If0 + plant._ma_S2 * math.cos(sp.wing.pitch_limit_rad) ** 2
                                            + plant._Ip * math.sin(sp.wing.pitch_limit_rad) ** 2) * h * h
    tau_em = m11 * mp.resistance_ohm / (N * N * kt * kt)
    print(f'edge command Kp*10deg = {u_edge:.3f}: {v_edge:.2f} V, no-load flap speed {math.degrees(w_noload_phi):.0f} deg/s '
          f'(= {math.degrees(w_noload_phi) * 2e-3:.1f} deg per 2 ms servo sample)')
    print(f'inertia at the crank, mid-stroke, pitch on its stop: rotor {1e6 * mp.rotor_inertia_kgm2 * N * N:.2f} + wing '
          f'(incl. added mass) {1e6 * (m11 - mp.rotor_inertia_kgm2 * N * N):.2f} = {1e6 * m11:.2f} e-6 kg m^2; '
          f'electromechanical time constant M R / (N K_t)^2 = {1e3 * tau_em:.0f} ms (rotor alone {1e3 * mp.rotor_inertia_kgm2 * mp.resistance_ohm / kt ** 2:.0f} ms)')
    print(f'Coulomb friction at the crank N tau_c = {1e3 * N * mp.coulomb_friction_nm:.2f} mN m against the 6 m/s wind load on the '
          f'crank at tilt 40 deg, 11-13 mN m (report_control section 3): with the windings open, sliding friction '
          f'alone cannot stop a wing moving with the wind')
    steps_r = _random_steps()
    for wind in (0.0, WIND):
        rows = []
        for steps, hold in ((rc.SERVO_STEPS, rc.SERVO_HOLD_S), (steps_r, 1.0)):
            rec = traced_run(wind, steps, hold)
            rows += cut_stats(rec, wind)
            if steps is rc.SERVO_STEPS:
                trace_rec = rec
        v = np.array([r['v'] for r in rows])
        c = np.abs([r['coast'] for r in rows])
        e = np.abs([r['e'] for r in rows])
        st = np.array([r['stopped'] for r in rows])
        first = np.array([r['first'] for r in rows])
        print(f'\nwind {wind:.0f} m/s: {len(rows)} command cuts (report steps + 40 random >= 15 deg steps)')
        print(f'  |error| at the cut (edge 10 deg, 500 Hz sample-and-hold): mean {e.mean():.1f}, range {e.min():.1f}-{e.max():.1f} deg')
        print(f'  first pass of a step: flap speed at the cut {np.percentile(np.abs(v[first]), 10):.0f}-'
              f'{np.percentile(np.abs(v[first]), 90):.0f} deg/s (10-90 %); left the deadzone on the far side: '
              f'{np.sum(first & ~st)}/{np.sum(first)}')
        print(f'  later passes (returns from beyond the far edge): speed at the cut {np.percentile(np.abs(v[~first]), 10):.0f}-'
              f'{np.percentile(np.abs(v[~first]), 90):.0f} deg/s; left again: {np.sum(~first & ~st)}/{np.sum(~first)}')
        groups = [('all', np.ones(len(v), bool))] if wind == 0 else \
            [('with the wind', v < 0), ('into the wind', v > 0)]
        for name, g in groups:
            print(f'  {name}: coast (deg) by speed at the cut (stopped inside / n), coast / v^2:')
            for lo, hi in ((0, 500), (500, 1000), (1000, 1500), (1500, 2000), (2000, 3000), (3000, 8000)):
                s = g & (np.abs(v) >= lo) & (np.abs(v) < hi)
                if s.sum():
                    k = s & st
                    ratio = f'{1e6 * np.mean(c[k] / v[k] ** 2):5.2f}e-6' if k.sum() else '      -'
                    print(f'    {lo:4d}-{hi:4d} deg/s: coast mean {c[s].mean():5.1f} sd {c[s].std():4.1f} '
                          f'[{c[s].min():4.1f}, {c[s].max():4.1f}]  stopped {k.sum():2d}/{s.sum():<3d} {ratio}')
        fin = np.array([r['final'] for r in rows])[st]
        print(f'  where the wing stopped (setpoint - phi), all stops: mean {fin.mean():+.1f} sd {fin.std():.1f} deg, '
              f'|e|<=5: {np.mean(np.abs(fin) <= 5) * 100:.0f} % (uniform on +-10 deg: 50 %)')
        # one trace: report step 7 (45 -> 15 deg) still; report step 1 (0 -> 15) in the wind; left wing
        k = 7 if wind == 0 else 1
        print(f'  trace, report step {k} ({rc.SERVO_STEPS[k - 1]} -> {rc.SERVO_STEPS[k]} deg), left wing, every 2 ms: '
              't ms, phi, cmd, phidot deg/s, stuck, pitch deg, wing load on crank mN m')
        t_k = k * rc.SERVO_HOLD_S
        pts = [r[0] for r in trace_rec if t_k - 0.002 <= r[0][0] <= t_k + 0.07][::2]
        print('   ' + '\n   '.join(' | '.join(f'{1e3 * (p[0] - t_k):3.0f} {p[1]:6.2f} {p[3]:+.2f} {p[4]:6.0f} {int(p[5])} '
                                              f'{p[6]:+4.0f} {1e3 * p[7]["wing"]:+5.1f}' for p in pts[i:i + 4])
                                   for i in range(0, len(pts), 4)))


# ----------------------------------------------------------------------------- 2. candidates
# (label, overrides, paper Kp, recalibrate R?)  -- the search behind them: docstring of the report
CANDIDATES = [
    ('default', {}, 2.0, False),
    ('default, Kp 4', {}, 4.0, False),
    ('J 1e-8', {'motor.rotor_inertia_kgm2': 1e-8}, 2.0, False),
    ('J 5e-8', {'motor.rotor_inertia_kgm2': 5e-8}, 2.0, False),
    ('deadband 0.15', {'motor.deadband': 0.15}, 2.0, False),
    ('tau_c 0.5e-3', {'motor.coulomb_friction_nm': 0.5e-3}, 2.0, True),
    ('visc 3e-7', {'motor.viscous_friction_nms': 3e-7}, 2.0, True),
    ('search A', {'motor.rotor_inertia_kgm2': 1.6e-8, 'motor.coulomb_friction_nm': 0.6e-3,
                  'motor.static_friction_nm': 1.12e-3, 'motor.viscous_friction_nms': 2.4e-7, 'motor.deadband': 0.10},
     4.15, True),
    ('search B', {'motor.rotor_inertia_kgm2': 3.1e-8, 'motor.coulomb_friction_nm': 0.547e-3,
                  'motor.static_friction_nm': 1.09e-3, 'motor.viscous_friction_nms': 1.37e-7, 'motor.deadband': 0.074},
     1.98, True),
    ('search C', {'motor.rotor_inertia_kgm2': 1.56e-8, 'motor.coulomb_friction_nm': 0.399e-3,
                  'motor.static_friction_nm': 0.448e-3, 'motor.viscous_friction_nms': 0.77e-7, 'motor.deadband': 0.089},
     4.0, True),
]


def candidates(extra=()):
    print('\n' + '=' * 78 + '\n2. Candidate transmission parameters (paper controller; improved default servo)\n' + '=' * 78)
    f_ref = rig({}, 1.0, 1e-3, 4, 3).frequency_hz[0]
    lift0 = rig({}, HOVER_U, 5e-4).force(0)[2]
    print(f'flapping reference (default R 1.05 ohm): {rig({}, 1.0, 5e-4).frequency_hz[0]:.3f} Hz at 100 %, '
          f'lift {lift0:.4f} N per wing at {HOVER_U} (hover trim)')
    print('columns: R used (* = re-calibrated for the default full-throttle frequency), Hz at 100 % with the default R, '
          'hover lift change with the R used; paper: report steps (7 x 2 wings, seed 0) still / wind <=5 deg and max; '
          'second sequence (13 x 2 x seeds 1, 2) still / wind; improved: max |error| all report steps still / wind')
    print(f'{"candidate":14s} {"J e-8":>5} {"tc e-3":>6} {"ts e-3":>6} {"b e-7":>5} {"db":>5} {"Kp":>5} {"R":>7} {"Hz":>6} {"lift":>6} | '
          f'{"still":>5} {"max":>5} {"wind":>5} {"max":>5} | {"seq2 still":>10} {"wind":>6} | {"impr s":>6} {"w":>5}')
    base = SimParams().motor
    for label, ov, kp, recal in list(CANDIDATES) + list(extra):
        g = lambda k, d: ov.get('motor.' + k, getattr(base, k))  # noqa: E731
        R = calibrate_r(ov, f_ref) if recal else base.resistance_ohm
        ovr = dict(ov, **{'motor.resistance_ohm': R})
        hz = rig(ov, 1.0, 5e-4).frequency_hz[0]
        lift = rig(ovr, HOVER_U, 5e-4).force(0)[2]
        ep = [np.abs(servo_errors(paper(kp), w, ovr)) for w in (0.0, WIND)]
        e2 = [np.abs(np.concatenate([servo_errors(paper(kp), w, ovr, TEST_STEPS, seed=s).ravel() for s in (1, 2)]))
              for w in (0.0, WIND)]
        ei = [np.max(np.abs(servo_errors(improved, w, ovr, large=False))) for w in (0.0, WIND)]
        print(f'{label:14s} {1e8 * g("rotor_inertia_kgm2", 0):5.2f} {1e3 * g("coulomb_friction_nm", 0):6.3f} '
              f'{1e3 * g("static_friction_nm", 0):6.3f} {1e7 * g("viscous_friction_nms", 0):5.2f} {g("deadband", 0):5.3f} '
              f'{kp:5.2f} {R:6.3f}{"*" if recal else " "} {hz:6.2f} {100 * (lift / lift0 - 1):+5.1f}% | '
              f'{np.sum(ep[0] <= 5):2d}/14 {ep[0].max():5.1f} {np.sum(ep[1] <= 5):2d}/14 {ep[1].max():5.1f} | '
              f'{np.sum(e2[0] <= 5):4d}/{e2[0].size:<5d} {np.sum(e2[1] <= 5):2d}/{e2[1].size:<3d} | {ei[0]:6.2f} {ei[1]:5.2f}',
              flush=True)


# ----------------------------------------------------------------------------- 3. readings
def readings():
    print('\n' + '=' * 78 + '\n3. Readings of the paper\'s deadzone / accuracy (default plant, Kp 2.0, report steps)\n' + '=' * 78)
    steps = np.array(rc.SERVO_STEPS, float)
    large = np.abs(np.diff(steps)) >= 15
    beta = tdih.GLIDE_TILT[0]
    for wind in (0.0, WIND):
        fin = servo_errors(paper(2.0), wind, large=False)
        sp = np.column_stack([steps[1:], -steps[1:]])
        phi = sp - fin
        gam = np.vectorize(lambda a, b: math.degrees(dihedral_for_flap_angle(D(a), beta) - dihedral_for_flap_angle(D(b), beta)))(sp, phi)
        e_phi, e_g = np.abs(fin[large]), np.abs(gam[large])
        print(f'wind {wind:.0f}: large steps within 5 deg: in phi {np.sum(e_phi <= 5)}/14 (max {e_phi.max():.1f}), '
              f'in dihedral Gamma at tilt 40 deg {np.sum(e_g <= 5)}/14 (max {e_g.max():.1f})')
        e_b = np.abs(servo_errors(lambda: rc._PaperEscVariant(2.0, brake=True), wind)).ravel()
        print(f'        ESC "brake on stop" inside the deadzone (windings shorted): {np.sum(e_b <= 5)}/14 (max {e_b.max():.1f})')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--section', choices=('mechanism', 'candidates', 'readings', 'all'), default='all')
    a = ap.parse_args(argv)
    if a.section in ('mechanism', 'all'):
        mechanism()
    if a.section in ('candidates', 'all'):
        candidates()
    if a.section in ('readings', 'all'):
        readings()


if __name__ == '__main__':
    main()
