#!/usr/bin/env python3
"""Validation figures of the control stack on the simulated rig (docs/control.md, "Validation figures").

    cd /work/main && source scripts/setup.sh && python bench/report_control.py

A report script, not a test: it asserts nothing, it measures, prints every plotted series
as numbers and writes PNGs to docs/img/control/. It reuses the code the tests run
(test/control/sim_harness.py, test_mixers_rig.py, test_dihedral.py, test_pll_sim.py) and the
simulated plant (tiltwing_sim: Plant in 'rig' mode, study.run_rig) -- nothing is re-derived
here except the sweeps and the plotting.

1. Control moments (paper Fig. "controlmoments"): the sim's cycle-averaged unit wrenches
   (frame S, study.run_rig, DC drive with friction) summed with the paper's Eqs. 12-14
   (mixers.body_wrench) with D_y = 20 mm, D_z = 30 mm, in the paper's conventions and body
   frame B (x forward, y right, z down):
     roll  vs thrust differential (u_L - u_R), one unit at 100 %, -50..+50 %;
     pitch vs symmetric tilt about the right unit's +X_S (both units), -90..+90 deg, 90 %;
     yaw   vs differential tilt (right unit about its +X_S by theta, left by -theta), 90 %.
   With the paper's end points (+-11.3, +-10.1, +39.2/-39.8 N mm) and a straight-line R^2.
2. Mixer check in hover: demanded vs produced moment per axis, produced = Eqs. 12-14 on the
   rig wrenches at the mixer's commands (mixer fitted to the rig's throttle sweep, as in
   test_mixers_rig.py), REP-103.
2b. The two unit models (paper rig / fitted to the sim rig) at the hover trim and along the
   GLIDE -> HOVER blend.
3. Dihedral servo step responses (paper P + +-10 deg deadzone vs the improved default) on
   the plant with its static and Coulomb transmission friction, without and with the 6 m/s
   head wind; the wind's holding command; a gain / ESC scan of the paper controller.
3b. Both servos on dihedral commands (as glide/dihedral_command gives them), the error in
   dihedral, still air and wind, four noise seeds, two sequences.
4. PLL lock from several initial phase errors with mismatched motors.

Runtime: about 2 min of CPU (2.5 min wall-clock on the shared 2-core machine).
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))      # the tests' helpers (package `control`)

import matplotlib  # noqa: E402

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from control.sim_harness import MISMATCHED, make_plant, run_glide_round_trip, run_servo, run_sync  # noqa: E402
from control import test_dihedral as tdih  # noqa: E402
from control import test_mixers_rig as tmix  # noqa: E402
from control import test_pll_sim as tpll  # noqa: E402
from tiltwing_control.dihedral import DihedralServo, DihedralServoConfig, dihedral_for_flap_angle  # noqa: E402
from tiltwing_control.mixers import (GLIDE, HOVER, Geometry, Mixer, MixerConfig,  # noqa: E402
                                     PolynomialUnitModel, body_wrench, flapping_body_wrench)
from tiltwing_control.pll import SyncConfig, WingSynchroniser  # noqa: E402
from tiltwing_sim import study  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402

OUT = ROOT / 'docs' / 'img' / 'control'
D = math.radians
NMM = 1e3                         # N m -> N mm
GEOM = Geometry(d_y_m=0.020, d_z_m=0.030)
PAPER_END = {'roll': (-11.3, 11.3), 'pitch': (-10.1, 10.1), 'yaw': (-39.8, 39.2)}
# Values the paper quotes in its text: pitch +-4 N mm at +-30 deg symmetric tilt; yaw +23 / -20.7
# N mm for a "delta in tilt angle of +-60 deg", i.e. +-30 deg per unit (its Table III uses
# delta-beta = 2 theta: 30 deg there reproduces its +-13.7 N mm with D_y = 55 mm).
PAPER_TEXT = {'pitch': [(-30.0, -4.0), (30.0, 4.0)], 'yaw': [(-30.0, -20.7), (30.0, 23.0)]}


def section(title):
    print()
    print('=' * 78)
    print(title)
    print('=' * 78)


def r_squared(x, y):
    fit = np.polyfit(x, y, 1)
    res = y - np.polyval(fit, x)
    return fit, 1.0 - np.sum(res ** 2) / np.sum((y - np.mean(y)) ** 2), np.max(np.abs(res))


def savefig(fig, name):
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f'[wrote {path.relative_to(ROOT)}]')
    return path


# ============================================================================= 1. control moments
def paper_moments(w):
    """(roll, pitch, yaw) in the paper's body frame B (N mm) from the unit wrenches (2, 6), frame S."""
    b = body_wrench(GEOM, w[0, :3], w[0, 3:], w[1, :3], w[1, 3:])
    return NMM * b[3], -NMM * b[4], -NMM * b[5]      # REP-103 -> B: roll same, pitch/yaw negated


def model_moments(u, tilt):
    """The mixer's default (paper-calibrated) unit model, same conventions (dashed reference)."""
    b = flapping_body_wrench(GEOM, PolynomialUnitModel(), [u[0], u[1], tilt[0], tilt[1]])
    return NMM * b[3], -NMM * b[4], -NMM * b[5]


