"""The paper's rig experiments as data: schedules, window statistics, reports (no rclpy).

`rig_experiments` (the ROS client) feeds samples received over DDS into these classes;
everything it computes and writes is here, so it is unit-tested without a graph.
Paper figures quoted for comparison (single propulsion unit, 90 % throttle unless noted):
lift 0.207 N and 10.5 Hz at 100 % throttle (throttle test), vectored thrust 0.182 N
constant over β = −90°…+90° with F_z ≈ T cos β, F_y ≈ −T sin β (tilt test).
"""
from dataclasses import dataclass, field
import csv
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

PAPER_FULL_THROTTLE_LIFT_N = 0.207
PAPER_FULL_THROTTLE_FREQUENCY_HZ = 10.5
PAPER_TILT_THRUST_N = 0.182


@dataclass(frozen=True)
class Setting:
    """One steady operating point: hold the commands, settle, then measure."""

    experiment: str          # 'throttle' or 'tilt'
    throttle: float          # motor command of the measured (left) unit, [0, 1]
    tilt_rad: float          # stroke-plane tilt β of the measured unit
    settle_s: float
    measure_s: float


def schedule(throttles: Sequence[float] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
             tilts_deg: Sequence[float] = tuple(range(-90, 91, 15)),
             tilt_throttle: float = 0.9, settle_s: float = 1.5, measure_s: float = 3.0) -> List[Setting]:
    """The paper's two series: throttle 50..100 % at β = 0, then β = −90..90° at 90 %."""
    out = [Setting('throttle', float(u), 0.0, settle_s, measure_s) for u in throttles]
    out += [Setting('tilt', float(tilt_throttle), math.radians(b), settle_s, measure_s) for b in tilts_deg]
    return out


def upcrossings_s(t_s: np.ndarray, phi_rad: np.ndarray) -> np.ndarray:
    """Instants (s) at which φ crosses its mid-stroke value upward (linear interpolation)."""
    t_s, phi = np.asarray(t_s, float), np.asarray(phi_rad, float)
    if phi.size < 4:
        return np.empty(0)
    centred = phi - 0.5 * (phi.max() + phi.min())
    up = np.flatnonzero((centred[:-1] < 0.0) & (centred[1:] >= 0.0))
    a, b = centred[up], centred[up + 1]
    return t_s[up] + (t_s[up + 1] - t_s[up]) * (-a / (b - a))


def flapping_frequency_hz(t_s: np.ndarray, phi_rad: np.ndarray) -> float:
    """Mean flapping frequency from upward mid-stroke crossings of φ (NaN if < 2 cycles)."""
    tc = upcrossings_s(t_s, phi_rad)
    if tc.size < 2:
        return float('nan')
    return float((tc.size - 1) / (tc[-1] - tc[0]))


@dataclass
class Window:
    """Samples collected during one setting's measurement window."""

    setting: Setting
    t_s: List[float] = field(default_factory=list)
    wrench: List[List[float]] = field(default_factory=list)   # [Fx, Fy, Fz, Tx, Ty, Tz] in S
    phi_t_s: List[float] = field(default_factory=list)
    phi_rad: List[float] = field(default_factory=list)

    def result(self) -> Dict[str, float]:
        w = np.asarray(self.wrench, float).reshape(-1, 6)
        if w.shape[0] == 0:
            raise ValueError(f'no wrench samples received for {self.setting}')
        # Average over whole flapping cycles only: a partial cycle biases the mean.
        tc = upcrossings_s(np.asarray(self.phi_t_s), np.asarray(self.phi_rad))
        t = np.asarray(self.t_s, float)
        whole = np.zeros(0, bool)
        if tc.size >= 2 and t.size == w.shape[0]:
            whole = (t >= tc[0]) & (t < tc[-1])
        cycles = int(tc.size - 1) if whole.any() else 0
        if cycles:
            w = w[whole]
        mean = w.mean(axis=0)
        fx, fy, fz = mean[:3]
        return {
            'experiment': self.setting.experiment,
            'throttle': self.setting.throttle,
            'tilt_deg': math.degrees(self.setting.tilt_rad),
            'frequency_hz': flapping_frequency_hz(np.asarray(self.phi_t_s), np.asarray(self.phi_rad)),
            'fx_n': fx, 'fy_n': fy, 'fz_n': fz,
            'tx_nm': mean[3], 'ty_nm': mean[4], 'tz_nm': mean[5],
            'thrust_n': math.sqrt(fy * fy + fz * fz),
            'samples': int(w.shape[0]),
            'phi_samples': len(self.phi_rad),
            'cycles': cycles,
        }


COLUMNS = ['experiment', 'throttle', 'tilt_deg', 'frequency_hz', 'fx_n', 'fy_n', 'fz_n',
           'tx_nm', 'ty_nm', 'tz_nm', 'thrust_n', 'samples', 'phi_samples', 'cycles']


def write_csv(rows: List[Dict[str, float]], path: Path):
    with open(path, 'w', newline='') as f:
        wr = csv.DictWriter(f, fieldnames=COLUMNS)
        wr.writeheader()
        for r in rows:
            wr.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in r.items()})


