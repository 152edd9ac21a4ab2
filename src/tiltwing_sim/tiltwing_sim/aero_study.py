"""aero_study: cycle-averaged aerodynamics of one propulsion unit (the left unit), no ROS graph.

Examples::

    aero_study --frequency-hz 10 --amplitude-deg 190 --pitch-limit-deg 40 --json
    aero_study --motor dc --throttle 0.9 --tilt-deg 30 --terms
    aero_study --sweep tilt --sweep throttle --sweep pitch-limit --cycle-plot --plot-dir docs/img

Forces and torques are in the unit's frame S (architecture.md): X_S outboard,
Z_S along the untilted flapping axis; torques about the centre of rotation.
``--wind-mps`` is the air velocity in base_link (one number: x only); the
paper's 6 m/s fan / forward flight is ``--wind-mps -6``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys

import numpy as np

from . import study
from .aero import TERMS
from .params import SimParams

DEFAULT_STUDY_DT_S = 0.5e-3   # accuracy default of the study (sim_model.md convergence)


def _params(a) -> SimParams:
    flat = {'motor_model': a.motor, 'dt_s': a.dt_s, 'wing.n_elements': a.elements,
            'mechanism.amplitude_rad': math.radians(a.amplitude_deg),
            'wing.pitch_limit_rad': math.radians(a.pitch_limit_deg)}
    if a.motor == 'ideal':
        flat['ideal_frequency_hz'] = a.frequency_hz
    return SimParams.from_flat(flat)


def _wind(a):
    w = a.wind_mps
    if len(w) == 1:
        return (w[0], 0.0, 0.0)
    if len(w) == 3:
        return tuple(w)
    raise SystemExit('--wind-mps takes 1 or 3 numbers')


def _cmd(a) -> float:
    return a.throttle if a.motor == 'dc' else 1.0


def _fmt_vec(v, scale=1.0, fmt='{:+9.4f}'):
    return ' '.join(fmt.format(x * scale) for x in v)


def _print_result(r: study.RigResult, a):
    f, t = r.force(0), r.torque(0)
    print(f'propulsion unit (left, frame S): motor={a.motor} '
          + (f'throttle={a.throttle:.2f}' if a.motor == 'dc' else f'f_ideal={a.frequency_hz:g} Hz')
          + f' amplitude={a.amplitude_deg:g} deg pitch_limit={a.pitch_limit_deg:g} deg tilt={a.tilt_deg:g} deg'
          f' wind={_wind(a)} m/s  dt={a.dt_s * 1e3:g} ms n={a.elements}')
    print(f'  flapping frequency   {r.frequency_hz[0]:.3f} Hz   (cycles averaged {r.cycles}, periodicity {r.periodicity:.1e})')
    print(f'  mean force  [N]      x y z: {_fmt_vec(f)}    |F| {np.linalg.norm(f):.4f} N = {np.linalg.norm(f) / study.N_PER_GF:.1f} gf')
    print(f'  mean torque [N mm]   x y z: {_fmt_vec(t, 1e3, "{:+9.3f}")}')
    print(f'  vectored thrust F_T  {study.thrust_vector(r):.4f} N   lift F_z {f[2] / study.N_PER_GF:.1f} gf')
    label = 'electrical' if a.motor == 'dc' else 'crank'
    print(f'  mean {label} power {r.mean_power_w[0]:.2f} W' + (f'  ({r.mean_power_w[0] / max(f[2] / study.N_PER_GF, 1e-9):.3f} W/gf)' if f[2] > 0 else ''))
    hs = r.half_stroke
    print(f'  down/upstroke        {hs["down_duration_s"] * 1e3:.2f} / {hs["up_duration_s"] * 1e3:.2f} ms,'
          f' F_z {hs["down_mean_wrench"][2]:.4f} / {hs["up_mean_wrench"][2]:.4f} N')
    if r.mean_terms:
        print('  per term [N]:                   F_x       F_y       F_z   [N mm] T_x       T_y       T_z')
        for name in TERMS:
            w = r.mean_terms[name][0]
            print(f'    {name:12s}          {_fmt_vec(w[:3])}   {_fmt_vec(w[3:], 1e3, "{:+9.3f}")}')
    v = r.validity
    print(f'  quasi-steady validity: min tip gap {v["min_tip_gap_m"] * 1e3:.1f} mm, tips within one chord '
          f'{100 * v["clap_fraction"]:.1f} % of the cycle (clap-and-fling not modelled),'
          f' {100 * v["wake_capture_fraction"]:.1f} % in the wake-capture window after reversal')


def _plot_cycle(r: study.RigResult, path: str):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    tr = r.trace
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax = axes[0]
    W = tr['wrench']
    ax.plot(tr['t_norm'], W[:, 0, 2], 'C0', lw=2, label='$F_z$ (lift)')
    ax.plot(tr['t_norm'], W[:, 0, 0], 'C2', label='$F_x$')
    ax.plot(tr['t_norm'], W[:, 0, 1], 'C3', label='$F_y$')
    ax.axhline(r.force(0)[2], color='C0', ls='--', lw=1, label=f'mean $F_z$ = {r.force(0)[2]:.3f} N')
    ax.set_ylabel('force in frame S [N]')
    ax.legend(loc='upper right', fontsize=8)
    ax2 = ax.twinx()
    ax2.plot(tr['t_norm'], np.degrees(tr['phi_rad']), color='orange', lw=1.5)
    ax2.set_ylabel(r'flapping angle $\phi$ [deg]', color='orange')
    ax = axes[1]
    if W.shape[1] > 1:
        for j, name in enumerate(TERMS):
            ax.plot(tr['t_norm'], W[:, j + 1, 2], label=name)
        ax.plot(tr['t_norm'], W[:, 0, 2], 'k', lw=1, label='total')
        ax.legend(fontsize=8, ncol=3)
    ax.set_ylabel('$F_z$ per term [N]')
    ax.set_xlabel('t / T (cycle starts at mid-downstroke)')
    fig.suptitle('Force over one flapping cycle (left unit)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _sweep(kind: str, a, plot_dir):
    p = _params(a)
    wind = _wind(a)
    kw = dict(wind_mps=wind, settle_cycles=a.settle, average_cycles=a.cycles)
    rows = []
    if kind == 'tilt':
        xs = list(range(-90, 91, 15))
        res = [study.run_rig(p, _cmd(a), math.radians(b), **kw) for b in xs]
        xlabel = r'tilt $\beta$ [deg]'
    elif kind == 'pitch-limit':
        xs = [35, 40, 45, 50, 55]
        res = [study.run_rig(dataclasses.replace(p, wing=dataclasses.replace(p.wing, pitch_limit_rad=math.radians(x))),
                             _cmd(a), math.radians(a.tilt_deg), **kw) for x in xs]
        xlabel = r'pitch limit $\theta_{max}$ [deg]'
    elif kind == 'throttle':
        xs = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
        q = dataclasses.replace(p, motor_model='dc')
        res = [study.run_rig(q, x, math.radians(a.tilt_deg), **kw) for x in xs]
        xlabel = 'throttle [-]'
    else:
        raise SystemExit(f'unknown sweep {kind}')
    print(f'\nsweep {kind}: {"x":>6s}  f[Hz]   F_x[N]   F_y[N]   F_z[N]   F_T[N]  T_x[Nmm] T_y[Nmm] T_z[Nmm]  P[W]')
    for x, r in zip(xs, res):
        f, t = r.force(0), r.torque(0) * 1e3
        rows.append({'x': x, **r.as_json(), 'thrust_n': study.thrust_vector(r), 'power_w': float(r.mean_power_w[0])})
        print(f'  {x:>18g}  {r.frequency_hz[0]:6.2f} {f[0]:+8.4f} {f[1]:+8.4f} {f[2]:+8.4f} {study.thrust_vector(r):8.4f}'
              f' {t[0]:+8.2f} {t[1]:+8.2f} {t[2]:+8.2f} {r.mean_power_w[0]:6.2f}')
    _print_sweep_summary(kind, xs, res)
    if plot_dir:
        _plot_sweep(kind, xs, res, xlabel, os.path.join(plot_dir, f'sweep_{kind}.png'))
    return rows


def _print_sweep_summary(kind, xs, res):
    """The paper's claims about each sweep, as numbers (validation table of sim_model.md)."""
    F = np.array([r.force(0) for r in res])
    if kind == 'tilt':
        b = np.radians(xs)
        T = np.array([study.thrust_vector(r) for r in res])
        c, s_ = np.abs(np.cos(b)) > 0.2, np.abs(np.sin(b)) > 0.2      # ratios where the reference is not ~0
        rz, ry = F[c, 2] / (T[c] * np.cos(b[c])), F[s_, 1] / (-T[s_] * np.sin(b[s_]))
        print(f'  thrust F_T {T.min():.4f}..{T.max():.4f} N (+-{50 * (T.max() - T.min()) / T.mean():.2f} %);'
              f' F_z/(F_T cos b) {rz.min():.3f}..{rz.max():.3f}; F_y/(-F_T sin b) {ry.min():.3f}..{ry.max():.3f}')
    elif kind == 'throttle':
        u, lift = np.array(xs, dtype=float), F[:, 2]
        f = np.array([r.frequency_hz[0] for r in res])
        fit = np.polyfit(u, lift, 1)
        r2 = 1 - np.sum((np.polyval(fit, u) - lift) ** 2) / np.sum((lift - lift.mean()) ** 2)
        k = np.sum(lift * f ** 2) / np.sum(f ** 4)
        print(f'  lift vs throttle: linear fit R^2 = {r2:.4f}; lift vs frequency: k f^2 with k = {k * 1e3:.3f} mN/Hz^2,'
              f' largest deviation {100 * np.max(np.abs(lift / (k * f ** 2) - 1)):.1f} %')


