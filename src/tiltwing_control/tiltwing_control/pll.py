"""Wing-synchronisation PLL: per-wing phase/frequency estimation and the two-wing synchroniser.

Pure core (numpy only, no ROS). Time is always passed in explicitly (seconds).

Phase convention (tiltwing_msgs/WingSync): each wing's flapping angle is modelled as the
harmonic of the Scotch-yoke mechanism,

    phi(t) = o + A * cos(psi(t)),      psi in [-pi, pi), 0 at the stroke maximum (the clap),

with a tracked offset ``o`` and amplitude ``A`` (the prototype's +89 deg / -99 deg stroke is
``o = -5 deg, A = 94 deg``). ``psi`` advances with the flapping direction, so
``phi' = -A*omega*sin(psi)``: the wing is on its up-going half (phi rising) for psi in (-pi, 0).

``PhaseEstimator`` is an extended Kalman filter on ``[psi, omega, o, A]`` (a second-order PLL
whose gains come from the filter covariance, with amplitude and offset tracking); it is
continuous-discrete, so irregular sampling and dropped samples only lengthen a prediction
step. An innovation gate rejects outliers. It is (re)initialised by a hysteresis extremum
detector (half-period, offset, amplitude and the stroke direction), so it needs no prior
frequency and recovers on its own after gaps or sensor faults.

``WingSynchroniser`` keeps the two wings mirror-synchronised (equal phases, so both reach the
clap at the same instant) by trimming the motor commands differentially around the mixer's
demand: a PID on the phase error (the D part on the estimated frequency difference) with
bounded trim, conditional-integration anti-windup, saturation redistribution and a lock flag
with hysteresis. See docs/control.md for how it shares the motors with roll.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Sequence, Tuple

import numpy as np

from .validation import (check_choice, check_finite, check_positive, check_range, check_time,
                         check_vector, wrap_pi)

TWO_PI = 2.0 * math.pi
PHI_LIMIT_RAD = math.pi   # a flapping angle beyond +-180 deg is not a reading


# ============================================================================ estimator
@dataclass(frozen=True)
class EstimatorConfig:
    min_frequency_hz: float = 1.0
    max_frequency_hz: float = 30.0
    measurement_noise_rad: float = math.radians(1.0)
    # Process noise spectral densities.
    phase_noise_rad2_per_s: float = 0.05          # waveform distortion
    # Frequency random walk, relative: q_omega = frequency_noise_rel * omega^3 (rad^2/s^3). The
    # intra-cycle speed ripple of the mechanism (+-30 % at twice the flapping frequency on the
    # sim rig) scales with omega, so a fixed density is either too stiff fast or too loose slow.
    frequency_noise_rel: float = 0.08
    max_frequency_disagreement: float = 0.3       # EKF vs half-period detector (harmonic lock guard)
    max_reject_fraction: float = 0.2              # over the last ~cycle of samples
    offset_noise_rad2_per_s: float = 1.0e-4
    amplitude_noise_rad2_per_s: float = 1.0e-3
    min_amplitude_rad: float = math.radians(20.0)  # smaller swings: not flapping
    extremum_hysteresis_rad: float = math.radians(15.0)
    innovation_gate_sigma: float = 4.0
    outlier_skip_samples: int = 2                  # consecutive far-off samples skipped as outliers
    max_consecutive_rejects: int = 15
    max_gap_s: float = 0.1                         # a longer gap re-initialises
    stale_timeout_s: float = 0.1                   # no sample for longer: estimate invalid
    converged_phase_sigma_rad: float = math.radians(25.0)
    # A frozen sensor repeats one value; a flapping wing never stays within this band for this
    # long (at the reversals about 3 ms within 0.5 deg), so that re-initialises (invalid).
    freeze_band_rad: float = 1.0e-4
    freeze_window_s: float = 0.02

    def __post_init__(self):
        check_positive('min_frequency_hz', self.min_frequency_hz, 100.0)
        check_range('max_frequency_hz', self.max_frequency_hz, self.min_frequency_hz, 200.0)
        check_positive('measurement_noise_rad', self.measurement_noise_rad, 1.0)
        for name in ('phase_noise_rad2_per_s', 'frequency_noise_rel', 'offset_noise_rad2_per_s',
                     'amplitude_noise_rad2_per_s'):
            check_range(name, getattr(self, name), 0.0, 1e9)
        check_range('max_frequency_disagreement', self.max_frequency_disagreement, 0.01, 10.0)
        check_range('max_reject_fraction', self.max_reject_fraction, 0.0, 1.0)
        check_range('min_amplitude_rad', self.min_amplitude_rad, 0.0, math.pi)
        check_range('extremum_hysteresis_rad', self.extremum_hysteresis_rad, 0.0, math.pi)
        check_range('innovation_gate_sigma', self.innovation_gate_sigma, 1.0, 100.0)
        check_range('outlier_skip_samples', self.outlier_skip_samples, 0, 100)
        check_range('max_consecutive_rejects', self.max_consecutive_rejects, 1, 10000)
        check_positive('max_gap_s', self.max_gap_s, 10.0)
        check_positive('stale_timeout_s', self.stale_timeout_s, 10.0)
        check_positive('converged_phase_sigma_rad', self.converged_phase_sigma_rad, math.pi)
        check_range('freeze_band_rad', self.freeze_band_rad, 0.0, 0.1)
        check_positive('freeze_window_s', self.freeze_window_s, 10.0)


@dataclass(frozen=True)
class PhaseEstimate:
    valid: bool
    phase_rad: float          # psi at ``t_s`` (extrapolated), [-pi, pi)
    frequency_hz: float       # cycle-averaged
    offset_rad: float
    amplitude_rad: float
    phase_sigma_rad: float
    t_s: float


class _ExtremumDetector:
    """Alternating maxima/minima of a noisy oscillation, with hysteresis."""

    def __init__(self, hysteresis: float):
        self.h = hysteresis
        self.reset()

    def reset(self):
        self.direction = 0          # +1 rising, -1 falling, 0 unknown
        self.hi = self.lo = None    # running extremes (value, time) while direction unknown
        self.ext = None             # running extreme (value, time) in the current direction
        self.events: Deque[Tuple[str, float, float]] = deque(maxlen=4)   # (kind, t, value)
        self.first_event = True

    def add(self, t: float, phi: float):
        if self.direction == 0:
            if self.hi is None:
                self.hi = self.lo = (phi, t)
                return
            if phi > self.hi[0]:
                self.hi = (phi, t)
            if phi < self.lo[0]:
                self.lo = (phi, t)
            if phi > self.lo[0] + self.h:
                self.direction, self.ext = 1, self.hi if self.hi[1] > self.lo[1] else (phi, t)
            elif phi < self.hi[0] - self.h:
                self.direction, self.ext = -1, self.lo if self.lo[1] > self.hi[1] else (phi, t)
            return
        if self.direction > 0:
            if phi >= self.ext[0]:
                self.ext = (phi, t)
            elif phi < self.ext[0] - self.h:
                self._emit('max', *self.ext[::-1])
                self.direction, self.ext = -1, (phi, t)
        else:
            if phi <= self.ext[0]:
                self.ext = (phi, t)
            elif phi > self.ext[0] + self.h:
                self._emit('min', *self.ext[::-1])
                self.direction, self.ext = 1, (phi, t)

    def _emit(self, kind, t, value):
        if self.first_event:          # the first turning point may be the start of the record
            self.first_event = False
            return
        self.events.append((kind, t, value))


class PhaseEstimator:
    """EKF phase/frequency/offset/amplitude tracker of one wing from irregular phi samples."""

    def __init__(self, config: Optional[EstimatorConfig] = None):
        self.config = config or EstimatorConfig()
        self._det = _ExtremumDetector(self.config.extremum_hysteresis_rad)
        self.reset()

    def reset(self) -> None:
        self._x = np.zeros(4)          # psi, omega, offset, amplitude
        self._p = np.eye(4)
        self._t: Optional[float] = None
        self._initialised = False
        self._rejects = 0
        self._recent: Deque[bool] = deque(maxlen=64)
        self._disagree_since: Optional[float] = None
        self._omega_avg = 0.0
        self._still: Optional[Tuple[float, float]] = None   # (since t, phi) of a run of equal samples
        self.rejected_samples = 0
        self.reinitialisations = 0
        self.freezes = 0
        self._det.reset()

    @property
    def initialised(self) -> bool:
        return self._initialised

    # ------------------------------------------------------------------ update
    def update(self, t_s: float, phi_rad: float) -> None:
        """Feed one sample (time s, flapping angle rad). Samples must be in time order."""
        t = check_time('t_s', t_s, self._t)
        phi = check_range('phi_rad', phi_rad, -PHI_LIMIT_RAD, PHI_LIMIT_RAD)
        c = self.config
        if self._t is not None and t - self._t > c.max_gap_s:
            self._reinit()
        prev_t = self._t
        self._t = t
        if self._still is None or abs(phi - self._still[1]) > c.freeze_band_rad:
            self._still = (t, phi)
        elif self._initialised and t - self._still[0] >= c.freeze_window_s:
            self.freezes += 1
            self._reinit()      # invalid until the wing is seen flapping again
            return
        self._det.add(t, phi)
        if not self._initialised:
            self._try_initialise(t, phi)
            return
        dt = t - prev_t if prev_t is not None else 0.0
        self._predict(dt)
        self._recent.append(self._correct(phi))
        # Cycle-averaged frequency (the EKF's omega follows the intra-cycle speed ripple):
        # first-order filter with a time constant of one period.
        if dt > 0.0:
            a = min(1.0, dt * self._x[1] / TWO_PI)
            self._omega_avg += a * (self._x[1] - self._omega_avg)
        if self._rejects > c.max_consecutive_rejects or self._x[3] < 0.5 * c.min_amplitude_rad:
            self._reinit()
            return
        # Harmonic / false-lock guards: too many rejected samples lately, or the EKF's frequency
        # disagreeing with the half-period detector (which keeps running) for over a cycle.
        if len(self._recent) == self._recent.maxlen and \
                self._recent.count(False) > c.max_reject_fraction * len(self._recent):
            self._reinit()
            return
        f_det = self._detector_frequency()
        if f_det is not None and abs(self._omega_avg / TWO_PI - f_det) > c.max_frequency_disagreement * f_det:
            if self._disagree_since is None:
                self._disagree_since = t
            elif t - self._disagree_since > 1.0 / f_det:
                self._reinit()
        else:
            self._disagree_since = None

    def _reinit(self):
        self._initialised = False
        self.reinitialisations += 1
        self._det.reset()
        self._rejects = 0
        self._recent.clear()
        self._disagree_since = None

    def _detector_frequency(self) -> Optional[float]:
        ev = list(self._det.events)
        if len(ev) < 3:
            return None
        halves = [b[1] - a[1] for a, b in zip(ev[-3:-1], ev[-2:]) if a[0] != b[0] and b[1] > a[1]]
        if len(halves) < 2:
            return None
        return 1.0 / (halves[0] + halves[1])

    def _try_initialise(self, t: float, phi: float):
        c = self.config
        ev = list(self._det.events)
        if len(ev) < 2:
            return
        (k1, t1, v1), (k2, t2, v2) = ev[-2], ev[-1]
        if k1 == k2:
            return
        half_period = t2 - t1
        if half_period <= 0.0:
            return
        f = 0.5 / half_period
        if not (c.min_frequency_hz <= f <= c.max_frequency_hz):
            return
        hi, lo = max(v1, v2), min(v1, v2)
        amp, off = 0.5 * (hi - lo), 0.5 * (hi + lo)
        if amp < c.min_amplitude_rad:
            return
        # The detector's running extreme says which half-stroke we are on now.
        rising = self._det.direction > 0
        xnorm = max(-1.0, min(1.0, (phi - off) / amp))
        psi = -math.acos(xnorm) if rising else math.acos(xnorm)
        self._x = np.array([wrap_pi(psi), TWO_PI * f, off, amp])
        self._omega_avg = TWO_PI * f
        self._p = np.diag([math.radians(30.0) ** 2, (0.25 * TWO_PI * f) ** 2,
                           math.radians(5.0) ** 2, math.radians(8.0) ** 2])
        self._initialised = True
        self._rejects = 0

    def _predict(self, dt: float):
        if dt <= 0.0:
            return
        c = self.config
        x, p = self._x, self._p
        x[0] = wrap_pi(x[0] + x[1] * dt)
        f = np.eye(4)
        f[0, 1] = dt
        qw = c.frequency_noise_rel * max(x[1], TWO_PI * c.min_frequency_hz) ** 3
        q = np.zeros((4, 4))
        q[0, 0] = qw * dt ** 3 / 3.0 + c.phase_noise_rad2_per_s * dt
        q[0, 1] = q[1, 0] = qw * dt ** 2 / 2.0
        q[1, 1] = qw * dt
        q[2, 2] = c.offset_noise_rad2_per_s * dt
        q[3, 3] = c.amplitude_noise_rad2_per_s * dt
        self._p = f @ p @ f.T + q

    def _correct(self, phi: float):
        c = self.config
        x, p = self._x, self._p
        s_psi, c_psi = math.sin(x[0]), math.cos(x[0])
        h = np.array([-x[3] * s_psi, 0.0, 1.0, c_psi])
        innov = phi - (x[2] + x[3] * c_psi)
        s = float(h @ p @ h) + c.measurement_noise_rad ** 2
        # Robust update. An isolated sample far outside the prediction is skipped (an outlier);
        # if it persists for a few samples it is real (e.g. after a reversal, where phi says
        # little about the phase) and is worked off with the innovation clipped to the gate
        # (Huber), so no single sample can throw the state far.
        gate = c.innovation_gate_sigma * math.sqrt(s)
        accepted = bool(abs(innov) <= gate)    # a Python bool: deque.count over numpy bools is 300x slower
        if not accepted:
            self._rejects += 1
            self.rejected_samples += 1
            if self._rejects <= c.outlier_skip_samples:
                return False
            innov = math.copysign(gate, innov)
        else:
            self._rejects = 0
        k = (p @ h) / s
        x += k * innov
        x[0] = wrap_pi(x[0])
        wmin, wmax = TWO_PI * c.min_frequency_hz, TWO_PI * c.max_frequency_hz
        # The instantaneous rate follows the intra-cycle ripple but stays near the cycle mean.
        lo, hi = 0.5 * self._omega_avg, 1.6 * self._omega_avg
        x[1] = min(max(x[1], lo, 0.5 * wmin), hi, 1.5 * wmax)
        ikh = np.eye(4) - np.outer(k, h)
        self._p = ikh @ p @ ikh.T + np.outer(k, k) * c.measurement_noise_rad ** 2
        return accepted

    # ------------------------------------------------------------------ output
    def estimate(self, t_s: Optional[float] = None) -> PhaseEstimate:
        """State extrapolated to ``t_s`` (default: time of the last sample)."""
        c = self.config
        if self._t is None:
            return PhaseEstimate(False, 0.0, 0.0, 0.0, 0.0, math.pi, 0.0 if t_s is None else float(t_s))
        t = self._t if t_s is None else check_finite('t_s', t_s)
        age = t - self._t
        x = self._x
        psi = wrap_pi(x[0] + x[1] * max(age, 0.0)) if self._initialised else 0.0
        sigma = math.sqrt(max(self._p[0, 0], 0.0)) if self._initialised else math.pi
        f = self._omega_avg / TWO_PI if self._initialised else 0.0
        valid = (self._initialised and age <= c.stale_timeout_s and sigma <= c.converged_phase_sigma_rad
                 and c.min_frequency_hz <= f <= c.max_frequency_hz and x[3] >= c.min_amplitude_rad)
        return PhaseEstimate(bool(valid), float(psi), float(f), float(x[2]), float(x[3]), float(sigma), float(t))


# ============================================================================ synchroniser
@dataclass(frozen=True)
class SyncConfig:
    # Gain design from a first-order model of each wing's speed loop (identified on the sim rig:
    # d(omega)/d(u) ~ 57-74 rad/s per unit throttle, tau ~ 7-14 ms):
    #   omega' = (plant_gain * u - omega) / plant_time_constant.
    # The differential trim delta (left - delta, right + delta) drives the phase error e as
    #   e' = -2 K delta (tau neglected: the loop is kept well below 1/tau), so a PI trim
    #   delta = Kp e + Ki int(e) gives s^2 + 2 K Kp s + 2 K Ki = s^2 + 2 zeta w_n s + w_n^2.
    plant_gain_rad_per_s: float = 60.0
    plant_time_constant_s: float = 0.012
    loop_bandwidth_hz: float = 2.0
    loop_damping: float = 1.0
    # Optional explicit gains (None: designed from the three parameters above).
    kp_per_rad: Optional[float] = None
    ki_per_rad_s: Optional[float] = None
    kd_per_rad_per_s: Optional[float] = None
    # Trim bounds (throttle units, per wing): large while acquiring, small once locked.
    trim_max_acquire: float = 0.25
    trim_max_locked: float = 0.08
    integral_mode: str = 'relative'      # 'relative': integral trim scales with the mean throttle
    integral_zone_rad: float = math.radians(20.0)   # integrate only this close to lock (no windup while slewing)
    # ... or while the wings do not slew (|f_l - f_r| below this): an error that stays put is
    # a mismatch the P part alone holds (a weak motor), and only the integral can remove it.
    integral_steady_hz: float = 0.1
    # Lock detection (hysteresis): locked after |e| < lock for lock_dwell_cycles, unlocked at |e| > unlock.
    lock_threshold_rad: float = math.radians(6.0)
    unlock_threshold_rad: float = math.radians(20.0)
    lock_dwell_cycles: float = 1.0
    min_lock_frequency_hz: float = 2.0
    # Roll priority: the mixer's cycle-averaged differential (u_l - u_r)/2 beyond this suspends
    # the phase loop (roll wins); it resumes once the average is back below the resume level.
    roll_release_threshold: float = 0.02
    roll_resume_threshold: float = 0.01
    # How the mixer's differential (u_l - u_r)/2 (roll in hover) reaches the motors:
    # 'split_cycle' modulates the two motors in antiphase at twice the flapping frequency,
    #   locked to each wing's estimated phase: m_l = +a cos(2 psi_l + p), m_r = -a cos(2 psi_r + p),
    #   a = split_cycle_gain * (u_l - u_r)/2. Each wing is faster through mid-stroke and slower
    #   at the reversals (or the reverse) with the same period, so it moves lift between the
    #   wings without a frequency difference: the phases stay locked (no roll priority needed).
    #   The gain makes its mean moment equal to the plain differential's at hover trim.
    # 'differential' (default, the paper's): the demand as it is; a sustained one slips the
    #   phases, so the roll-priority logic above lets go of the lock.
    # The gain and phase defaults are calibrated on the simulated rig at hover trim
    # (bench/calibrate_split_cycle.py); in free flight the best phase differs (docs/control.md).
    roll_actuation: str = 'differential'
    split_cycle_gain: float = 5.0
    split_cycle_phase_rad: float = math.radians(210.0)
    split_cycle_max_amplitude: float = 0.3
    # Motor command range used for saturation (the contract's is [-1, 1]; flapping never reverses).
    motor_min: float = 0.0
    motor_max: float = 1.0

    def __post_init__(self):
        check_positive('plant_gain_rad_per_s', self.plant_gain_rad_per_s, 1e4)
        check_positive('plant_time_constant_s', self.plant_time_constant_s, 10.0)
        check_positive('loop_bandwidth_hz', self.loop_bandwidth_hz, 50.0)
        check_range('loop_damping', self.loop_damping, 0.2, 5.0)
        wn_max = 0.5 / self.plant_time_constant_s
        if TWO_PI * self.loop_bandwidth_hz > wn_max:
            raise ValueError(f'loop_bandwidth_hz = {self.loop_bandwidth_hz:.6g} outside the allowed range '
                             f'(0, {wn_max / TWO_PI:.6g}] (at most 0.5/plant_time_constant_s)')
        for name in ('kp_per_rad', 'ki_per_rad_s', 'kd_per_rad_per_s'):
            v = getattr(self, name)
            if v is not None:
                check_range(name, v, 0.0, 1e3)
        check_range('trim_max_acquire', self.trim_max_acquire, 0.0, 1.0)
        check_range('trim_max_locked', self.trim_max_locked, 0.0, self.trim_max_acquire)
        check_choice('integral_mode', self.integral_mode, ('relative', 'absolute'))
        check_range('integral_zone_rad', self.integral_zone_rad, 0.0, math.pi)
        check_range('integral_steady_hz', self.integral_steady_hz, 0.0, 10.0)
        check_range('lock_threshold_rad', self.lock_threshold_rad, 0.0, math.pi)
        check_range('unlock_threshold_rad', self.unlock_threshold_rad, self.lock_threshold_rad, math.pi)
        check_range('lock_dwell_cycles', self.lock_dwell_cycles, 0.0, 100.0)
        check_range('min_lock_frequency_hz', self.min_lock_frequency_hz, 0.0, 100.0)
        check_range('roll_release_threshold', self.roll_release_threshold, 0.0, 1.0)
        check_range('roll_resume_threshold', self.roll_resume_threshold, 0.0, self.roll_release_threshold)
        check_choice('roll_actuation', self.roll_actuation, ('split_cycle', 'differential'))
        check_range('split_cycle_gain', self.split_cycle_gain, 0.0, 100.0)
        check_range('split_cycle_phase_rad', self.split_cycle_phase_rad, -TWO_PI, TWO_PI)
        check_range('split_cycle_max_amplitude', self.split_cycle_max_amplitude, 0.0, 1.0)
        check_range('motor_min', self.motor_min, -1.0, 1.0)
        check_range('motor_max', self.motor_max, self.motor_min, 1.0)

    def gains(self) -> Tuple[float, float, float]:
        """(Kp, Ki, Kd) of the differential trim: designed from the plant model unless given."""
        k = self.plant_gain_rad_per_s
        wn = TWO_PI * self.loop_bandwidth_hz
        kp = self.loop_damping * wn / k
        ki = wn * wn / (2.0 * k)
        return (self.kp_per_rad if self.kp_per_rad is not None else kp,
                self.ki_per_rad_s if self.ki_per_rad_s is not None else ki,
                self.kd_per_rad_per_s if self.kd_per_rad_per_s is not None else 0.0)


@dataclass(frozen=True)
class SyncStatus:
    t_s: float
    left_frequency_hz: float
    right_frequency_hz: float
    left_phase_rad: float
    right_phase_rad: float
    phase_error_rad: float     # wrap(left - right)
    locked: bool
    state: str                 # 'inactive' | 'no_estimate' | 'acquiring' | 'locked' | 'roll_priority'
    trim: float                # differential trim delta (left gets -delta, right +delta)
    motor: Tuple[float, float]
    split_cycle_amplitude: float = 0.0   # roll modulation amplitude a applied (0: none)
    split_cycle_saturated: bool = False  # the roll demand asked for more than split_cycle_max_amplitude
    mismatch_trim: float = 0.0           # the integral part of `trim`: the learnt motor mismatch
    mean_demand: float = 0.0             # the mixer's mean motor demand (u_L + u_R)/2 of this step


class WingSynchroniser:
    """Trims the two motor commands around the mixer's demand to keep the wings in phase."""

    def __init__(self, config: Optional[SyncConfig] = None):
        self.config = config or SyncConfig()
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0        # relative (per unit mean throttle) or absolute, per config
        self._t: Optional[float] = None
        self._locked = False
        self._below_since: Optional[float] = None
        self._roll_priority = False
        self._delta = 0.0
        self._err_f: Optional[float] = None   # phase error low-passed over ~1/4 cycle (lock decisions)
        self._diff_avg = 0.0                  # mixer differential, averaged over ~1 cycle
        self._quiet_since: Optional[float] = None

    @property
    def locked(self) -> bool:
        return self._locked

    def _integral_trim(self, mean_u: float) -> float:
        if self.config.integral_mode == 'relative':
            return self._integral * max(mean_u, 0.05)
        return self._integral

    def update(self, t_s: float, left: PhaseEstimate, right: PhaseEstimate,
               demand: Sequence[float], enabled: bool = True) -> SyncStatus:
        """One control step: ``demand`` = mixer's [motor_left, motor_right]; returns trimmed commands.

        ``enabled`` False (idle, glide, spin-down): pass-through, no trim, integrator kept.
        """
        c = self.config
        t = check_time('t_s', t_s, self._t)
        dem = check_vector('demand', demand, 2, -1.0, 1.0, labels=('motor_left', 'motor_right'))
        dt = 0.0 if self._t is None else min(t - self._t, 0.1)
        self._t = t
        fl, fr = left.frequency_hz, right.frequency_hz
        err = wrap_pi(left.phase_rad - right.phase_rad)
        diff_demand = 0.5 * (dem[0] - dem[1])
        mean_u = 0.5 * (dem[0] + dem[1])
        split = (c.roll_actuation == 'split_cycle' and enabled and left.valid and right.valid
                 and min(fl, fr) >= c.min_lock_frequency_hz)
        amp, amp_sat = 0.0, False
        if split:
            # The differential becomes a phase-locked modulation; the phase loop only sees the
            # collective, so it neither cancels the roll demand nor has to let go of the lock.
            amp_want = c.split_cycle_gain * diff_demand
            amp = min(max(amp_want, -c.split_cycle_max_amplitude), c.split_cycle_max_amplitude)
            amp_sat = amp != amp_want
            dem = np.array([mean_u, mean_u])
            diff_demand = 0.0
        # Roll priority with hysteresis, on the cycle-averaged differential (zero-mean attitude
        # corrections within a cycle do not release the lock; a sustained roll demand does). A
        # step beyond twice the release level releases at once.
        f_mean = max(0.5 * (left.frequency_hz + right.frequency_hz), c.min_lock_frequency_hz, 1.0)
        self._diff_avg += min(1.0, dt * f_mean) * (diff_demand - self._diff_avg) if dt > 0 else 0.0
        if abs(self._diff_avg) > c.roll_release_threshold or abs(diff_demand) > 2 * c.roll_release_threshold:
            self._roll_priority = True
            self._quiet_since = None
        elif self._roll_priority:
            # Resume once the demand has stayed below the resume level for half a cycle.
            if abs(diff_demand) < c.roll_resume_threshold:
                if self._quiet_since is None:
                    self._quiet_since = t
                if t - self._quiet_since >= 0.5 / f_mean:
                    self._roll_priority = False
                    self._diff_avg = diff_demand
            else:
                self._quiet_since = None

        active = enabled and left.valid and right.valid and min(fl, fr) >= c.min_lock_frequency_hz
        if not enabled:
            state = 'inactive'
        elif not (left.valid and right.valid):
            state = 'no_estimate'
        elif self._roll_priority:
            state = 'roll_priority'
        else:
            state = 'acquiring'

        delta = 0.0
        if active and not self._roll_priority:
            kp, ki, kd = c.gains()
            derr = TWO_PI * (fl - fr)
            p_part = kp * err + kd * derr
            i_part = self._integral_trim(mean_u)
            delta_unsat = p_part + i_part
            acq = c.trim_max_acquire
            if self._locked:
                # Once locked only the correction is held to trim_max_locked; the learnt
                # mismatch (a weak motor) keeps the acquire bound, or a lock the trim could
                # hold would be dropped as soon as it was reported.
                delta = (min(max(i_part, -acq), acq)
                         + min(max(p_part, -c.trim_max_locked), c.trim_max_locked))
                delta = min(max(delta, -acq), acq)
            else:
                delta = min(max(delta_unsat, -acq), acq)
            cmd = self._apply(dem, delta)
            achieved = 0.5 * ((dem[0] - cmd[0]) + (cmd[1] - dem[1]))
            # Conditional integration: do not integrate further into a saturated trim/actuator.
            winding = (abs(delta_unsat - delta) > 1e-12 or abs(achieved - delta) > 1e-9) and err * delta_unsat > 0
            steady = abs(fl - fr) < c.integral_steady_hz
            if not winding and dt > 0.0 and (abs(err) < c.integral_zone_rad or steady):
                gain = ki * dt
                if c.integral_mode == 'relative':
                    gain /= max(mean_u, 0.05)
                self._integral += gain * err
                # The integral alone may never exceed the (acquire) trim bound.
                lim = c.trim_max_acquire / (max(mean_u, 0.05) if c.integral_mode == 'relative' else 1.0)
                self._integral = min(max(self._integral, -lim), lim)
        elif active and self._roll_priority:
            # Roll owns the differential: hold the learned mismatch trim, no phase correction.
            delta = min(max(self._integral_trim(mean_u), -c.trim_max_locked), c.trim_max_locked)
        cmd = self._apply(dem, delta) if (enabled and delta != 0.0) else tuple(
            float(min(max(v, c.motor_min), c.motor_max)) if enabled else float(v) for v in dem)
        if split and amp != 0.0:
            ph = c.split_cycle_phase_rad
            cmd = (float(min(max(cmd[0] + amp * math.cos(2.0 * left.phase_rad + ph), c.motor_min), c.motor_max)),
                   float(min(max(cmd[1] - amp * math.cos(2.0 * right.phase_rad + ph), c.motor_min), c.motor_max)))
        self._delta = delta

        # Lock flag with hysteresis and dwell, on the phase error low-passed over a quarter
        # cycle (the per-sample estimate carries the sensor noise and the intra-cycle ripple).
        if not active or self._roll_priority:
            self._locked = False
            self._below_since = None
            self._err_f = None
        else:
            mean_f = max(0.5 * (fl + fr), 1e-3)
            if self._err_f is None or dt <= 0.0:
                self._err_f = err
            else:
                self._err_f = wrap_pi(self._err_f + min(1.0, 4.0 * mean_f * dt) * wrap_pi(err - self._err_f))
            err_l = self._err_f
            if abs(err_l) > c.unlock_threshold_rad:
                self._locked = False
                self._below_since = None
            elif abs(err_l) < c.lock_threshold_rad:
                if self._below_since is None:
                    self._below_since = t
                if not self._locked and t - self._below_since >= c.lock_dwell_cycles / mean_f:
                    self._locked = True
            else:
                self._below_since = None
        if self._locked and state == 'acquiring':
            state = 'locked'
        return SyncStatus(t, float(fl), float(fr), float(left.phase_rad), float(right.phase_rad), float(err),
                          bool(self._locked), state, float(delta), (float(cmd[0]), float(cmd[1])),
                          float(amp), bool(amp_sat),
                          float(min(max(self._integral_trim(mean_u), -c.trim_max_acquire), c.trim_max_acquire)),
                          float(mean_u))

    def _apply(self, dem: np.ndarray, delta: float) -> Tuple[float, float]:
        """left - delta, right + delta; a side that saturates hands the rest to the other side."""
        lo, hi = self.config.motor_min, self.config.motor_max
        want_l, want_r = dem[0] - delta, dem[1] + delta
        l = min(max(want_l, lo), hi)
        r = min(max(want_r, lo), hi)
        # Redistribute what one side could not take (the differential is preserved, the
        # collective yields).
        r = min(max(r - (want_l - l), lo), hi) if want_l != l else r
        l = min(max(l + (r - want_r), lo), hi) if want_r != r and want_l == l else l
        return float(l), float(r)