def summary_markdown(rows: List[Dict[str, float]]) -> str:
    """Tables of cycle-averaged forces (N, N·mm) with the paper's figures beside them."""
    thr = [r for r in rows if r['experiment'] == 'throttle']
    tilt = [r for r in rows if r['experiment'] == 'tilt']
    lines = ['# Rig experiments (simulated plant, over ROS)', '',
             'Cycle-averaged loads of the left propulsion unit in its frame S '
             '(docs/architecture.md), averaged over the whole flapping cycles of each '
             'measurement window.', '',
             '## Throttle series (β = 0)', '',
             '| throttle | f (Hz) | F_x (N) | F_y (N) | F_z lift (N) | T_x (N·mm) | T_y (N·mm) | T_z (N·mm) |',
             '|---:|---:|---:|---:|---:|---:|---:|---:|']
    for r in thr:
        lines.append(f"| {r['throttle'] * 100:.0f} % | {r['frequency_hz']:.2f} | {r['fx_n']:+.4f} | "
                     f"{r['fy_n']:+.4f} | {r['fz_n']:.4f} | {r['tx_nm'] * 1e3:+.2f} | "
                     f"{r['ty_nm'] * 1e3:+.2f} | {r['tz_nm'] * 1e3:+.2f} |")
    if thr:
        fz = np.array([r['fz_n'] for r in thr])
        u = np.array([r['throttle'] for r in thr])
        lin = linearity(u, fz)
        lines += ['', f"Paper at 100 %: lift {PAPER_FULL_THROTTLE_LIFT_N} N, "
                      f"{PAPER_FULL_THROTTLE_FREQUENCY_HZ} Hz. Lift vs throttle: straight-line fit "
                      f"R² = {lin:.4f}."]
    lines += ['', '## Tilt series (90 % throttle)', '',
              '| β (deg) | F_x (N) | F_y (N) | F_z (N) | T = √(F_y²+F_z²) (N) | T cos β (N) | −T sin β (N) | T_x (N·mm) | T_y (N·mm) | T_z (N·mm) |',
              '|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|']
    for r in tilt:
        b = math.radians(r['tilt_deg'])
        lines.append(f"| {r['tilt_deg']:+.0f} | {r['fx_n']:+.4f} | {r['fy_n']:+.4f} | {r['fz_n']:+.4f} | "
                     f"{r['thrust_n']:.4f} | {r['thrust_n'] * math.cos(b):+.4f} | "
                     f"{-r['thrust_n'] * math.sin(b):+.4f} | {r['tx_nm'] * 1e3:+.2f} | "
                     f"{r['ty_nm'] * 1e3:+.2f} | {r['tz_nm'] * 1e3:+.2f} |")
    if tilt:
        t = np.array([r['thrust_n'] for r in tilt])
        lines += ['', f'Vectored thrust: mean {t.mean():.4f} N, spread (max−min)/mean = '
                      f'{(t.max() - t.min()) / t.mean() * 100:.1f} % (paper: {PAPER_TILT_THRUST_N} N, constant).']
    return '\n'.join(lines) + '\n'


def linearity(x: np.ndarray, y: np.ndarray) -> float:
    """R² of a least-squares straight line through (x, y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    coef = np.polyfit(x, y, 1)
    res = y - np.polyval(coef, x)
    tot = ((y - y.mean()) ** 2).sum()
    return float(1.0 - (res ** 2).sum() / tot) if tot > 0 else float('nan')


def plot(rows: List[Dict[str, float]], out_dir: Path) -> List[Path]:
    """The paper's throttle and tilt figures from the measured rows (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    thr = [r for r in rows if r['experiment'] == 'throttle']
    tilt = [r for r in rows if r['experiment'] == 'tilt']
    if thr:
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        u = [r['throttle'] * 100 for r in thr]
        ax[0].plot(u, [r['fz_n'] for r in thr], 'o-', label='simulated')
        ax[0].plot([100], [PAPER_FULL_THROTTLE_LIFT_N], 'rs', label='paper, 100 %')
        ax[0].set(xlabel='throttle (%)', ylabel='mean lift F_z (N)', title='Lift over throttle')
        ax[1].plot([r['frequency_hz'] for r in thr], [r['fz_n'] for r in thr], 'o-', label='simulated')
        ax[1].plot([PAPER_FULL_THROTTLE_FREQUENCY_HZ], [PAPER_FULL_THROTTLE_LIFT_N], 'rs', label='paper, 100 %')
        ax[1].set(xlabel='flapping frequency (Hz)', ylabel='mean lift F_z (N)', title='Lift over frequency')
        for a in ax:
            a.grid(True)
            a.legend()
        fig.tight_layout()
        p = out_dir / 'throttle_series.png'
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    if tilt:
        b = [r['tilt_deg'] for r in tilt]
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for key, lab in (('fx_n', 'F_x'), ('fy_n', 'F_y'), ('fz_n', 'F_z'), ('thrust_n', 'F_T')):
            ax[0].plot(b, [r[key] for r in tilt], 'o-', label=lab)
        ax[0].axhline(PAPER_TILT_THRUST_N, color='k', ls=':', label='paper F_T 0.182 N')
        ax[0].set(xlabel='tilt β (deg)', ylabel='mean force (N)', title='Forces over tilt (frame S)')
        for key, lab in (('tx_nm', 'T_x'), ('ty_nm', 'T_y'), ('tz_nm', 'T_z')):
            ax[1].plot(b, [r[key] * 1e3 for r in tilt], 'o-', label=lab)
        ax[1].set(xlabel='tilt β (deg)', ylabel='mean torque (N·mm)', title='Torques over tilt (frame S)')
        for a in ax:
            a.grid(True)
            a.legend()
        fig.tight_layout()
        p = out_dir / 'tilt_series.png'
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written


def phase_of(t_s: float, plan: List[Setting], t0_s: float) -> Optional[tuple]:
    """(index, 'settle'|'measure') of the plan at simulated time t_s, or None when done."""
    t = t_s - t0_s
    for i, s in enumerate(plan):
        if t < s.settle_s:
            return i, 'settle'
        t -= s.settle_s
        if t < s.measure_s:
            return i, 'measure'
        t -= s.measure_s
    return None