def control_moments():
    section('1. Control moments from the sim rig unit wrenches, Eqs. 12-14 (paper frame B, N mm)')
    params = SimParams()                           # rig mode, DC drive with friction (defaults)
    # --- roll: thrust differential d = u_L - u_R, the larger of the two at 100 %.
    diffs = np.arange(-50, 51, 10)
    cache = {}

    def unit_at(u):                                # both units at throttle u (cycles of that wing)
        key = round(u, 6)
        if key not in cache:
            cache[key] = study.run_rig(params, (u, u), 0.0)
        return cache[key]

    roll, roll_model, rows = [], [], []
    for d in diffs:
        ul, ur = (1.0, 1.0 - d / 100.0) if d >= 0 else (1.0 + d / 100.0, 1.0)
        w = np.stack([unit_at(ul).mean_wrench[0], unit_at(ur).mean_wrench[1]])
        r = paper_moments(w)[0]
        roll.append(r)
        roll_model.append(model_moments((ul, ur), (0.0, 0.0))[0])
        rows.append((d, ul, ur, 1e3 * w[0, 2], 1e3 * w[1, 2], 1e3 * w[0, 4], 1e3 * w[1, 4], r))
    print('\nroll vs thrust differential (left unit S-wrench at u_L, right unit at u_R, zero tilt)')
    print(f'{"diff %":>7} {"u_L":>5} {"u_R":>5} {"Fz_L mN":>8} {"Fz_R mN":>8} {"Ty_L Nmm":>9} {"Ty_R Nmm":>9} {"roll Nmm":>9}')
    for d, ul, ur, fzl, fzr, tyl, tyr, r in rows:
        print(f'{d:7.0f} {ul:5.2f} {ur:5.2f} {fzl:8.1f} {fzr:8.1f} {tyl:9.2f} {tyr:9.2f} {r:9.2f}')
    print('throttle -> frequency (Hz): ' + ', '.join(f'{k:.1f}: {v.frequency_hz[0]:.2f}' for k, v in sorted(cache.items())))

    # --- pitch and yaw at 90 % throttle. Paper angle theta (right unit about its +X_S);
    # contract tilt (+ = thrust toward +x): right unit beta_R = -theta; left unit beta_L = -theta
    # (symmetric) or +theta (differential).
    thetas = np.arange(-90, 91, 15)
    pitch, yaw, pitch_model, yaw_model, prow, yrow = [], [], [], [], [], []
    for th in thetas:
        ts = (D(-th), D(-th))
        rs = study.run_rig(params, 0.9, ts)
        p = paper_moments(rs.mean_wrench)[1]
        pitch.append(p)
        pitch_model.append(model_moments((0.9, 0.9), ts)[1])
        prow.append((th, 1e3 * rs.mean_wrench[0, 1], 1e3 * rs.mean_wrench[0, 3], 1e3 * rs.mean_wrench[1, 1],
                     1e3 * rs.mean_wrench[1, 3], p))
        td = (D(th), D(-th))
        ry = study.run_rig(params, 0.9, td)
        y = paper_moments(ry.mean_wrench)[2]
        yaw.append(y)
        yaw_model.append(model_moments((0.9, 0.9), td)[2])
        yrow.append((th, 1e3 * ry.mean_wrench[0, 1], 1e3 * ry.mean_wrench[0, 5], 1e3 * ry.mean_wrench[1, 1],
                     1e3 * ry.mean_wrench[1, 5], y))
    print('\npitch vs symmetric tilt theta (both units about the right unit\'s +X_S; contract beta_L = beta_R = -theta), 90 %')
    print(f'{"theta":>6} {"Fy_L mN":>8} {"Tx_L Nmm":>9} {"Fy_R mN":>8} {"Tx_R Nmm":>9} {"pitch Nmm":>10}')
    for r in prow:
        print(f'{r[0]:6.0f} {r[1]:8.1f} {r[2]:9.2f} {r[3]:8.1f} {r[4]:9.2f} {r[5]:10.2f}')
    print('\nyaw vs differential tilt theta (right unit about its +X_S by theta, left by -theta; beta_L = theta, beta_R = -theta), 90 %')
    print(f'{"theta":>6} {"Fy_L mN":>8} {"Tz_L Nmm":>9} {"Fy_R mN":>8} {"Tz_R Nmm":>9} {"yaw Nmm":>9}')
    for r in yrow:
        print(f'{r[0]:6.0f} {r[1]:8.1f} {r[2]:9.2f} {r[3]:8.1f} {r[4]:9.2f} {r[5]:9.2f}')

    curves = {'roll': (diffs, np.array(roll), np.array(roll_model)),
              'pitch': (thetas, np.array(pitch), np.array(pitch_model)),
              'yaw': (thetas, np.array(yaw), np.array(yaw_model))}
    print('\nsummary (sim rig vs paper Fig. controlmoments)')
    print(f'{"axis":>6} {"range":>18} {"sim ends Nmm":>16} {"paper ends Nmm":>16} {"model ends":>16} '
          f'{"slope":>14} {"R^2":>7} {"max dev":>8} {"monotonic":>9}')
    summary = {}
    units = {'roll': 'Nmm/%', 'pitch': 'Nmm/deg', 'yaw': 'Nmm/deg'}
    for ax, (x, y, ym) in curves.items():
        fit, r2, dev = r_squared(x, y)
        mono = bool(np.all(np.diff(y) > 0))
        summary[ax] = dict(fit=fit, r2=r2, dev=dev, mono=mono)
        rng = '-50..+50 %' if ax == 'roll' else '-90..+90 deg'
        pe = PAPER_END[ax]
        print(f'{ax:>6} {rng:>18} {y[0]:+7.2f}/{y[-1]:+7.2f} {pe[0]:+7.1f}/{pe[1]:+7.1f} {ym[0]:+6.2f}/{ym[-1]:+6.2f} '
              f'{fit[0]:7.4f} {units[ax]:>6} {r2:7.4f} {100 * dev / np.ptp(y):7.1f}% {str(mono):>9}')
    i30 = {t: k for k, t in enumerate(thetas)}
    print(f'at +-30 deg: pitch {pitch[i30[-30]]:+.1f}/{pitch[i30[30]]:+.1f} N mm (paper text +-4); '
          f'yaw {yaw[i30[-30]]:+.1f}/{yaw[i30[30]]:+.1f} N mm (paper text -20.7/+23 for a delta of +-60 deg)')
    print('(max dev: largest deviation from the straight-line fit, in % of the curve\'s range)')

    fig, axs = plt.subplots(1, 3, figsize=(15, 4.6))
    labels = {'roll': ('thrust differential $u_L-u_R$ [%] (one unit at 100 %)', 'roll moment $(T_x)_B$ [N mm]',
                       'Roll: differential throttle'),
              'pitch': ('symmetric tilt $\\beta$ about right unit $+X_S$ [deg] (90 % throttle)',
                        'pitch moment $(T_y)_B$ [N mm]', 'Pitch: symmetric tilt'),
              'yaw': ('differential tilt $\\beta$ (right $+\\beta$, left $-\\beta$) [deg] (90 % throttle)',
                      'yaw moment $(T_z)_B$ [N mm]', 'Yaw: differential tilt')}
    for a, (ax, (x, y, ym)) in zip(axs, curves.items()):
        s = summary[ax]
        a.plot(x, y, 'o-', color='C0', label=f'sim rig, Eqs. 12-14 (R$^2$ = {s["r2"]:.4f})')
        a.plot(x, np.polyval(s['fit'], x), ':', color='C0', lw=1, label='straight-line fit')
        a.plot(x, ym, '--', color='0.5', lw=1, label='mixer default model (paper-calibrated)')
        pe = PAPER_END[ax]
        a.plot([x[0], x[-1]], pe, 's', color='C3', ms=9, label='paper end points')
        for xx, yy in zip([x[0], x[-1]], pe):
            a.annotate(f'paper {yy:+.1f}', (xx, yy), textcoords='offset points',
                       xytext=(10, 10) if xx < 0 else (-62, -20), color='C3', fontsize=9)
        if ax in PAPER_TEXT:
            px, py = zip(*PAPER_TEXT[ax])
            a.plot(px, py, 'D', mfc='none', color='C3', ms=7, label='paper, values quoted in text')
        a.axhline(0, color='k', lw=0.5)
        a.axvline(0, color='k', lw=0.5)
        a.set_xlabel(labels[ax][0])
        a.set_ylabel(labels[ax][1])
        a.set_title(labels[ax][2])
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc='upper left')
    fig.suptitle('Control moments, sim rig unit wrenches + paper Eqs. 12-14 ($D_y$ = 20 mm, $D_z$ = 30 mm), '
                 'paper body frame B (x fwd, y right, z down)', fontsize=11)
    fig.tight_layout()
    savefig(fig, 'control_moments.png')
    return curves, summary


