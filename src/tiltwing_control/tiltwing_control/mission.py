"""The paper's exemplary mission (its Fig. 1) as a plan of phases, and its report (pure: no rclpy).

A phase asks the mode manager for a flight mode (as ``ros2 service call
mode_manager/set_mode`` would), waits until ``flight_mode`` reports it (up to ``timeout_s``),
then holds it for ``hold_s`` while the wrench demand (``control/wrench_command``) follows the
phase's piecewise-constant profile; glide phases also command a dihedral
(``glide/dihedral_command``) and may set the simulated wind (``sim`` parameter
``wind_mps``: on the rig the air must move for the wings to glide).

The report (``write_report``) is computed from what the mission client recorded on the
graph's topics: a CSV of the time series, a summary table (phase durations, energy proxy,
glide ratio, attitude error, PLL lock time) as Markdown and JSON, and PNG plots.

Units: SI throughout (s, N, N m, rad); degrees only in the report's text.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

IDLE, HOVER, DIRECTIONAL, GLIDE = 0, 1, 2, 3
MODE_NAMES = {IDLE: 'IDLE', HOVER: 'HOVER', DIRECTIONAL: 'DIRECTIONAL', GLIDE: 'GLIDE'}

#: Robot weight (Table I: 30 g), N: the collective thrust demand of the flapping phases.
WEIGHT_N = 0.03 * 9.80665


@dataclass(frozen=True)
class Segment:
    """A constant wrench demand for ``duration_s`` (force_z N; roll, pitch, yaw N m, REP-103)."""

    duration_s: float
    force_z_n: float
    roll_nm: float = 0.0
    pitch_nm: float = 0.0
    yaw_nm: float = 0.0

    @property
    def wrench(self) -> Tuple[float, float, float, float]:
        return (self.force_z_n, self.roll_nm, self.pitch_nm, self.yaw_nm)


@dataclass(frozen=True)
class Phase:
    name: str
    mode: int                              # requested at the start of the phase
    segments: Tuple[Segment, ...]          # wrench profile once the mode is reported
    timeout_s: float = 20.0                # for the mode to be reported, s (sim time)
    dihedral_rad: Optional[Tuple[float, float]] = None
    wind_mps: Optional[Tuple[float, float, float]] = None   # set on the sim at the phase start

    @property
    def hold_s(self) -> float:
        return float(sum(s.duration_s for s in self.segments))

    def wrench_at(self, t_in_phase_s: float) -> Tuple[float, float, float, float]:
        """Demand ``t_in_phase_s`` after the mode was reported (the last segment's after the end)."""
        acc = 0.0
        for s in self.segments:
            acc += s.duration_s
            if t_in_phase_s < acc:
                return s.wrench
        return self.segments[-1].wrench

    def __post_init__(self):
        if self.mode not in MODE_NAMES:
            raise ValueError(f'{self.name}: mode = {self.mode} outside the allowed values {sorted(MODE_NAMES)}')
        if not self.segments:
            raise ValueError(f'{self.name}: segments must not be empty')
        for s in self.segments:
            if not (math.isfinite(s.duration_s) and s.duration_s > 0.0):
                raise ValueError(f'{self.name}: segment duration_s = {s.duration_s} outside (0, inf)')
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0.0):
            raise ValueError(f'{self.name}: timeout_s = {self.timeout_s} outside (0, inf)')


