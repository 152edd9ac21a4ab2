"""Parameter tables of the three control nodes (pure: no rclpy).

One table per node maps each ROS parameter name to a field of a core config dataclass,
with its description (unit) and allowed range or choices. The defaults are the dataclass
defaults, so the cores, the ROS descriptors and config/control.yaml cannot drift apart
(test/control/test_config.py checks the YAML against these tables). The cores' own
validation (``__post_init__``) stays the authority for cross-field rules; the nodes turn
its ValueError into a refused parameter change.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .dihedral import DihedralServoConfig
from .mixers import (GlideAeroModel, Geometry, MixerConfig, ModePriorities, PolynomialUnitModel)
from .modes import ModeConfig
from .pll import EstimatorConfig, SyncConfig
from .servo_monitor import ServoMonitorConfig
from .sync_health import SyncHealthConfig

PI = math.pi


@dataclass(frozen=True)
class Spec:
    """A ROS parameter: ``name`` -> ``target`` (config class key) . ``field``."""

    name: str
    target: str
    field: str
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Optional[Tuple[str, ...]] = None
    default: Any = None          # filled from the dataclass default


def _defaults(cls) -> Dict[str, Any]:
    inst = cls()
    return {f.name: getattr(inst, f.name) for f in dataclasses.fields(cls)}


def _ros_value(v):
    if v is None:                 # optional override: -1 = not set
        return -1.0
    if isinstance(v, tuple):
        return [float(x) for x in v]
    if isinstance(v, ModePriorities):
        return [float(x) for x in v.as_array()]
    return v


def _table(rows, classes) -> List[Spec]:
    out = []
    for name, target, fld, desc, lo, hi, choices in rows:
        d = _defaults(classes[target])[fld]
        out.append(Spec(name, target, fld, desc, lo, hi, choices, _ros_value(d)))
    return out


def _r(name, target, fld, desc, lo=None, hi=None, choices=None):
    return (name, target, fld, desc, lo, hi, tuple(choices) if choices else None)


# ----------------------------------------------------------------------------- wing_sync
WING_SYNC_CLASSES = {'estimator': EstimatorConfig, 'sync': SyncConfig, 'health': SyncHealthConfig}
WING_SYNC = _table([
    _r('estimator.min_frequency_hz', 'estimator', 'min_frequency_hz', 'lowest flapping frequency tracked, Hz', 0.1, 100.0),
    _r('estimator.max_frequency_hz', 'estimator', 'max_frequency_hz', 'highest flapping frequency tracked, Hz', 0.1, 200.0),
    _r('estimator.measurement_noise_rad', 'estimator', 'measurement_noise_rad', 'phi sensor noise (1 sigma), rad', 1e-6, 1.0),
    _r('estimator.phase_noise_rad2_per_s', 'estimator', 'phase_noise_rad2_per_s', 'phase process noise density, rad^2/s', 0.0, 1e9),
    _r('estimator.frequency_noise_rel', 'estimator', 'frequency_noise_rel', 'frequency random walk, relative (q = rel * omega^3)', 0.0, 1e9),
    _r('estimator.offset_noise_rad2_per_s', 'estimator', 'offset_noise_rad2_per_s', 'stroke offset process noise, rad^2/s', 0.0, 1e9),
    _r('estimator.amplitude_noise_rad2_per_s', 'estimator', 'amplitude_noise_rad2_per_s', 'stroke amplitude process noise, rad^2/s', 0.0, 1e9),
    _r('estimator.min_amplitude_rad', 'estimator', 'min_amplitude_rad', 'smaller half-strokes count as not flapping, rad', 0.0, PI),
    _r('estimator.extremum_hysteresis_rad', 'estimator', 'extremum_hysteresis_rad', 'hysteresis of the reversal detector (initialisation), rad', 0.0, PI),
    _r('estimator.innovation_gate_sigma', 'estimator', 'innovation_gate_sigma', 'outlier gate, innovation sigmas', 1.0, 100.0),
    _r('estimator.outlier_skip_samples', 'estimator', 'outlier_skip_samples', 'consecutive far-off samples skipped as outliers', 0, 100),
    _r('estimator.max_consecutive_rejects', 'estimator', 'max_consecutive_rejects', 'then re-initialise', 1, 10000),
    _r('estimator.max_frequency_disagreement', 'estimator', 'max_frequency_disagreement', 'EKF vs half-period frequency, relative (harmonic-lock guard)', 0.01, 10.0),
    _r('estimator.max_reject_fraction', 'estimator', 'max_reject_fraction', 'of the last 64 samples, then re-initialise', 0.0, 1.0),
    _r('estimator.max_gap_s', 'estimator', 'max_gap_s', 'a longer gap between samples re-initialises, s', 1e-4, 10.0),
    _r('estimator.stale_timeout_s', 'estimator', 'stale_timeout_s', 'no sample for longer: estimate invalid, s', 1e-4, 10.0),
    _r('estimator.converged_phase_sigma_rad', 'estimator', 'converged_phase_sigma_rad', 'phase sigma below which the estimate is valid, rad', 1e-4, PI),
    _r('estimator.freeze_band_rad', 'estimator', 'freeze_band_rad', 'samples within this of each other count as one repeated value (frozen sensor), rad', 0.0, 0.1),
    _r('estimator.freeze_window_s', 'estimator', 'freeze_window_s', 'one value repeated this long while flapping: frozen sensor, estimate invalid, s', 1e-4, 10.0),
    _r('sync.plant_gain_rad_per_s', 'sync', 'plant_gain_rad_per_s', 'd(omega)/d(throttle) of one wing, rad/s per unit (gain design)', 1e-3, 1e4),
    _r('sync.plant_time_constant_s', 'sync', 'plant_time_constant_s', 'wing speed time constant, s (bounds the loop bandwidth)', 1e-4, 10.0),
    _r('sync.loop_bandwidth_hz', 'sync', 'loop_bandwidth_hz', 'phase-loop natural frequency, Hz (<= 0.5/(2 pi tau))', 1e-3, 50.0),
    _r('sync.loop_damping', 'sync', 'loop_damping', 'phase-loop damping ratio', 0.2, 5.0),
    _r('sync.kp_per_rad', 'sync', 'kp_per_rad', 'explicit P gain, throttle per rad (-1: designed from the plant model)', -1.0, 1e3),
    _r('sync.ki_per_rad_s', 'sync', 'ki_per_rad_s', 'explicit I gain, throttle per rad s (-1: designed)', -1.0, 1e3),
    _r('sync.kd_per_rad_per_s', 'sync', 'kd_per_rad_per_s', 'explicit D gain on the frequency difference (-1: none)', -1.0, 1e3),
    _r('sync.trim_max_acquire', 'sync', 'trim_max_acquire', 'differential trim bound while acquiring, throttle per wing', 0.0, 1.0),
    _r('sync.trim_max_locked', 'sync', 'trim_max_locked', 'differential trim bound once locked, throttle per wing', 0.0, 1.0),
    _r('sync.integral_mode', 'sync', 'integral_mode', "mismatch integral: 'relative' (scales with throttle) or 'absolute'", choices=('relative', 'absolute')),
    _r('sync.integral_zone_rad', 'sync', 'integral_zone_rad', 'integrate the phase error only below this, rad', 0.0, PI),
    _r('sync.integral_steady_hz', 'sync', 'integral_steady_hz', 'outside the integral zone, integrate while the frequency difference of the wings is below this (a steady error: a motor mismatch), Hz', 0.0, 10.0),
    _r('sync.lock_threshold_rad', 'sync', 'lock_threshold_rad', 'locked below this phase error (after the dwell), rad', 0.0, PI),
    _r('sync.unlock_threshold_rad', 'sync', 'unlock_threshold_rad', 'unlocked above this phase error, rad', 0.0, PI),
    _r('sync.lock_dwell_cycles', 'sync', 'lock_dwell_cycles', 'cycles below the lock threshold before locked', 0.0, 100.0),
    _r('sync.min_lock_frequency_hz', 'sync', 'min_lock_frequency_hz', 'no lock below this flapping frequency, Hz', 0.0, 100.0),
    _r('sync.roll_release_threshold', 'sync', 'roll_release_threshold', 'cycle-averaged mixer differential (u_l-u_r)/2 that gives roll priority', 0.0, 1.0),
    _r('sync.roll_resume_threshold', 'sync', 'roll_resume_threshold', 'phase locking resumes below this differential', 0.0, 1.0),
    _r('sync.roll_actuation', 'sync', 'roll_actuation', "how the differential (roll) reaches the motors: 'differential' (as demanded) or 'split_cycle' (phase-locked modulation at twice the flapping frequency, no phase slip)", choices=('differential', 'split_cycle')),
    _r('sync.split_cycle_gain', 'sync', 'split_cycle_gain', "split_cycle: modulation amplitude per unit of differential (u_l-u_r)/2, -", 0.0, 100.0),
    _r('sync.split_cycle_phase_rad', 'sync', 'split_cycle_phase_rad', 'split_cycle: modulation phase p in a cos(2 psi + p), rad', -2 * PI, 2 * PI),
    _r('sync.split_cycle_max_amplitude', 'sync', 'split_cycle_max_amplitude', 'split_cycle: largest modulation amplitude, throttle', 0.0, 1.0),
    _r('sync.motor_min', 'sync', 'motor_min', 'lowest motor command while flapping', -1.0, 1.0),
    _r('sync.motor_max', 'sync', 'motor_max', 'highest motor command', -1.0, 1.0),
    _r('health.weak_motor_fraction', 'health', 'weak_motor_fraction', 'differential trim beyond this fraction of the mean demand, on one side: weak motor reported', 0.0, 10.0),
    _r('health.weak_motor_clear_fraction', 'health', 'weak_motor_clear_fraction', 'a reported weak motor clears below this fraction', 0.0, 10.0),
    _r('health.weak_motor_window_s', 'health', 'weak_motor_window_s', 'the fraction must hold this long to report (and to clear), s', 0.0, 60.0),
    _r('health.acquire_warn_s', 'health', 'acquire_warn_s', 'enabled and not locked for this long: diagnostics WARN, s', 0.0, 600.0),
    _r('health.min_demand', 'health', 'min_demand', 'the mismatch is not judged below this mean motor demand', 0.0, 1.0),
], WING_SYNC_CLASSES)

# ----------------------------------------------------------------------------- mode_manager
_MIXER_CLASSES = {'geometry': Geometry, 'unit': PolynomialUnitModel, 'glide': GlideAeroModel,
                  'mixer': MixerConfig, 'modes': ModeConfig, 'tilt_monitor': ServoMonitorConfig}
MODE_MANAGER = _table([
    _r('geometry.d_y_m', 'geometry', 'd_y_m', 'lateral offset D_y of each unit centre, m (Table I)', 0.0, 0.5),
    _r('geometry.d_z_m', 'geometry', 'd_z_m', 'height D_z of the units above the CoM, m (Table I)', -0.5, 0.5),
    _r('unit.thrust_coeffs_n', 'unit', 'thrust_coeffs_n', 'per-unit thrust T(u) = sum c_k u^k, N (fit to the rig)', -100.0, 100.0),
    _r('unit.lift_centre_m', 'unit', 'lift_centre_m', 'xbar: lift centre along X_S (T_y = -xbar F_z), m', 0.0, 0.5),
    _r('unit.spanwise_force_per_thrust', 'unit', 'spanwise_force_per_thrust', 'F_x / T of a unit (frame S)', -1.0, 1.0),
    _r('unit.torque_x_per_thrust_m', 'unit', 'torque_x_per_thrust_m', 'T_x / T of a unit (asymmetry), m', -0.5, 0.5),
    _r('glide.pitch_limit_rad', 'glide', 'pitch_limit_rad', 'passive pitch limit theta_max, rad (alpha = pi/2 - theta_max - beta)', 0.0, PI / 2),
    _r('glide.lift_at_zero_aoa_n', 'glide', 'lift_at_zero_aoa_n', 'single-wing lift at alpha = 0, reference airspeed, N (Table II fit)', -100.0, 100.0),
    _r('glide.lift_slope_n_per_rad', 'glide', 'lift_slope_n_per_rad', 'd lift / d alpha, N/rad (Table II fit)', -100.0, 100.0),
    _r('glide.drag_at_zero_aoa_n', 'glide', 'drag_at_zero_aoa_n', 'single-wing drag at alpha = 0, N (Table II fit)', -100.0, 100.0),
    _r('glide.drag_slope_n_per_rad', 'glide', 'drag_slope_n_per_rad', 'd drag / d alpha, N/rad (Table II fit)', -100.0, 100.0),
    _r('glide.reference_airspeed_mps', 'glide', 'reference_airspeed_mps', 'airspeed of the lift/drag data, m/s', 1e-3, 100.0),
    _r('glide.aero_centre_span_m', 'glide', 'aero_centre_span_m', 'aerodynamic centre outboard of the unit, m', 0.0, 1.0),
    _r('glide.aero_centre_x_m', 'glide', 'aero_centre_x_m', 'aerodynamic centre ahead of the CoM (negative: aft), m', -1.0, 1.0),
    _r('mixer.motor_min_flapping', 'mixer', 'motor_min_flapping', 'lowest motor command while flapping', 0.0, 1.0),
    _r('mixer.motor_max', 'mixer', 'motor_max', 'highest motor command', 0.0, 1.0),
    _r('mixer.tilt_limit_rad', 'mixer', 'tilt_limit_rad', 'stroke-plane tilt limit, rad', 0.0, PI / 2),
    _r('mixer.directional_approach', 'mixer', 'directional_approach', "directional flight: 'A' (body tilted, hover allocation) or 'B' (upright, stroke planes tilted)", choices=('A', 'B')),
    _r('mixer.cruise_tilt_rad', 'mixer', 'cruise_tilt_rad', 'approach B: stroke-plane tilt at cruise, rad', 0.0, math.radians(85.0)),
    _r('mixer.cruise_trim_moment_balanced', 'mixer', 'cruise_trim_moment_balanced', 'approach B: moments are about the cruise trim (its pitching moment taken as balanced)'),
    _r('mixer.glide_trim_aoa_rad', 'mixer', 'glide_trim_aoa_rad', 'glide: trim angle of attack, rad', -PI / 4, PI / 2),
    _r('mixer.glide_aoa_min_rad', 'mixer', 'glide_aoa_min_rad', 'glide: lowest angle of attack, rad', -PI / 4, PI / 2),
    _r('mixer.glide_aoa_max_rad', 'mixer', 'glide_aoa_max_rad', 'glide: highest angle of attack, rad', -PI / 4, PI / 2),
    _r('mixer.glide_airspeed_mps', 'mixer', 'glide_airspeed_mps', 'glide: airspeed for the effectiveness, m/s', 0.0, 100.0),
    _r('mixer.glide_trim_moment_balanced', 'mixer', 'glide_trim_moment_balanced', 'glide: moments are about the aerodynamic trim'),
    _r('mixer.motor_rate_per_s', 'mixer', 'motor_rate_per_s', 'motor command rate limit, 1/s', 1e-6, 1e3),
    _r('mixer.tilt_rate_rad_per_s', 'mixer', 'tilt_rate_rad_per_s', 'tilt command rate limit, rad/s', 1e-6, 1e3),
    _r('mixer.max_force_demand_n', 'mixer', 'max_force_demand_n', 'larger |force.z| demands are refused as invalid, N', 1e-6, 1e3),
    _r('mixer.max_moment_demand_nm', 'mixer', 'max_moment_demand_nm', 'larger |moment| demands are refused as invalid, N m', 1e-6, 1e2),
    _r('mixer.newton_iterations', 'mixer', 'newton_iterations', 'Gauss-Newton steps per allocation', 1, 20),
    _r('mixer.regularisation', 'mixer', 'regularisation', 'pull toward the trim (resolves redundancy)', 0.0, 1.0),
    _r('mixer.hover_priorities', 'mixer', 'hover_priorities', 'hover/A axis weights [thrust, roll, pitch, yaw]; larger = yields later', 0.0, 1e6),
    _r('mixer.directional_b_priorities', 'mixer', 'directional_b_priorities', 'approach B axis weights [thrust, roll, pitch, yaw]', 0.0, 1e6),
    _r('mixer.glide_priorities', 'mixer', 'glide_priorities', 'glide axis weights [thrust, roll, pitch, yaw]', 0.0, 1e6),
    _r('modes.spin_up_s', 'modes', 'spin_up_s', 'IDLE->HOVER motor ramp, s', 0.0, 60.0),
    _r('modes.lock_timeout_s', 'modes', 'lock_timeout_s', 'then wait at most this long for the PLL lock, s', 0.0, 60.0),
    _r('modes.directional_blend_s', 'modes', 'directional_blend_s', 'HOVER<->DIRECTIONAL blend, s', 0.0, 60.0),
    _r('modes.glide_entry_s', 'modes', 'glide_entry_s', 'flapping -> GLIDE blend (motors ramp down), s', 0.0, 60.0),
    _r('modes.wing_stop_timeout_s', 'modes', 'wing_stop_timeout_s', 'then wait at most this long for the wings to stop, s', 0.0, 60.0),
    _r('modes.glide_exit_s', 'modes', 'glide_exit_s', 'GLIDE -> HOVER spin-up blend, s', 0.0, 60.0),
    _r('modes.stop_s', 'modes', 'stop_s', 'any -> IDLE ramp, s', 0.0, 60.0),
    _r('modes.allow_glide_from_hover', 'modes', 'allow_glide_from_hover', 'GLIDE may be entered from HOVER'),
    _r('modes.allow_glide_from_idle', 'modes', 'allow_glide_from_idle', 'GLIDE may be entered from IDLE (rig tests of the servo)'),
    _r('modes.require_lock_for_directional', 'modes', 'require_lock_for_directional', 'DIRECTIONAL needs the PLL lock'),
    _r('tilt_monitor.enabled', 'tilt_monitor', 'enabled', 'compare the measured tilts (wings/joint_states left_tilt/right_tilt) with the commands; pin a stuck or slow servo in the mixer'),
    _r('tilt_monitor.servo_rate_rad_per_s', 'tilt_monitor', 'servo_rate_rad_per_s', 'slew of a healthy tilt servo (the model the feedback is held against), rad/s', 0.01, 1000.0),
    _r('tilt_monitor.max_lag_s', 'tilt_monitor', 'max_lag_s', 'the tilt feedback may lag the servo model by up to this, s', 0.0, 2.0),
    _r('tilt_monitor.error_threshold_rad', 'tilt_monitor', 'error_threshold_rad', 'a servo further than this from the model (lag envelope) is not following, rad', 1e-4, 1.0),
    _r('tilt_monitor.recover_error_rad', 'tilt_monitor', 'recover_error_rad', 'a probed servo within this of the probe target follows again, rad (<= error_threshold_rad)', 1e-4, 1.0),
    _r('tilt_monitor.detect_time_s', 'tilt_monitor', 'detect_time_s', 'not following for this long: stuck or slow; also the probe evaluation window, s', 0.0, 10.0),
    _r('tilt_monitor.stuck_motion_rad', 'tilt_monitor', 'stuck_motion_rad', 'moved less than this while not following: stuck (else slow), rad', 0.0, 1.0),
    _r('tilt_monitor.probe_period_s', 'tilt_monitor', 'probe_period_s', 'a faulty servo is probed (pin moved by probe_step_rad) this often, s', 0.01, 600.0),
    _r('tilt_monitor.probe_step_rad', 'tilt_monitor', 'probe_step_rad', 'probe step toward the trim tilt, rad (>= recover_error_rad)', 1e-4, PI / 4),
], _MIXER_CLASSES)

# ----------------------------------------------------------------------------- dihedral_servo
DIHEDRAL_CLASSES = {'servo': DihedralServoConfig}
_SERVO_DESC = {
    'variant': ("'improved' (friction-compensating, default) or 'paper' (P with +-10 deg deadzone)", None, None, ('paper', 'improved')),
    'phi_min_rad': ('lowest flapping-angle setpoint, rad', -PI, 0.0, None),
    'phi_max_rad': ('highest flapping-angle setpoint, rad', 0.0, PI, None),
    'command_max': ('|motor command| limit of the improved servo', 0.0, 1.0, None),
    'paper_kp_per_rad': ('paper: P gain, command per rad', 0.0, 100.0, None),
    'paper_deadzone_rad': ('paper: deadzone half-width, rad', 0.0, PI / 2, None),
    'paper_command_max': ('paper: |motor command| limit', 0.0, 1.0, None),
    'hold_band_rad': ('leave HOLD above this error, rad', 0.0, PI / 4, None),
    'settle_band_rad': ('enter HOLD below this error (wing still), rad', 0.0, PI / 4, None),
    'settle_speed_rad_s': ('still = slower than this, rad/s', 1e-6, 1e5, None),
    'position_gain_per_s': ('speed reference per rad of error, 1/s', 1e-6, 1e5, None),
    'max_speed_rad_s': ('speed reference cap, rad/s', 1e-6, 1e5, None),
    'braking_accel_rad_s2': ('speed reference <= sqrt(2 a abs(e)), rad/s^2', 1e-6, 1e5, None),
    'coulomb_command': ('command that just keeps the wing sliding (friction feed-forward)', 0.0, 1.0, None),
    'breakaway_command': ('first breakaway kick (static friction)', 0.0, 1.0, None),
    'kick_ramp_per_s': ('kick growth while stuck, 1/s', 0.0, 1e3, None),
    'kick_max': ('largest kick', 0.0, 1.0, None),
    'speed_per_command_rad_s': ('phi_dot per unit command above the Coulomb level, rad/s', 1e-6, 1e5, None),
    'speed_gain': ('command per rad/s of speed error', 0.0, 1.0, None),
    'moving_speed_rad_s': ('speed above which the wing counts as moving (no window yet), rad/s', 1e-6, 1e5, None),
    'integral_gain_per_rad_s': ('load integral, command per rad of speed error', 0.0, 1e3, None),
    'integral_max': ('load bias limit', 0.0, 1.0, None),
    'hold_creep_gain': ('load bias gain while creeping in HOLD, command per rad s', 0.0, 1e4, None),
    'estimation_window_s': ('phi / phi_dot line-fit window, s', 0.0, 1.0, None),
    'motion_window_s': ('stuck = moved less than the threshold in this window, s', 0.0, 1.0, None),
    'motion_threshold_rad': ('motion threshold, rad', 0.0, PI / 4, None),
    'stroke_min_rad': ('mechanism stroke minimum (dead point), rad', -PI, 0.0, None),
    'stroke_max_rad': ('mechanism stroke maximum (dead point), rad', 0.0, PI, None),
    'dead_point_zone_rad': ('near a dead point the crank half may change, rad', 0.0, PI / 4, None),
    'branch_check_command': ('branch re-check: smallest command', 0.0, 1.0, None),
    'branch_check_samples': ('branch re-check: samples moving against the command', 1, 1000, None),
}
DIHEDRAL_SERVO = _table([_r(f'servo.{k}', 'servo', k, d, lo, hi, ch) for k, (d, lo, hi, ch) in _SERVO_DESC.items()],
                        DIHEDRAL_CLASSES)


# ----------------------------------------------------------------------------- building configs
def _coerce(spec: Spec, value):
    if spec.lo == -1.0 and spec.default == -1.0 and float(value) < 0.0:
        return None               # optional override not set
    if isinstance(spec.default, list):
        return tuple(float(v) for v in value)
    if isinstance(spec.default, bool):
        return bool(value)
    if isinstance(spec.default, int) and not isinstance(spec.default, bool):
        return int(value)
    if isinstance(spec.default, float):
        return float(value)
    return value


def build(specs: Sequence[Spec], values: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    """Group flat parameter values by target: {'sync': {'loop_bandwidth_hz': 2.0, ...}, ...}."""
    out: Dict[str, Dict[str, Any]] = {}
    for s in specs:
        v = values.get(s.name, s.default)
        out.setdefault(s.target, {})[s.field] = _coerce(s, v)
    return out


def wing_sync_configs(values: Dict[str, Any]) -> Tuple[EstimatorConfig, SyncConfig]:
    g = build(WING_SYNC, values)
    return EstimatorConfig(**g['estimator']), SyncConfig(**g['sync'])


def wing_sync_health_config(values: Dict[str, Any]) -> SyncHealthConfig:
    return SyncHealthConfig(**build(WING_SYNC, values)['health'])


def mode_manager_configs(values: Dict[str, Any]) -> Tuple[MixerConfig, ModeConfig]:
    g = build(MODE_MANAGER, values)
    mixer = dict(g['mixer'])
    for key in ('hover_priorities', 'directional_b_priorities', 'glide_priorities'):
        w = mixer[key]
        if len(w) != 4:
            raise ValueError(f'mixer.{key} must have 4 weights [thrust, roll, pitch, yaw], got {len(w)}')
        mixer[key] = ModePriorities(*w)
    cfg = MixerConfig(geometry=Geometry(**g['geometry']), unit=PolynomialUnitModel(**g['unit']),
                      glide=GlideAeroModel(**g['glide']), **mixer)
    return cfg, ModeConfig(**g['modes'])


def servo_monitor_config(values: Dict[str, Any]) -> ServoMonitorConfig:
    """The mode manager's tilt-servo monitor (``tilt_monitor.*``)."""
    return ServoMonitorConfig(**build(MODE_MANAGER, values).get('tilt_monitor', {}))


def dihedral_servo_config(values: Dict[str, Any]) -> DihedralServoConfig:
    return DihedralServoConfig(**build(DIHEDRAL_SERVO, values)['servo'])