# ============================================================================= 2. mixer check
MIXER_RANGES_NMM = {1: 10.0, 2: 8.0, 3: 24.0}       # demand sweep half-ranges per axis (REP-103)


def mixer_check():
    section('2. Mixer check, hover: demanded vs produced moment (REP-103, N mm), thrust demand '
            f'{tmix.THRUST:.2f} N')
    fit_fn = getattr(tmix.fitted_mixer, '__wrapped__', tmix.fitted_mixer)   # the pytest fixture's function
    m = fit_fn()
    unit = m.config.unit
    print(f'mixer unit model fitted to the rig throttle sweep: T(u) = {unit.thrust_coeffs_n[1]:.4f} u + '
          f'{unit.thrust_coeffs_n[2]:.4f} u^2 N, lift centre {1e3 * unit.lift_centre_m:.1f} mm, '
          f'F_x/T = {unit.spanwise_force_per_thrust:.3f}')
    base_alloc, base = tmix.rig_moment(m, [tmix.THRUST, 0.0, 0.0, 0.0])
    print(f'trim: motors {base_alloc.motor[0]:.3f}/{base_alloc.motor[1]:.3f}, rig body moment at zero demand '
          f'{NMM * base[3]:+.2f}/{NMM * base[4]:+.2f}/{NMM * base[5]:+.2f} N mm (subtracted), rig F_z '
          f'{base[2]:.3f} N')
    names = {1: 'roll', 2: 'pitch', 3: 'yaw'}
    results = {}
    for axis in (1, 2, 3):
        lim = MIXER_RANGES_NMM[axis]
        dem = np.linspace(-lim, lim, 9)
        rows = []
        for v in dem:
            d = [tmix.THRUST, 0.0, 0.0, 0.0]
            d[axis] = v / NMM
            a, body = tmix.rig_moment(m, d)
            prod = NMM * (body[3:] - base[3:])
            rows.append((v, NMM * a.achieved[axis], prod[axis - 1], prod[[k - 1 for k in (1, 2, 3) if k != axis]],
                         a.motor, np.degrees(a.tilt_rad), NMM * a.unallocated[axis], body[2]))
        results[axis] = rows
        print(f'\n{names[axis]}: demand, mixer model (achieved), produced on rig, off-axis produced, commands')
        others = [names[k] for k in (1, 2, 3) if k != axis]
        print(f'{"demand":>7} {"model":>7} {"rig":>7} {"rig/dem":>7} {others[0]:>7} {others[1]:>7} '
              f'{"u_L":>6} {"u_R":>6} {"b_L deg":>8} {"b_R deg":>8} {"unalloc":>8} {"rig Fz N":>8}')
        for v, ach, prod, off, mot, tilt, un, fz in rows:
            ratio = prod / v if abs(v) > 1e-9 else float('nan')
            print(f'{v:7.2f} {ach:7.2f} {prod:7.2f} {ratio:7.3f} {off[0]:7.2f} {off[1]:7.2f} {mot[0]:6.3f} {mot[1]:6.3f} '
                  f'{tilt[0]:8.2f} {tilt[1]:8.2f} {un:8.2f} {fz:8.3f}')
        x = np.array([r[0] for r in rows])
        y = np.array([r[2] for r in rows])
        fit, r2, dev = r_squared(x, y)
        print(f'  produced = {fit[0]:.3f} x demand {fit[1]:+.3f} N mm, R^2 {r2:.4f}, monotonic {bool(np.all(np.diff(y) > 0))}')

    fig, axs = plt.subplots(1, 3, figsize=(15, 4.6))
    for a, axis in zip(axs, (1, 2, 3)):
        rows = results[axis]
        x = np.array([r[0] for r in rows])
        a.plot(x, x, '-', color='0.6', lw=1, label='ideal (produced = demanded)')
        a.plot(x, [r[1] for r in rows], '--', color='C2', label='mixer model (achieved)')
        a.plot(x, [r[2] for r in rows], 'o-', color='C0', label=f'produced on sim rig ({names[axis]})')
        others = [k for k in (1, 2, 3) if k != axis]
        for j, k in enumerate(others):
            a.plot(x, [r[3][j] for r in rows], 'x:', color=f'C{3 + j}', label=f'off-axis: {names[k]}')
        a.set_xlabel(f'demanded {names[axis]} moment [N mm] (REP-103)')
        a.set_ylabel('produced moment [N mm]')
        a.set_title(f'Hover mixer: {names[axis]} ({["", "differential throttle", "symmetric tilt", "differential tilt"][axis]})')
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc='upper left')
    fig.suptitle(f'Mixer check in hover (thrust demand {tmix.THRUST:.2f} N): Eqs. 12-14 on the sim rig wrenches '
                 'at the mixer\'s commands, minus the zero-demand moment', fontsize=11)
    fig.tight_layout()
    savefig(fig, 'mixer_check.png')
    return results