def paper_mission(quick: bool = False, weight_n: float = WEIGHT_N,
                  glide_wind_mps: Tuple[float, float, float] = (-6.0, 0.0, 0.0),
                  glide_dihedral_rad: float = math.radians(5.0)) -> List[Phase]:
    """Take-off into hover, manoeuvres in hover, directional flight, glide, hover, landing.

    The manoeuvres are moment steps within the range the paper measured (its Fig.
    "controlmoments": roll +-11.3, pitch +-10.1, yaw about +-39 N mm); the glide runs in the
    paper's 6 m/s free stream (air toward -x: the robot flies forward). ``quick`` shortens
    every hold (CI's launch test) but the glide's, which the dihedral servo needs to settle."""
    k = 0.4 if quick else 1.0
    w = weight_n
    m = 0.003     # N m: a third of the measured roll/pitch range
    y = 0.010     # N m: a quarter of the yaw range
    return [
        Phase('take-off', HOVER, (Segment(2.0 * k, w),)),
        Phase('hover manoeuvres', HOVER, (
            Segment(1.0 * k, w, roll_nm=m), Segment(1.0 * k, w, roll_nm=-m),
            Segment(1.0 * k, w, pitch_nm=m), Segment(1.0 * k, w, pitch_nm=-m),
            Segment(1.0 * k, w, yaw_nm=y), Segment(1.0 * k, w, yaw_nm=-y), Segment(1.0 * k, w))),
        Phase('directional flight', DIRECTIONAL, (Segment(4.0 * k, w),)),
        Phase('hover', HOVER, (Segment(2.0 * k, w),)),
        Phase('glide', GLIDE, (Segment(max(4.0 * k, 3.0), 0.0),), dihedral_rad=(glide_dihedral_rad, glide_dihedral_rad),
              wind_mps=tuple(glide_wind_mps)),
        Phase('hover after glide', HOVER, (Segment(2.0 * k, w),), wind_mps=(0.0, 0.0, 0.0)),
        Phase('landing', IDLE, (Segment(1.0 * k, 0.0),)),
    ]


# ----------------------------------------------------------------------------- frames
def unit_to_body(vec_s: Sequence[float], side: int) -> np.ndarray:
    """A vector in a unit's frame S to base_link (docs/architecture.md): left (side 0)
    X_S = +y, Y_S = -x; right (side 1) X_S = -y, Y_S = +x; Z_S = z for both."""
    x, y, z = (float(v) for v in vec_s)
    return np.array([-y, x, z]) if side == 0 else np.array([y, -x, z])


# ----------------------------------------------------------------------------- records
@dataclass
class Record:
    """Time series the mission client collects (sim time, s)."""

    mode_t: List[float] = field(default_factory=list)
    mode: List[int] = field(default_factory=list)
    target: List[int] = field(default_factory=list)
    sync_t: List[float] = field(default_factory=list)
    phase_error_rad: List[float] = field(default_factory=list)
    locked: List[bool] = field(default_factory=list)
    joint_t: List[float] = field(default_factory=list)
    flap_rad: List[Tuple[float, float]] = field(default_factory=list)
    tilt_rad: List[Tuple[float, float]] = field(default_factory=list)
    motor_t: List[float] = field(default_factory=list)
    motor: List[Tuple[float, float]] = field(default_factory=list)
    tilt_cmd_t: List[float] = field(default_factory=list)
    tilt_cmd_rad: List[Tuple[float, float]] = field(default_factory=list)
    wrench_t: List[float] = field(default_factory=list)
    force_body_n: List[Tuple[float, ...]] = field(default_factory=list)   # left xyz, right xyz
    odom_t: List[float] = field(default_factory=list)
    position_m: List[Tuple[float, float, float]] = field(default_factory=list)
    tilt_from_level_rad: List[float] = field(default_factory=list)
    demand_t: List[float] = field(default_factory=list)
    demand: List[Tuple[float, float, float, float]] = field(default_factory=list)

    def arrays(self) -> Dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in asdict(self).items()}

    def snapshot(self) -> 'Record':
        """A copy (the recording threads keep appending to the original)."""
        return Record(**{k: list(getattr(self, k)) for k in self.__dataclass_fields__})


@dataclass
class PhaseLog:
    name: str
    mode: int
    start_s: float                    # request sent
    reported_s: Optional[float]       # flight_mode reported the mode (None: timed out)
    end_s: float
    accepted: bool
    reason: str