def _plot_sweep(kind, xs, res, xlabel, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    F = np.array([r.force(0) for r in res])
    T = np.array([r.torque(0) for r in res]) * 1e3
    fr = np.array([r.frequency_hz[0] for r in res])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    if kind == 'tilt':
        FT = np.hypot(F[:, 1], F[:, 2])
        for i, n in enumerate('xyz'):
            ax.plot(xs, F[:, i], 'o-', label=f'$F_{n}$')
        ax.plot(xs, FT, 'k--', label='$F_T$')
        ax.set_ylabel('mean force in S [N]')
        axes[1].plot(xs, T[:, 0], 'o-', label='$T_x$')
        axes[1].plot(xs, T[:, 1], 'o-', label='$T_y$')
        axes[1].plot(xs, T[:, 2], 'o-', label='$T_z$')
        axes[1].set_ylabel('mean torque in S [N mm]')
        axes[1].set_xlabel(xlabel)
        axes[1].legend()
    elif kind == 'throttle':
        ax.plot(xs, F[:, 2], 'o-', label='$F_z$')
        ax.set_ylabel('mean lift $F_z$ [N]')
        axes[1].plot(fr, F[:, 2], 'o-')
        axes[1].set_xlabel('flapping frequency [Hz]')
        axes[1].set_ylabel('mean lift $F_z$ [N]')
    else:
        ax.plot(xs, F[:, 2], 'o-', label='$F_z$')
        ax.set_ylabel('mean lift $F_z$ [N]')
        P = np.array([r.mean_power_w[0] for r in res])
        axes[1].plot(xs, P / (F[:, 2] / study.N_PER_GF), 'o-')
        axes[1].set_xlabel(xlabel)
        axes[1].set_ylabel('power per lift [W/gf]')
    ax.set_xlabel(xlabel)
    ax.legend()
    ax.grid(alpha=0.3)
    axes[1].grid(alpha=0.3)
    fig.suptitle(f'{kind} sweep (left unit, simulated rig)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog='aero_study', description=__doc__.split('\n\n')[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--frequency-hz', type=float, default=10.0, help='ideal drive flapping frequency (default 10)')
    ap.add_argument('--amplitude-deg', type=float, default=190.0, help='peak-to-peak flapping amplitude (default 190)')
    ap.add_argument('--pitch-limit-deg', type=float, default=40.0, help='passive pitch stop theta_max (default 40)')
    ap.add_argument('--tilt-deg', type=float, default=0.0, help='stroke-plane tilt beta (default 0 = hover)')
    ap.add_argument('--wind-mps', type=float, nargs='+', default=[0.0], help='air velocity in base_link, 1 (x) or 3 values')
    ap.add_argument('--motor', choices=('ideal', 'dc'), default='ideal', help='drive model (default ideal, as the paper\'s multibody model)')
    ap.add_argument('--throttle', type=float, default=0.9, help='dc motor command in (deadband, 1] (default 0.9)')
    ap.add_argument('--dt-s', type=float, default=DEFAULT_STUDY_DT_S, help=f'integration step (default {DEFAULT_STUDY_DT_S})')
    ap.add_argument('--elements', type=int, default=SimParams().wing.n_elements, help='blade elements per wing')
    ap.add_argument('--settle', type=int, default=4, help='crank cycles discarded before averaging')
    ap.add_argument('--cycles', type=int, default=5, help='crank cycles averaged')
    ap.add_argument('--terms', action='store_true', help='also print the mean of each aerodynamic term')
    ap.add_argument('--json', action='store_true', help='print one JSON object (mean_force_n, mean_torque_nm, frequency_hz)')
    ap.add_argument('--sweep', action='append', choices=('tilt', 'pitch-limit', 'throttle'), default=[],
                    help='run a sweep of the paper (repeatable); tables, and PNGs with --plot-dir')
    ap.add_argument('--cycle-plot', action='store_true', help='write cycle_<motor>.png (force over one cycle with phi) into --plot-dir')
    ap.add_argument('--plot-dir', default=None, help='directory for PNG figures')
    ap.add_argument('--convergence', action='store_true',
                    help='print the convergence study (dt halved, elements doubled) at --dt-s and --elements')
    ap.add_argument('--glide', action='store_true', help='print the glide table (tilt 25..50 deg, 6 m/s head wind)')
    ap.add_argument('--free-convergence', action='store_true',
                    help='print the free body\'s momentum after a 0.2 s zero-g spin-up against the step')
    return ap


def _print_convergence(a):
    rows = study.convergence_study(a.dt_s, a.elements)
    print(f'convergence from dt = {a.dt_s * 1e3:g} ms, n = {a.elements} (left unit, frame S; changes relative to |F|, |T|)')
    print(f'  {"case":40s} {"F_z [N]":>8s} {"|F| [N]":>8s} | {"dt/2: dF":>9s} {"dT":>7s} {"df":>7s} | {"2n: dF":>9s} {"dT":>7s}')
    for r in rows:
        b, h, d = r['base'], r['half_dt'], r['double_n']
        print(f'  {r["case"]:40s} {b.force(0)[2]:8.4f} {np.linalg.norm(b.force(0)):8.4f} |'
              f' {100 * h["force"]:8.3f}% {100 * h["torque"]:6.3f}% {100 * h["frequency"]:6.3f}% |'
              f' {100 * d["force"]:8.3f}% {100 * d["torque"]:6.3f}%')
        print(f'  {"":40s} per component dt/2: dF/|F| x y z = '
              + ' '.join(f'{100 * v:+.3f}%' for v in h['force_xyz']))


def _print_free_convergence():
    print('free body, zero g, step to 0.85 from the parked wings: momentum after 0.2 s (odom), change against the finest step')
    for dt, P, L, dP, dL in study.free_flight_convergence():
        print(f'  dt {dt * 1e3:6.3f} ms  P [N s] {P[0]:+.5f} {P[1]:+.5f} {P[2]:+.5f}  L [mN m s] {1e3 * L[0]:+.4f} {1e3 * L[1]:+.4f}'
              f' {1e3 * L[2]:+.4f}   dP {100 * dP:5.2f} %  dL {100 * dL:5.2f} %')


def _print_glide(a):
    p = _params(a)
    print(f'glide: left unit, 6 m/s head wind, wing held at phi_0, theta_max = {a.pitch_limit_deg:g} deg')
    print(f'  {"tilt":>5s} {"AoA":>5s} {"lift[N]":>8s} {"drag[N]":>8s} {"result.[N]":>10s} {"mass(2w)[g]":>11s} {"gamma":>6s} {"L/D":>5s} {"pitch":>6s}')
    for g in study.glide_sweep(p):
        print(f'  {math.degrees(g.tilt_rad):5.0f} {math.degrees(g.aoa_rad):5.0f} {g.lift_n:8.3f} {g.drag_n:8.3f} {g.resultant_n:10.3f}'
              f' {1e3 * g.supported_mass_kg():11.1f} {math.degrees(g.glide_angle_rad):6.1f} {g.glide_ratio:5.2f} {math.degrees(g.pitch_rad):6.1f}')


def main(argv=None):
    a = build_parser().parse_args(argv)
    if a.motor == 'dc' and '--frequency-hz' in (argv if argv is not None else sys.argv[1:]):
        raise SystemExit('--frequency-hz applies to --motor ideal; the dc motor frequency follows from --throttle')
    for flag, value, lo, hi in (('--tilt-deg', a.tilt_deg, -90.0, 90.0),
                                ('--throttle', a.throttle, -1.0, 1.0),
                                ('--settle', a.settle, 0, 1000), ('--cycles', a.cycles, 1, 1000)):
        if not (lo <= value <= hi):  # also refuses NaN
            raise SystemExit(f'aero_study: {flag} = {value:g} is out of range; allowed [{lo:g}, {hi:g}]')
    try:
        p = _params(a)
    except ValueError as e:
        raise SystemExit(f'aero_study: {e}')
    if a.plot_dir:
        os.makedirs(a.plot_dir, exist_ok=True)
    if a.cycle_plot and not a.plot_dir:
        raise SystemExit('--cycle-plot needs --plot-dir')
    if a.convergence:
        _print_convergence(a)
        return 0
    if a.glide:
        _print_glide(a)
        return 0
    if a.free_convergence:
        _print_free_convergence()
        return 0
    need_terms = a.terms or a.cycle_plot
    r = study.run_rig(p, _cmd(a), math.radians(a.tilt_deg), _wind(a), settle_cycles=a.settle,
                      average_cycles=a.cycles, terms=need_terms, trace=a.cycle_plot)
    sweeps = {}
    if a.json:
        out = r.as_json()
        for kind in a.sweep:
            sweeps[kind] = _sweep_quiet(kind, a)
        if sweeps:
            out['sweeps'] = sweeps
        print(json.dumps(out))
    else:
        _print_result(r, a)
        for kind in a.sweep:
            _sweep(kind, a, a.plot_dir)
    if a.cycle_plot:
        _plot_cycle(r, os.path.join(a.plot_dir, f'cycle_{a.motor}.png'))
    return 0


def _sweep_quiet(kind, a):
    import contextlib
    import io
    with contextlib.redirect_stdout(io.StringIO()):
        return _sweep(kind, a, a.plot_dir)


if __name__ == '__main__':
    sys.exit(main())