def unit_models_glide_exit():
    """The two unit models (control.yaml: paper; control_sim.yaml: fitted to the sim rig) along
    the GLIDE -> HOVER blend at the DDS test's 0.30 N demand, and IDLE -> HOVER blends."""
    section('2b. Unit models: control.yaml (paper rig) vs control_sim.yaml (fitted to the sim rig)')
    import yaml
    p = yaml.safe_load((ROOT / 'config' / 'control_sim.yaml').read_text())['/**/mode_manager']['ros__parameters']
    fitted = PolynomialUnitModel(tuple(p['unit.thrust_coeffs_n']), p['unit.lift_centre_m'],
                                 spanwise_force_per_thrust=p['unit.spanwise_force_per_thrust'])
    models = {'paper': MixerConfig(), 'fitted': MixerConfig(unit=fitted)}
    for name, cfg in models.items():
        u = cfg.unit.throttle_for_thrust(0.15)
        slope = (cfg.unit.thrust_n(u + 1e-6) - cfg.unit.thrust_n(u - 1e-6)) / 2e-6
        print(f'{name:>7}: trim throttle for 0.15 N per unit {u:.4f}, dT/du there {slope:.4f} N')
    print('\nGLIDE -> HOVER blend, demand 0.30 N, no moments: motor / tilt (rad) per sigma, rate limits on (0.1 s steps)')
    print(f'{"sigma":>6} ' + ' '.join(f'{n + " motor":>13} {n + " tilt":>12}' for n in models))
    rows = {n: [] for n in models}
    for n, cfg in models.items():
        m = Mixer(cfg)
        for k, sg in enumerate(np.linspace(0.0, 1.0, 11)):
            a = m.allocate([0.30, 0.0, 0.0, 0.0], 0.1 * k, GLIDE, HOVER, sigma=float(sg))
            rows[n].append((a.motor[0], a.tilt_rad[0]))
    for k, sg in enumerate(np.linspace(0.0, 1.0, 11)):
        print(f'{sg:6.1f} ' + ' '.join(f'{rows[n][k][0]:13.3f} {rows[n][k][1]:12.3f}' for n in models))
    dt = max(abs(rows['paper'][k][1] - rows['fitted'][k][1]) for k in range(11))
    du = max(abs(rows['paper'][k][0] - rows['fitted'][k][0]) for k in range(11))
    print(f'largest difference: motor {du:.4f}, tilt {dt:.3f} rad')
    # The DDS test's IDLE -> HOVER -> GLIDE -> HOVER sequence in the cores (test_glide_exit.py):
    # motors mismatched, 0.5 deg phi noise.
    print('\nIDLE -> HOVER -> GLIDE (servo) -> HOVER in the cores, mismatched motors, 0.5 deg noise: '
          'time from the GLIDE -> HOVER request to HOVER (PLL locked), s')
    for n, cfg in models.items():
        times = []
        for hover_s, glide_s in ((1.5, 1.0), (2.0, 1.3)):
            r = run_glide_round_trip(cfg, overrides=MISMATCHED, hover_s=hover_s, glide_s=glide_s,
                                     noise_rad=D(0.5), seed=3)
            times.append('aborted' if r['aborted'] else f'{r["hover_after_glide_s"]:.2f}')
        print(f'{n:>7}: ' + ', '.join(times))


# ============================================================================= 3. dihedral servo
# phi setpoints of the left wing (deg), right wing mirrored; steps: +15 +1 +2 -20 -3 +50 -30 -1
# -40 +2 +3 +50 -25 +1: small (1-3 deg) and large (15-50 deg).
SERVO_STEPS = [0, 15, 16, 18, -2, -5, 45, 15, 14, -26, -24, -21, 29, 4, 5]
SERVO_HOLD_S = 1.2
SERVO_WIND_MPS = 6.0              # the paper's glide test: 6 m/s fan, head-on


class _PaperEscVariant:
    """The paper's P + deadzone (DihedralServo 'paper') behind a differently configured ESC, for
    the tuning scan only: ``min_command``: smallest |command| sent outside the deadzone (an ESC
    minimum throttle that overcomes static friction); ``brake``: inside the deadzone send the
    ESC's braking command (windings shorted: the command just outside the sim's ESC deadband,
    i.e. ~0 V) instead of 0 (windings open, the wing coasts)."""

    def __init__(self, kp, command_max=1.0, min_command=0.0, brake=False):
        self.servo = DihedralServo(DihedralServoConfig(variant='paper', paper_kp_per_rad=kp,
                                                       paper_command_max=command_max))
        self.min_command, self.brake = min_command, brake
        self.brake_command = SimParams().motor.deadband + 1e-4
        self.last = 1.0

    def update(self, t, phi, sp):
        out = self.servo.update(t, phi, sp)
        c = out.command
        if c != 0.0:
            c = math.copysign(max(self.min_command, abs(c)), c)
            self.last = c
        elif self.brake:
            c = math.copysign(self.brake_command, self.last)
        return type(out)(c, out.error_rad, out.state, out.branch)


def _servo_run(make_servo, wind_mps=0.0, steps=SERVO_STEPS, hold=SERVO_HOLD_S):
    # wind ramped up with the motors off first, as the fan spins up (tdih.glide_plant)
    plant = tdih.glide_plant(wind_mps)
    log = tdih.run_steps(plant, [make_servo(), make_servo()], steps, hold)
    final, motion = tdih.settle_errors(log, steps, hold)
    return log, final, motion


def _moved(log, steps, hold):
    """Did each wing move during each hold? (|phi at the end - phi just before the step| > 0.5 deg)"""
    a = log.arrays()
    t, phi = a['t'], np.degrees(a['phi'])
    i_start = np.searchsorted(t, np.arange(1, len(steps)) * hold) - 1
    i_end = np.searchsorted(t, np.arange(2, len(steps) + 1) * hold - 0.002) - 1
    return np.abs(phi[i_end] - phi[i_start]) > 0.5