def _mask(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return (t >= a) & (t < b)


def _zoh_integral(t: np.ndarray, y: np.ndarray, a: float, b: float) -> float:
    """Integral over [a, b] of commands y[i] that hold from t[i] until t[i + 1] (t sorted)."""
    if t.size == 0 or b <= a:
        return 0.0
    starts = np.clip(t, a, b)
    ends = np.clip(np.append(t[1:], max(b, t[-1])), a, b)
    return float(np.sum(y * (ends - starts)))


def phase_summary(rec: Record, phases: Sequence[PhaseLog]) -> List[dict]:
    """One row per phase: durations, energy proxy, mean thrust, glide ratio, attitude, lock."""
    a = rec.arrays()
    rows = []
    for p in phases:
        t0, t1 = p.start_s, p.end_s
        row = {'phase': p.name, 'mode': MODE_NAMES[p.mode], 'accepted': p.accepted,
               'duration_s': round(t1 - t0, 3),
               'transition_s': None if p.reported_s is None else round(p.reported_s - t0, 3)}
        # Energy proxy: integral of the squared motor commands (at a fixed speed/voltage
        # ratio the drive's electrical power scales with u^2), both motors, throttle^2 s.
        mt = a['motor_t']
        row['energy_proxy_u2_s'] = (round(_zoh_integral(mt, np.sum(np.square(a['motor'].reshape(-1, 2)), axis=1), t0, t1), 4)
                                    if mt.size else None)
        # Forces from the load cell / model (sim only): mean of both units in base_link.
        wt = a['wrench_t']
        sel = _mask(wt, p.reported_s if p.reported_s is not None else t0, t1) if wt.size else np.zeros(0, bool)
        if np.any(sel):
            f = a['force_body_n'].reshape(-1, 6)[sel]
            total = f[:, :3] + f[:, 3:]
            mean = total.mean(axis=0)
            row['mean_force_body_n'] = [round(float(v), 4) for v in mean]
            if p.mode == GLIDE:
                lift, drag = float(mean[2]), float(-mean[0])
                row['glide_ratio'] = round(lift / drag, 2) if drag > 1e-6 else None
        else:
            row['mean_force_body_n'] = None
        if 'glide_ratio' not in row:
            row['glide_ratio'] = None
        ot = a['odom_t']
        sel = _mask(ot, t0, t1) if ot.size else np.zeros(0, bool)
        row['max_tilt_from_level_deg'] = (round(float(np.degrees(a['tilt_from_level_rad'][sel].max())), 2)
                                          if np.any(sel) else None)
        # PLL: time from the request to the first locked status (flapping phases).
        st = a['sync_t']
        if p.mode in (HOVER, DIRECTIONAL) and st.size:
            idx = np.flatnonzero((st >= t0) & (st < t1) & a['locked'].astype(bool))
            row['pll_locked_after_s'] = round(float(st[idx[0]] - t0), 3) if idx.size else None
            sel = (st >= (p.reported_s if p.reported_s is not None else t1)) & (st < t1)
            row['phase_error_rms_deg'] = (round(float(np.degrees(np.sqrt(np.mean(np.square(a['phase_error_rad'][sel]))))), 2)
                                          if np.any(sel) else None)
        else:
            row['pll_locked_after_s'] = None
            row['phase_error_rms_deg'] = None
        rows.append(row)
    return rows


def dihedral_reached(rec: Record, phase: PhaseLog, setpoint_rad: Sequence[float],
                     window_s: float = 0.5) -> Optional[Tuple[float, float]]:
    """Mean |dihedral - setpoint| of each wing (rad) over the last ``window_s`` of the glide
    hold (reached: where the servo ended), the dihedral computed from the measured flapping angle and tilt
    (``dihedral.dihedral_for_flap_angle``); None without samples."""
    from .dihedral import dihedral_for_flap_angle
    a = rec.arrays()
    jt = a['joint_t']
    if phase.reported_s is None or jt.size == 0:
        return None
    sel = _mask(jt, max(phase.reported_s, phase.end_s - window_s), phase.end_s)
    if not np.any(sel):
        return None
    flap = a['flap_rad'].reshape(-1, 2)[sel]
    tilt = a['tilt_rad'].reshape(-1, 2)[sel]
    dihedral = np.vectorize(dihedral_for_flap_angle)
    return tuple(float(np.mean(np.abs(dihedral(flap[:, k], tilt[:, k]) - setpoint_rad[k]))) for k in (0, 1))


# ----------------------------------------------------------------------------- report
def summary_markdown(rows: Sequence[dict], notes: Sequence[str] = ()) -> str:
    head = ('| phase | mode | accepted | duration s | mode reported after s | PLL locked after s | '
            'phase error RMS deg | energy proxy u^2 s | mean force (x, y, z) N | glide ratio | max tilt deg |')
    lines = ['# Mission summary', '', head, '|' + '---|' * 11]

    def f(v):
        return '-' if v is None else (', '.join(f'{x:+.3f}' for x in v) if isinstance(v, list) else str(v))
    for r in rows:
        lines.append('| ' + ' | '.join(f(r[k]) for k in (
            'phase', 'mode', 'accepted', 'duration_s', 'transition_s', 'pll_locked_after_s',
            'phase_error_rms_deg', 'energy_proxy_u2_s', 'mean_force_body_n', 'glide_ratio',
            'max_tilt_from_level_deg')) + ' |')
    if notes:
        lines += [''] + [f'* {n}' for n in notes]
    return '\n'.join(lines) + '\n'


def write_csv(rec: Record, path: Path) -> None:
    """All channels on one time axis (each row one sample of one channel; empty elsewhere)."""
    a = rec.arrays()
    chans = [('flight_mode', 'mode_t', ['mode', 'target']),
             ('wing_sync', 'sync_t', ['phase_error_rad', 'locked']),
             ('joint_states', 'joint_t', ['flap_rad', 'tilt_rad']),
             ('motor_command', 'motor_t', ['motor']),
             ('tilt_command', 'tilt_cmd_t', ['tilt_cmd_rad']),
             ('wing_wrench', 'wrench_t', ['force_body_n']),
             ('odom', 'odom_t', ['position_m', 'tilt_from_level_rad']),
             ('wrench_command', 'demand_t', ['demand'])]
    cols = {'flap_rad': ['flap_left_rad', 'flap_right_rad'], 'tilt_rad': ['tilt_left_rad', 'tilt_right_rad'],
            'motor': ['motor_left', 'motor_right'], 'tilt_cmd_rad': ['tilt_cmd_left_rad', 'tilt_cmd_right_rad'],
            'force_body_n': ['left_fx_n', 'left_fy_n', 'left_fz_n', 'right_fx_n', 'right_fy_n', 'right_fz_n'],
            'position_m': ['x_m', 'y_m', 'z_m'],
            'demand': ['demand_force_z_n', 'demand_roll_nm', 'demand_pitch_nm', 'demand_yaw_nm']}
    header = ['t_s', 'channel']
    for _, _, keys in chans:
        for k in keys:
            header += cols.get(k, [k])
    rows = []
    for name, tkey, keys in chans:
        t = a[tkey]
        for i in range(t.size):
            row = {'t_s': f'{t[i]:.4f}', 'channel': name}
            for k in keys:
                v = np.atleast_1d(a[k].reshape(t.size, -1)[i])
                for c, x in zip(cols.get(k, [k]), v):
                    row[c] = f'{x:.6g}'
            rows.append(row)
    rows.sort(key=lambda r: float(r['t_s']))
    with path.open('w', newline='') as fh:
        w = csv.DictWriter(fh, fieldnames=header)
        w.writeheader()
        w.writerows(rows)


def plot(rec: Record, phases: Sequence[PhaseLog], out: Path) -> List[Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    a = rec.arrays()
    paths = []

    def shade(ax):
        for i, p in enumerate(phases):
            ax.axvspan(p.start_s, p.end_s, color=('0.93' if i % 2 else '0.97'), zorder=0)
            ax.text(p.start_s, 1.0, p.name, transform=ax.get_xaxis_transform(), fontsize=6, va='bottom', rotation=20)

    def legend(ax):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)

    def left_right(ax, t, values, step=False, lw=0.6, names=('left', 'right')):
        if t.size:
            v = values.reshape(t.size, 2)
            for k in (0, 1):
                if step:
                    ax.step(t, v[:, k], where='post', lw=lw, label=names[k])
                else:
                    ax.plot(t, v[:, k], lw=lw, label=names[k])

    def save(fig, name):
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    fig, ax = plt.subplots(figsize=(9, 2.6))
    if a['mode_t'].size:
        ax.step(a['mode_t'], a['mode'], where='post', label='mode')
        ax.step(a['mode_t'], a['target'], where='post', ls='--', label='target_mode')
    ax.set_yticks(list(MODE_NAMES), list(MODE_NAMES.values()))
    ax.set_xlabel('sim time [s]')
    legend(ax)
    shade(ax)
    save(fig, 'mode_timeline.png')

    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    left_right(axs[0], a['joint_t'], np.degrees(a['flap_rad']), lw=0.5, names=('left phi', 'right phi'))
    axs[0].set_ylabel('flapping angle [deg]')
    legend(axs[0])
    if a['sync_t'].size:
        axs[1].plot(a['sync_t'], np.degrees(a['phase_error_rad']), lw=0.8, label='phase error')
        axs[1].fill_between(a['sync_t'], -5, 5, where=a['locked'].astype(bool), color='g', alpha=0.15, label='locked')
    axs[1].set_ylabel('phase error [deg]')
    axs[1].set_xlabel('sim time [s]')
    legend(axs[1])
    for ax in axs:
        shade(ax)
    save(fig, 'wings.png')

    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    left_right(axs[0], a['motor_t'], a['motor'], step=True)
    axs[0].set_ylabel('motor command [-1, 1]')
    legend(axs[0])
    left_right(axs[1], a['tilt_cmd_t'], np.degrees(a['tilt_cmd_rad']), step=True, lw=1.5)
    axs[1].set_ylabel('tilt command [deg]')
    axs[1].set_xlabel('sim time [s]')
    legend(axs[1])
    for ax in axs:
        shade(ax)
    save(fig, 'commands.png')

    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    if a['wrench_t'].size:
        f = a['force_body_n'].reshape(-1, 6)
        for k, side in ((0, 'left'), (1, 'right')):
            axs[k].plot(a['wrench_t'], f[:, 3 * k + 0], lw=0.3, label='F_x')
            axs[k].plot(a['wrench_t'], f[:, 3 * k + 1], lw=0.3, label='F_y')
            axs[k].plot(a['wrench_t'], f[:, 3 * k + 2], lw=0.3, label='F_z')
            axs[k].set_ylabel(f'{side} unit [N, base_link]')
            legend(axs[k])
    axs[1].set_xlabel('sim time [s]')
    for ax in axs:
        shade(ax)
    save(fig, 'forces.png')

    fig, axs = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    if a['odom_t'].size:
        pos = a['position_m'].reshape(-1, 3)
        for k, lab in enumerate('xyz'):
            axs[0].plot(a['odom_t'], pos[:, k], label=lab)
        axs[1].plot(a['odom_t'], np.degrees(a['tilt_from_level_rad']), label='tilt from level')
    axs[0].set_ylabel('position [m, odom]')
    axs[1].set_ylabel('attitude [deg]')
    axs[1].set_xlabel('sim time [s]')
    for ax in axs:
        legend(ax)
        shade(ax)
    save(fig, 'trajectory_attitude.png')
    return paths


def write_report(rec: Record, phases: Sequence[PhaseLog], out: Path, notes: Sequence[str] = ()) -> List[Path]:
    out.mkdir(parents=True, exist_ok=True)
    rows = phase_summary(rec, phases)
    (out / 'summary.json').write_text(json.dumps({'phases': rows, 'notes': list(notes),
                                                  'log': [asdict(p) for p in phases]}, indent=1))
    md = summary_markdown(rows, notes)
    (out / 'summary.md').write_text(md)
    write_csv(rec, out / 'timeseries.csv')
    return [out / 'summary.md', out / 'summary.json', out / 'timeseries.csv', *plot(rec, phases, out)]
