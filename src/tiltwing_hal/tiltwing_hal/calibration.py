"""Hall wing-angle sensor calibration (pure numpy, no rclpy).

Model. The diametric magnet turning under the sensor at magnet angle θ makes,
in the sensor's X/Y plane, a field that an ideal sensor reads as a circle
``B0 [cos θ, sin θ]``. The real reading is an ellipse:

    b = c + A [cos θ, sin θ],   A = [[sx, 0], [sy sin δ, sy cos δ]]

with ``c`` a hard-iron / sensor offset (mT), ``sx, sy`` per-axis amplitudes (axis
gain and magnet strength, mT) and ``δ`` the misalignment (non-orthogonality of
the X/Y axes, tilt of the magnet's axis). Uncorrected, ``atan2(By, Bx)`` has an
error periodic in θ (twice per turn for a scale mismatch, once for an offset).

Calibration fits the conic ``a x² + b xy + c y² + d x + e y = 1`` to the field
points of a slow spin by linear least squares (``numpy.linalg.lstsq``), derives
the centre ``c`` and the normalising matrix ``M`` (lower-triangular, ``M = A⁻¹``
up to scale) so that ``u = M (b - c)`` lies on the unit circle, and corrects
``θ = atan2(u_y, u_x)``. The flapping angle is then

    φ = direction · wrap(θ - zero_offset)

(``zero_offset`` is θ at mid-stroke; the prototype's was 10°), made continuous
across ±180° by :class:`tiltwing_hal.tle493d.AngleTracker`.

The residual angle error is reported before (raw ``atan2`` with the best
constant offset) and after calibration, against a reference: the emulator's
truth, or for a constant-speed spin a straight line in time (``uniform``).
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass, field

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Wrap to (-π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), TWO_PI)


def circular_mean(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(math.atan2(np.mean(np.sin(a)), np.mean(np.cos(a))))


class CalibrationError(ValueError):
    """The data cannot be calibrated (too few points, arc too short, not an ellipse)."""


@dataclass
class SensorCalibration:
    """Field correction, zero offset and direction of one wing-angle sensor."""

    offset_mT: tuple = (0.0, 0.0)
    matrix: tuple = ((1.0, 0.0), (0.0, 1.0))
    zero_offset_rad: float = 0.0
    direction: int = 1
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.offset_mT = tuple(float(v) for v in self.offset_mT)
        self.matrix = tuple(tuple(float(v) for v in row) for row in self.matrix)
        self.zero_offset_rad = float(self.zero_offset_rad)
        if int(self.direction) not in (-1, 1):
            raise ValueError(f'direction must be +1 or -1, got {self.direction!r}')
        self.direction = int(self.direction)
        m = np.asarray(self.matrix)
        if m.shape != (2, 2) or not np.all(np.isfinite(m)) or abs(np.linalg.det(m)) < 1e-12:
            raise ValueError(f'calibration matrix must be a finite invertible 2x2, got {self.matrix!r}')
        if np.linalg.det(m) < 0:
            raise ValueError('calibration matrix must not mirror the field (det < 0): use direction instead')
        self._m = m
        self._c = np.asarray(self.offset_mT)

    # -- correction -------------------------------------------------------------------
    def corrected_xy(self, bx, by):
        bx = np.asarray(bx, dtype=float) - self._c[0]
        by = np.asarray(by, dtype=float) - self._c[1]
        m = self._m
        return m[0, 0] * bx + m[0, 1] * by, m[1, 0] * bx + m[1, 1] * by

    def magnet_angle(self, bx, by):
        """Corrected magnet angle θ (rad, wrapped), before zero offset and direction."""
        ux, uy = self.corrected_xy(bx, by)
        return np.arctan2(uy, ux)

    def flap_angle_wrapped(self, bx, by):
        """φ wrapped to (-π, π]: direction · wrap(θ - zero_offset)."""
        return self.direction * wrap_angle(self.magnet_angle(bx, by) - self.zero_offset_rad)

    # -- derived figures ---------------------------------------------------------------
    def field_model(self) -> dict:
        """Amplitudes (mT) and misalignment (rad) implied by the matrix."""
        a = np.linalg.inv(self._m)
        return {
            'amplitude_x_mT': float(math.hypot(a[0, 0], a[0, 1])),
            'amplitude_y_mT': float(math.hypot(a[1, 0], a[1, 1])),
            'misalignment_rad': float(math.atan2(a[1, 0], a[1, 1]) - math.atan2(a[0, 1], a[0, 0])),
        }

    # -- YAML --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {
            'offset_mT': [float(v) for v in self.offset_mT],
            'matrix': [[float(v) for v in row] for row in self.matrix],
            'zero_offset_rad': float(self.zero_offset_rad),
            'direction': int(self.direction),
        }
        if self.info:
            d['info'] = _plain(self.info)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> 'SensorCalibration':
        if 'wing_angle_calibration' in d:
            d = d['wing_angle_calibration']
        missing = [k for k in ('offset_mT', 'matrix', 'zero_offset_rad', 'direction') if k not in d]
        if missing:
            raise ValueError(f'calibration is missing {missing}')
        return cls(offset_mT=d['offset_mT'], matrix=d['matrix'], zero_offset_rad=d['zero_offset_rad'],
                   direction=d['direction'], info=dict(d.get('info') or {}))

    def save(self, path: str, header: str = '') -> None:
        import yaml
        text = ''
        for line in (header or '').splitlines():
            text += f'# {line}\n'
        text += yaml.safe_dump({'wing_angle_calibration': self.to_dict()}, sort_keys=False)
        with open(path, 'w', encoding='utf-8') as fh:
            fh.write(text)

    @classmethod
    def load(cls, path: str) -> 'SensorCalibration':
        import yaml
        with open(path, encoding='utf-8') as fh:
            data = yaml.safe_load(fh)
        if not isinstance(data, dict):
            raise ValueError(f'{path}: not a calibration YAML mapping')
        return cls.from_dict(data)


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj)
    if isinstance(obj, (np.integer, int)) and not isinstance(obj, bool):
        return int(obj)
    return obj


def fit_ellipse(bx, by):
    """Least-squares ellipse through field points. Returns (centre (2,), M (2,2)).

    ``M`` is lower-triangular with positive diagonal and ``|M (b - c)| ≈ 1``.
    """
    x = np.asarray(bx, dtype=float).ravel()
    y = np.asarray(by, dtype=float).ravel()
    if x.size != y.size or x.size < 8:
        raise CalibrationError(f'need at least 8 field points, got {x.size}')
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise CalibrationError('field points contain NaN/inf')
    # Condition the problem: shift to the mean and scale to unit spread.
    mx, my = float(np.mean(x)), float(np.mean(y))
    s = float(np.sqrt(np.mean((x - mx) ** 2 + (y - my) ** 2)))
    if s <= 0:
        raise CalibrationError('field points do not move: spin the wing')
    xn, yn = (x - mx) / s, (y - my) / s
    design = np.column_stack([xn * xn, xn * yn, yn * yn, xn, yn])
    coef, *_ = np.linalg.lstsq(design, np.ones_like(xn), rcond=None)
    a, b, c, d, e = coef
    q = np.array([[a, b / 2.0], [b / 2.0, c]])
    l_vec = np.array([d, e])
    if np.linalg.det(q) <= 0 or a <= 0:
        raise CalibrationError('fitted conic is not an ellipse (arc too short or data too noisy)')
    centre_n = -0.5 * np.linalg.solve(q, l_vec)
    k = 1.0 + centre_n @ q @ centre_n
    if k <= 0:
        raise CalibrationError('degenerate ellipse fit')
    qn = q / k  # (p - c)^T qn (p - c) = 1 in normalised units
    # back to mT: p_n = (p - m) / s  ->  (p - c)^T (qn / s^2) (p - c) = 1
    centre = np.array([mx, my]) + s * centre_n
    qmt = qn / (s * s)
    # M lower-triangular with M^T M = qmt: Cholesky of the axis-swapped matrix.
    j = np.array([[0.0, 1.0], [1.0, 0.0]])
    lower = np.linalg.cholesky(j @ qmt @ j)
    m = j @ lower.T @ j
    return centre, m


def angle_errors(angle, reference, direction: int = 1) -> dict:
    """Error of a measured magnet angle against a reference φ (both rad).

    The best constant offset is removed first (that is the zero-offset
    calibration, not the field calibration). Returns RMS and max in degrees and
    the offset found.
    """
    angle = np.asarray(angle, dtype=float)
    ref = np.asarray(reference, dtype=float)
    diff = angle - direction * ref
    z = circular_mean(diff)
    err = wrap_angle(diff - z)
    return {
        'rms_deg': float(np.degrees(np.sqrt(np.mean(err ** 2)))),
        'max_deg': float(np.degrees(np.max(np.abs(err)))),
        'offset_rad': z,
    }


def uniform_reference(angle, t):
    """Reference for a constant-speed spin: a straight line fitted to the unwrapped angle."""
    unwrapped = np.unwrap(np.asarray(angle, dtype=float))
    t = np.asarray(t, dtype=float)
    slope, intercept = np.polyfit(t, unwrapped, 1)
    return slope * t + intercept


@dataclass
class CalibrationResult:
    calibration: SensorCalibration
    before: dict
    after: dict
    radius_residual: float
    coverage_deg: float
    samples: int
    reference: str

    def report(self) -> str:
        fm = self.calibration.field_model()
        lines = [
            f'samples: {self.samples}, arc covered: {self.coverage_deg:.0f} deg, reference: {self.reference}',
            f'offset: ({self.calibration.offset_mT[0]:+.3f}, {self.calibration.offset_mT[1]:+.3f}) mT, '
            f'amplitudes: X {fm["amplitude_x_mT"]:.2f} mT, Y {fm["amplitude_y_mT"]:.2f} mT, '
            f'misalignment: {math.degrees(fm["misalignment_rad"]):+.2f} deg',
            f'radius residual (std of |u|-1): {self.radius_residual:.4f}',
            f'zero offset: {math.degrees(self.calibration.zero_offset_rad):+.2f} deg, '
            f'direction: {self.calibration.direction:+d}',
        ]
        if self.before:
            lines.append(f'angle error before: {self.before["rms_deg"]:.3f} deg RMS, {self.before["max_deg"]:.3f} deg max')
            lines.append(f'angle error after:  {self.after["rms_deg"]:.3f} deg RMS, {self.after["max_deg"]:.3f} deg max')
        return '\n'.join(lines)


def calibrate(bx, by, *, direction: int = 1, reference=None, t=None, zero_offset_rad=None,
              min_coverage_deg: float = 180.0) -> CalibrationResult:
    """Fit the field ellipse of a slow spin and report the angle error before/after.

    ``reference``: the true φ per sample (rad; emulator truth, an external
    encoder), or the string ``'uniform'`` with ``t`` for a constant-speed spin,
    or ``None`` (no angle error reported). ``zero_offset_rad``: the magnet angle
    at mid-stroke; if ``None`` and a per-sample reference is given, the offset
    that best matches it is used, else 0 (set it later with a hold or a stroke).
    """
    bx = np.asarray(bx, dtype=float)
    by = np.asarray(by, dtype=float)
    centre, m = fit_ellipse(bx, by)
    cal0 = SensorCalibration(offset_mT=centre, matrix=m, zero_offset_rad=0.0, direction=direction)
    theta_cal = cal0.magnet_angle(bx, by)
    theta_raw = np.arctan2(by, bx)
    ux, uy = cal0.corrected_xy(bx, by)
    radius_residual = float(np.std(np.hypot(ux, uy) - 1.0))
    unwrapped = np.unwrap(theta_cal)
    coverage = float(min(360.0, np.degrees(np.max(unwrapped) - np.min(unwrapped))))
    if coverage < min_coverage_deg:
        raise CalibrationError(f'the spin covered only {coverage:.0f} deg of arc; need {min_coverage_deg:.0f}')

    ref_name = 'none'
    before = after = {}
    if isinstance(reference, str):
        if reference != 'uniform':
            raise ValueError(f'unknown reference {reference!r}')
        if t is None:
            raise ValueError("reference='uniform' needs the sample times t")
        ref_name = 'uniform'
        # the straight line is fitted to the *calibrated* angle: the raw angle's
        # distortion would bend its own fit
        ref_cal = direction * uniform_reference(theta_cal, t)
        before = angle_errors(theta_raw, ref_cal, direction)
        after = angle_errors(theta_cal, ref_cal, direction)
    elif reference is not None:
        ref_name = 'truth'
        ref = np.asarray(reference, dtype=float)
        before = angle_errors(theta_raw, ref, direction)
        after = angle_errors(theta_cal, ref, direction)
        if zero_offset_rad is None:
            zero_offset_rad = after['offset_rad']
    if zero_offset_rad is None:
        zero_offset_rad = 0.0
    info = {
        'created': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
        'samples': int(bx.size),
        'coverage_deg': coverage,
        'radius_residual': radius_residual,
        'reference': ref_name,
    }
    if before:
        info.update({'before_rms_deg': before['rms_deg'], 'before_max_deg': before['max_deg'],
                     'after_rms_deg': after['rms_deg'], 'after_max_deg': after['max_deg']})
    cal = SensorCalibration(offset_mT=centre, matrix=m, zero_offset_rad=float(wrap_angle(zero_offset_rad)),
                            direction=direction, info=info)
    return CalibrationResult(calibration=cal, before=before, after=after, radius_residual=radius_residual,
                             coverage_deg=coverage, samples=int(bx.size), reference=ref_name)


def zero_offset_from_hold(theta) -> float:
    """Zero offset from samples taken with the wing held at mid-stroke."""
    return circular_mean(theta)


def zero_offset_from_stroke(theta) -> float:
    """Zero offset from a flapping record: the middle of the stroke extremes."""
    th = np.asarray(theta, dtype=float)
    ref = circular_mean(th)
    rel = np.unwrap(wrap_angle(th - ref))
    return float(wrap_angle(ref + 0.5 * (np.max(rel) + np.min(rel))))