def servo_steps():
    section('3. Dihedral servo step responses (sim plant: static + Coulomb friction, tilt 40 deg, '
            'phi noise 0.2 deg)')
    steps, hold = SERVO_STEPS, SERVO_HOLD_S
    sizes = np.abs(np.diff(steps))
    signed = np.diff(steps)
    small, large = sizes <= 3, sizes >= 15
    logs, finals, motions, moved = {}, {}, {}, {}
    for wind in (0.0, SERVO_WIND_MPS):
        for variant in ('paper', 'improved'):
            key = (variant, wind)
            logs[key], finals[key], motions[key] = _servo_run(
                lambda v=variant: DihedralServo(DihedralServoConfig(variant=v)), wind)
            moved[key] = _moved(logs[key], steps, hold)
    for wind in (0.0, SERVO_WIND_MPS):
        print(f'\nwind {wind:.0f} m/s head-on: final error (setpoint - phi) at the end of each 1.2 s hold, deg; '
              'motion = peak-to-peak phi over the last 0.3 s')
        print('(left wing; the right wing gets the mirrored command; "-" after a paper error: that wing did not '
              'move; "o": it coasted past the setpoint, "s": it stopped short)')
        print(f'{"#":>2} {"from":>5} {"to":>5} {"step":>5} | {"paper L":>9} {"paper R":>9} {"motion":>6} | '
              f'{"impr. L":>8} {"impr. R":>8} {"motion":>6}')
        fp_all, fi_all = finals[('paper', wind)], finals[('improved', wind)]
        for k in range(len(sizes)):
            fp, fi = fp_all[k], fi_all[k]
            tags = []
            for w, sgn in ((0, 1.0), (1, -1.0)):
                if not moved[('paper', wind)][k, w]:
                    tags.append('-')
                elif sizes[k] >= 15 and abs(fp[w]) > 5.0:
                    # error of the other sign than the commanded step: the wing went past the setpoint
                    tags.append('o' if fp[w] * signed[k] * sgn < 0 else 's')
                else:
                    tags.append('')
            print(f'{k + 1:2d} {steps[k]:5.0f} {steps[k + 1]:5.0f} {sizes[k]:5.0f} | {fp[0]:7.2f}{tags[0]:2} '
                  f'{fp[1]:7.2f}{tags[1]:2} {np.max(motions[("paper", wind)][k]):6.2f} | {fi[0]:8.2f} {fi[1]:8.2f} '
                  f'{np.max(motions[("improved", wind)][k]):6.2f}')
    print('\nsummary |final error| (deg), both wings')
    print(f'{"":>10} {"wind":>5} {"steps":>10} {"mean":>6} {"median":>6} {"max":>6} {"<=5 deg":>9} {"<=2 deg":>9} '
          f'{"max motion":>10} {"moved":>7}')
    summ = {}
    for wind in (0.0, SERVO_WIND_MPS):
        for variant in ('paper', 'improved'):
            key = (variant, wind)
            e = np.abs(finals[key])
            mo = motions[key]
            for label, sel in (('all', np.ones_like(sizes, bool)), ('1-3 deg', small), ('15-50 deg', large)):
                ev = e[sel].ravel()
                mv = moved[key][sel].ravel()
                summ[(variant, wind, label)] = ev
                print(f'{variant:>10} {wind:5.0f} {label:>10} {np.mean(ev):6.2f} {np.median(ev):6.2f} {np.max(ev):6.2f} '
                      f'{np.sum(ev <= 5.0):3d}/{ev.size:<3d}   {np.sum(ev <= 2.0):3d}/{ev.size:<3d}   '
                      f'{np.max(mo[sel]):8.3f}   {np.sum(mv):3d}/{mv.size:<3d}')

    # Why the paper's controller misses: the wing runs fast (a 30 deg step in ~15 ms) and, with the
    # windings open inside the deadzone, coasts on over the static + Coulomb friction. Trace of one
    # large step (left wing, step 7, 45 -> 15 deg) every sample.
    a = logs[('paper', 0.0)].arrays()
    t = a['t']
    k = 6
    sel = (t > (k + 1) * hold - 0.003) & (t < (k + 1) * hold + 0.06)
    print(f'\npaper controller, step {k + 1} ({steps[k]} -> {steps[k + 1]} deg), left wing, every sample: '
          't s, phi deg, command')
    print('  ' + '  '.join(f'{tt:.3f} {np.degrees(p):6.2f} {c:+.2f}' for tt, p, c in
                           zip(t[sel][::2], a['phi'][sel, 0][::2], a['command'][sel, 0][::2])))

    # The transmission in command units (sim ESC: V = V_bus (|u| - deadband) / (1 - deadband)).
    mp = SimParams().motor
    k_t = mp.k_t
    stall_per_u = k_t * mp.supply_voltage_v / (mp.resistance_ohm * (1.0 - mp.deadband))   # N m per unit command
    print(f'\nsim transmission: breakaway command {mp.deadband + mp.static_friction_nm / stall_per_u:.3f}, '
          f'sliding (Coulomb) command {mp.deadband + mp.coulomb_friction_nm / stall_per_u:.3f}, ESC deadband '
          f'{mp.deadband:.2f} (windings open: the wing coasts); rotor time constant J R / K_t^2 = '
          f'{1e3 * mp.rotor_inertia_kgm2 * mp.resistance_ohm / k_t ** 2:.1f} ms (wing inertia adds to it)')

    # The 6 m/s head wind on a wing at rest with the motor off: what loads the stuck crank, term by
    # term, against what static friction can hold (Plant.crank_load), and where the wing ends up.
    mp = SimParams().motor
    print(f'\n{SERVO_WIND_MPS:.0f} m/s head wind ramped up over {tdih.WIND_RAMP_S:.1f} s, motor off (command 0), '
          'wing at rest: torques on the stuck crank (mN m; + drives +psi), left wing, at full wind')
    print(f'  static friction limit = N tau_s + f_L |wing| = {1e3 * mp.gear_ratio * mp.static_friction_nm:.1f} + '
          f'{mp.static_load_friction:.2f} |wing|; the old model had f_L = 0')
    rows, eta_b = study.static_backdrive_estimate()
    print('  f_L = 1 - static backdrive efficiency of the train, estimated element by element '
          '(study.static_backdrive_estimate): ' + ', '.join(f'{n} e {e:.3f} -> {b:.3f}' for n, e, b in rows)
          + f'; product {eta_b:.3f}, f_L = {1 - eta_b:.3f}')
    # The same load from the paper's measured glide forces (Table II: lift L, resultant R at 6 m/s):
    # along the stroke D cos(beta) + L sin(beta), at the plate's centroid, times dphi/dpsi at mid-stroke.
    sp = SimParams()
    r_c = sp.wing.root_offset_m + 0.5 * sp.wing.span_m
    h = 0.5 * sp.mechanism.amplitude_rad
    paper = ((25, 0.174, 0.223), (30, 0.157, 0.204), (35, 0.163, 0.197), (40, 0.167, 0.189), (45, 0.152, 0.169),
             (50, 0.138, 0.152))
    print(f'  paper Table II forces -> crank load at mid-stroke (centroid {1e3 * r_c:.0f} mm, dphi/dpsi {h:.2f}): '
          + ', '.join(f'{b} deg {1e3 * h * r_c * (math.sqrt(R * R - L * L) * math.cos(D(b)) + L * math.sin(D(b))):.1f}'
                      for b, L, R in paper) + ' mN m')
    print(f'{"tilt":>6} {"phi0":>5} {"drag":>7} {"lift":>7} {"rot":>6} {"added":>6} {"grav":>6} {"coupl":>6} '
          f'{"wing":>7} {"limit":>6} {"ratio":>6} | {"moved":>7} {"f_L = 0: moved":>15}')
    amp2 = SimParams().mechanism.amplitude_rad / 2.0
    for tilt_deg in (25.0, 40.0, 50.0):
        for phi_deg in (-20.0, 0.0, 20.0):
            psi = math.asin(D(phi_deg) / amp2)
            res = []
            for fl in (mp.static_load_friction, 0.0):
                tilt = (D(tilt_deg), D(tilt_deg))
                q = make_plant({'motor.static_load_friction': fl}, crank_rad=(psi, psi))
                n = int(round(tdih.WIND_RAMP_S / q.dt_s))
                for i in range(n):
                    q.wind_mps = (-SERVO_WIND_MPS * (i + 1) / n, 0.0, 0.0)
                    q.step([0.0, 0.0], tilt)
                q.run(300, [0.0, 0.0], tilt)
                res.append((q.crank_load(0), math.degrees(q.output().flap_rad[0]) - phi_deg))
            (c, dev), (_, dev0) = res
            print(f'{tilt_deg:6.0f} {phi_deg:+5.0f} {1e3 * c["aero_drag"]:7.2f} {1e3 * c["aero_lift"]:7.2f} '
                  f'{1e3 * c["aero_rotational"]:6.2f} {1e3 * c["aero_added_mass"]:6.2f} {1e3 * c["gravity"]:6.2f} '
                  f'{1e3 * c["pitch_coupling"]:6.2f} {1e3 * c["wing"]:7.2f} {1e3 * c["stiction_limit"]:6.2f} '
                  f'{abs(c["hold"]) / c["stiction_limit"]:6.2f} | {dev:+6.1f}° {dev0:+14.1f}°')

    # Tuning scan of the paper's controller on the same steps (no wind): gain, command limit, and
    # two ESC set-ups (minimum command outside the deadzone; braking instead of coasting inside it).
    print('\npaper P + 10 deg deadzone: tuning scan on the same steps, no wind (both wings); '
          'large = 15-50 deg steps; o/s = misses > 5 deg that coasted past / stopped short')
    print(f'{"Kp /rad":>8} {"cmd max":>8} {"min cmd":>8} {"inside":>7} | {"large: <=5":>11} {"max":>6} {"o":>3} {"s":>3} '
          f'| {"all: <=5":>9} {"max":>6} {"mean":>6}')
    scan = [(1.0, 1.0, 0.0, False), (1.5, 1.0, 0.0, False), (2.0, 1.0, 0.0, False), (3.0, 1.0, 0.0, False),
            (4.0, 0.3, 0.0, False), (1.0, 1.0, 0.2, False), (2.0, 1.0, 0.2, False), (2.0, 1.0, 0.0, True)]
    scan_rows = []
    for kp, cmax, umin, brake in scan:
        _, fin, _ = _servo_run(lambda: _PaperEscVariant(kp, cmax, umin, brake))
        e = np.abs(fin)
        el = e[large].ravel()
        miss = (e > 5.0) & large[:, None]
        over = np.sum(miss & (fin * (signed[:, None] * np.array([1.0, -1.0])) < 0))
        scan_rows.append((kp, cmax, umin, brake, el, e))
        print(f'{kp:8.1f} {cmax:8.1f} {umin:8.2f} {"brake" if brake else "coast":>7} | {np.sum(el <= 5):5d}/{el.size:<5d} '
              f'{np.max(el):6.2f} {over:3d} {np.sum(miss) - over:3d} | {np.sum(e <= 5):3d}/{e.size:<5d} {np.max(e):6.2f} '
              f'{np.mean(e):6.2f}')

    # trace as numbers (every 0.1 s)
    a_p, a_i = logs[('paper', 0.0)].arrays(), logs[('improved', 0.0)].arrays()
    t = a_p['t']
    print('\ntrace (every 0.1 s, no wind): command and phi, deg')
    print(f'{"t s":>5} {"cmd L":>6} {"paper L":>8} {"impr. L":>8} {"cmd R":>6} {"paper R":>8} {"impr. R":>8}')
    for tt in np.arange(0.1, hold * len(steps) + 1e-9, 0.1):
        i = min(np.searchsorted(t, tt), len(t) - 1)
        sp = np.degrees(a_p['setpoint'][i])
        pp, pi_ = np.degrees(a_p['phi'][i]), np.degrees(a_i['phi'][i])
        print(f'{t[i]:5.2f} {sp[0]:6.1f} {pp[0]:8.2f} {pi_[0]:8.2f} {sp[1]:6.1f} {pp[1]:8.2f} {pi_[1]:8.2f}')

    a_pw, a_iw = logs[('paper', SERVO_WIND_MPS)].arrays(), logs[('improved', SERVO_WIND_MPS)].arrays()
    fig, axs = plt.subplots(2, 1, figsize=(14, 8), sharex=True)
    for a, side, k in ((axs[0], 'left', 0), (axs[1], 'right', 1)):
        sp = np.degrees(a_p['setpoint'][:, k])
        a.plot(t, sp, '-', color='k', lw=1.2, label='command $\\phi^*$')
        a.fill_between(t, sp - 10, sp + 10, color='C3', alpha=0.08, label='paper deadzone $\\pm$10°')
        a.plot(t, np.degrees(a_p['phi'][:, k]), '-', color='C3', lw=1, label='paper P + deadzone')
        a.plot(t, np.degrees(a_i['phi'][:, k]), '-', color='C0', lw=1, label='improved (default)')
        a.plot(a_pw['t'], np.degrees(a_pw['phi'][:, k]), ':', color='C3', lw=1,
               label=f'paper, {SERVO_WIND_MPS:.0f} m/s head wind')
        a.plot(a_iw['t'], np.degrees(a_iw['phi'][:, k]), ':', color='C0', lw=1,
               label=f'improved, {SERVO_WIND_MPS:.0f} m/s head wind')
        allv = np.concatenate([sp, np.degrees(a_p['phi'][:, k]), np.degrees(a_i['phi'][:, k])])
        top = np.max(allv) + 4
        for j in range(len(sizes)):
            a.text((j + 1.5) * hold, top, f'{sizes[j]:.0f}°', ha='center', fontsize=8, color='0.3')
        a.set_ylabel(f'{side} wing flapping angle $\\phi$ [deg]')
        a.set_ylim(np.min(allv) - 12, top + 6)
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc='lower right', ncol=3)
    axs[0].set_title('Dihedral servo steps on the sim plant (static + Coulomb friction, tilt 40°); '
                     'step sizes above each hold')
    axs[1].set_xlabel('time [s]')
    fig.tight_layout()
    savefig(fig, 'servo_steps.png')

    fig, axs = plt.subplots(1, 2, figsize=(15, 5.0), gridspec_kw={'width_ratios': [3, 2]})
    a = axs[0]
    jit = np.array([-0.25, 0.25])
    for variant, wind, c, mk, off in (('paper', 0.0, 'C3', 's', -0.9), ('improved', 0.0, 'C0', 'o', -0.3),
                                      ('paper', SERVO_WIND_MPS, 'C1', 'D', 0.3),
                                      ('improved', SERVO_WIND_MPS, 'C2', '^', 0.9)):
        e = np.abs(finals[(variant, wind)])
        for w in (0, 1):
            xs = sizes + jit[w] + off
            a.plot(xs, e[:, w], mk, color=c, mfc='none' if w else c, ms=6,
                   label=f'{variant}, {wind:.0f} m/s, {"left" if w == 0 else "right"}')
            if variant == 'paper':
                still = ~moved[(variant, wind)][:, w]
                a.plot(xs[still], e[still, w], 'x', color='k', ms=8,
                       label='paper: wing did not move' if (w == 0 and wind == 0.0) else None)
    a.axhline(5.0, color='C3', ls='--', lw=1, label='paper\'s reported accuracy 5°')
    a.axhline(2.0, color='C0', ls='--', lw=1, label='requirement for the improved servo 2°')
    a.axhline(10.0, color='C3', ls=':', lw=1, label='paper deadzone 10°')
    a.set_xlabel('step size [deg] (flapping-angle command)')
    a.set_ylabel('|final error| after the 1.2 s hold [deg]')
    a.set_title('Final error per step (both wings), without and with the 6 m/s head wind')
    a.set_ylim(0, 11.5)
    a.grid(alpha=0.3)
    a.legend(fontsize=7, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    a = axs[1]
    labels = [f'Kp {kp:g}' + (f', max {cm:g}' if cm < 1 else '') + (f', min {um:g}' if um else '')
              + (', brake' if br else '') for kp, cm, um, br, _, _ in scan_rows]
    for j, (_, _, _, _, el, e) in enumerate(scan_rows):
        a.plot(np.full(el.size, j) + np.linspace(-0.2, 0.2, el.size), el, 'o', color='C3', ms=4, mfc='none')
    a.axhline(5.0, color='C3', ls='--', lw=1)
    a.axhline(10.0, color='C3', ls=':', lw=1)
    a.set_xticks(range(len(labels)))
    a.set_xticklabels(labels, rotation=35, ha='right', fontsize=8)
    a.set_ylabel('|final error|, 15-50° steps [deg]')
    a.set_title('Paper P + 10° deadzone: gain / ESC scan (no wind)')
    a.set_ylim(0, 11.5)
    a.grid(alpha=0.3)
    fig.tight_layout()
    savefig(fig, 'servo_errors.png')
    return finals, motions, summ


# ============================================================================= 3b. dihedral commands
DIHEDRAL_SEEDS = (1, 2, 3, 4)


def _random_dihedral_steps(n=25, seed=5, reach_deg=35, min_step_deg=10):
    """A random dihedral command sequence (deg): steps of at least ``min_step_deg``."""
    rng = np.random.default_rng(seed)
    steps = [0.0]
    while len(steps) < n:
        g = float(rng.integers(-reach_deg, reach_deg + 1))
        if abs(g - steps[-1]) >= min_step_deg:
            steps.append(g)
    return steps


def servo_dihedral():
    """Both controllers on dihedral commands (glide/dihedral_command), error in dihedral."""
    beta = tdih.GLIDE_TILT[0]
    edge = math.degrees(dihedral_for_flap_angle(-D(10.0), beta))
    seqs = {'test': tdih.DIHEDRAL_STEPS, 'random': _random_dihedral_steps()}
    section(f'3b. Dihedral commands, error in dihedral (tilt 40 deg, where the +-10 deg phi deadzone is '
            f'+-{edge:.1f} deg of dihedral at phi = 0): sequences {", ".join(f"{k} ({len(v) - 1} steps)" for k, v in seqs.items())}, '
            f'noise seeds {DIHEDRAL_SEEDS}, both wings, 1.2 s holds')
    print(f'{"":>10} {"wind":>5} {"step":>10} {"n":>6} {"mean":>6} {"median":>6} {"p90":>6} {"max":>6} {"<=5 deg":>10} {"<=2 deg":>10}')
    res = {}
    for variant in ('paper', 'improved'):
        for wind in (0.0, SERVO_WIND_MPS):
            e, size = [], []
            for seq in seqs.values():
                e.append(np.abs(tdih.dihedral_errors(variant, wind, DIHEDRAL_SEEDS, steps=seq)))
                size.append(np.tile(np.abs(np.diff(seq)), len(DIHEDRAL_SEEDS)))
            e, size = np.concatenate(e), np.concatenate(size)
            res[(variant, wind)] = (e, size)
            for label, sel in (('all', size >= 0), ('10-24 deg', size < 25), ('>= 25 deg', size >= 25)):
                ev = e[sel].ravel()
                print(f'{variant:>10} {wind:5.0f} {label:>10} {ev.size:6d} {np.mean(ev):6.2f} {np.median(ev):6.2f} '
                      f'{np.percentile(ev, 90):6.2f} {np.max(ev):6.2f} {np.sum(ev <= 5):4d}/{ev.size:<5d} '
                      f'{np.sum(ev <= 2):4d}/{ev.size:<5d}')
    fig, axs = plt.subplots(1, 2, figsize=(14, 4.8))
    style = {('paper', 0.0): ('C3', 's'), ('improved', 0.0): ('C0', 'o'),
             ('paper', SERVO_WIND_MPS): ('C1', 'D'), ('improved', SERVO_WIND_MPS): ('C2', '^')}
    for (variant, wind), (e, size) in res.items():
        c, mk = style[(variant, wind)]
        lab = f'{variant}, {wind:.0f} m/s'
        axs[0].plot(np.repeat(size, 2) + np.tile([-0.3, 0.3], size.size), e.ravel(), mk, color=c, ms=4,
                    mfc='none', alpha=0.7, label=lab)
        ev = np.sort(e.ravel())
        axs[1].step(ev, np.arange(1, ev.size + 1) / ev.size, where='post', color=c, label=lab)
    for a in axs:
        a.grid(alpha=0.3)
    axs[0].axhline(5.0, color='C3', ls='--', lw=1, label="paper's reported accuracy 5°")
    axs[0].axhline(2.0, color='C0', ls='--', lw=1, label='improved servo requirement 2°')
    axs[0].axhline(edge, color='C3', ls=':', lw=1, label=f'paper deadzone edge {edge:.1f}° (φ = 0)')
    axs[0].set_xlabel('dihedral step [deg]')
    axs[0].set_ylabel('|commanded − reached dihedral| after the hold [deg]')
    axs[0].set_title('Dihedral commands: final error per step (both wings, 4 seeds)')
    axs[0].legend(fontsize=7)
    for x, ls in ((5.0, '--'), (2.0, '--'), (edge, ':')):
        axs[1].axvline(x, color='0.4', ls=ls, lw=1)
    axs[1].set_xlabel('|dihedral error| [deg]')
    axs[1].set_ylabel('fraction of steps')
    axs[1].set_title('Cumulative distribution; lines at 2°, 5° and the deadzone edge')
    axs[1].legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    savefig(fig, 'servo_dihedral.png')
    return res


# ============================================================================= 4. PLL lock
PLL_STARTS_DEG = [-170, -120, -60, 30, 90, 150]
PLL_RUN_S = 2.0


def pll_lock():
    section('4. PLL lock, mismatched motors (right: KV -4 %, friction +6 %, resistance +3 %), phi noise 0.5 deg, '
            f'{tpll.RATE:.0f} Hz samples, throttle 0.8')
    runs = []
    for s in PLL_STARTS_DEG:
        plant = make_plant(tpll.NOISY, crank_rad=(0.0, tpll.offset_for_start(D(s))))
        log = run_sync(plant, PLL_RUN_S, lambda t: (0.8, 0.8), sync=WingSynchroniser(SyncConfig()),
                       enable_at_s=tpll.ENABLE_S, sample_rate_hz=tpll.RATE)
        a = log.arrays()
        t = a['t']
        after = t >= tpll.ENABLE_S
        f_mean = float(np.mean(a['freq'][after & (a['freq'] > 0)]))
        cyc = (t - tpll.ENABLE_S) * f_mean
        i0 = np.searchsorted(t, tpll.ENABLE_S)
        try:
            n_lock, i_lock = tpll.cycles_to_lock(log, tpll.ENABLE_S)
        except AssertionError:                       # lost again: report the first lock anyway
            idx = np.flatnonzero(after & a['locked'])
            i_lock = int(idx[0]) if idx.size else None
            n_lock = cyc[i_lock] if idx.size else math.inf
        err = np.degrees(a['true_error'])
        if i_lock is not None:
            post = np.arange(len(t)) >= i_lock
            rms = float(np.sqrt(np.mean(err[post] ** 2)))
            mx = float(np.max(np.abs(err[post])))
            mx_late = float(np.max(np.abs(err[post & (cyc >= cyc[i_lock] + 1.0)])))
            held = bool(np.all(a['locked'][i_lock:]))
        else:
            rms = mx = mx_late = math.nan
            held = False
        steady = t >= t[-1] - 1.0
        rms_steady = float(np.sqrt(np.mean(err[steady] ** 2)))
        runs.append(dict(target=s, start=err[i0], cyc=cyc, err=err, locked=a['locked'], n_lock=n_lock,
                         i_lock=i_lock, rms=rms, mx=mx, mx_late=mx_late, held=held, f=f_mean,
                         rms_steady=rms_steady))
    print('(start: true error when the synchroniser is enabled; RMS/max after lock: from the lock flag to the end; '
          'max +1 cyc: from one cycle after the flag; steady RMS: last 1 s)')
    print(f'\n{"target":>7} {"start":>7} {"freq Hz":>8} {"cycles to lock":>15} {"RMS after lock":>15} '
          f'{"max after lock":>15} {"max +1 cyc":>11} {"steady RMS":>11} {"held":>5}')
    for r in runs:
        print(f'{r["target"]:7.0f} {r["start"]:7.1f} {r["f"]:8.2f} {r["n_lock"]:15.2f} {r["rms"]:14.2f}° '
              f'{r["mx"]:14.2f}° {r["mx_late"]:10.2f}° {r["rms_steady"]:10.2f}° {str(r["held"]):>5}')
    print('\ntrue phase error (deg) vs cycles since the synchroniser was enabled')
    grid = np.arange(0.0, 12.01, 0.5)
    print(f'{"cycles":>6} ' + ' '.join(f'{r["target"]:>7.0f}' for r in runs))
    for g in grid:
        vals = []
        for r in runs:
            i = np.searchsorted(r['cyc'], g)
            vals.append(f'{r["err"][i]:7.1f}' if i < len(r['cyc']) else f'{"":>7}')
        print(f'{g:6.1f} ' + ' '.join(vals))

    fig, axs = plt.subplots(1, 2, figsize=(14, 4.8), gridspec_kw={'width_ratios': [1.3, 1]})
    for k, r in enumerate(runs):
        sel = r['cyc'] >= -1.0
        c = f'C{k}'
        for a in axs:
            a.plot(r['cyc'][sel], r['err'][sel], '-', color=c, lw=1,
                   label=f'start {r["start"]:+.0f}°: lock {r["n_lock"]:.1f} cyc' if a is axs[0] else None)
            if r['i_lock'] is not None:
                a.plot(r['cyc'][r['i_lock']], r['err'][r['i_lock']], 'o', color=c, ms=6)
    axs[0].axvline(5.0, color='k', ls='--', lw=1, label='requirement: lock within 5 cycles')
    axs[0].axvline(0.0, color='0.5', lw=0.8)
    axs[0].set_ylim(-185, 185)
    axs[0].set_yticks(range(-180, 181, 45))
    axs[0].set_title('Wing-sync PLL lock (dots: lock flag set)')
    axs[1].axhspan(-2, 2, color='C2', alpha=0.15, label='$\\pm$2°')
    axs[1].set_ylim(-10, 10)
    axs[1].set_xlim(0, None)
    axs[1].set_title('zoom: steady phase error')
    for a in axs:
        a.set_xlabel('flapping cycles since the synchroniser was enabled [-]')
        a.set_ylabel('true phase error $\\psi_L-\\psi_R$ [deg]')
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc='upper right')
    fig.suptitle('Sim plant, mismatched motors (right: KV −4 %, friction +6 %, resistance +3 %), φ noise 0.5°, '
                 f'{tpll.RATE:.0f} Hz, throttle 0.8', fontsize=11)
    fig.tight_layout()
    savefig(fig, 'pll_lock.png')
    return runs


def main():
    t0 = time.time()
    print(f'report_control: load average {os.getloadavg()[0]:.2f}; figures -> {OUT.relative_to(ROOT)}/')
    control_moments()
    mixer_check()
    unit_models_glide_exit()
    servo_steps()
    servo_dihedral()
    pll_lock()
    print(f'\ndone in {time.time() - t0:.0f} s')


if __name__ == '__main__':
    main()
