"""Physical and numerical parameters of the simulated tiltwing plant (SI units).

Every field carries metadata (unit, allowed range or choices, one-line doc) so
that the same table drives :meth:`SimParams.validate`, the flat ``section.key``
mapping used by the ROS node (:meth:`SimParams.from_flat` / :meth:`to_flat`)
and the parameter table of ``docs/sim_model.md`` (:func:`describe`).

Conventions (see docs/architecture.md): two-element tuples are ``(left,
right)``; angles in rad, lengths in m, masses in kg.  Degrees appear only in
docstrings for orientation.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Tuple


def _p(default, unit: str, doc: str, lo=None, hi=None, choices=None, length=None):
    """Dataclass field with validation metadata (lo/hi inclusive)."""
    meta = dict(unit=unit, doc=doc, lo=lo, hi=hi, choices=choices, length=length)
    return field(default=default, metadata=meta)


class _Validated:
    """Mixin: range/choice/length checks from field metadata."""

    def _check(self, prefix: str) -> None:
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            name = prefix + f.name
            if dataclasses.is_dataclass(val):
                val._check(name + '.')
                continue
            m = f.metadata
            if not m:
                continue
            vals = val if isinstance(val, tuple) else (val,)
            if m.get('length') is not None:
                if not isinstance(val, tuple) or len(val) != m['length']:
                    raise ValueError(f'{name}: expected {m["length"]} values, got {val!r}')
            for v in vals:
                if m.get('choices') is not None:
                    if v not in m['choices']:
                        raise ValueError(f'{name}: {v!r} not one of {list(m["choices"])}')
                    continue
                if isinstance(v, bool) or m.get('lo') is None and m.get('hi') is None:
                    continue
                if not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f'{name}: {v!r} is not a finite number')
                lo, hi = m.get('lo'), m.get('hi')
                if (lo is not None and v < lo) or (hi is not None and v > hi):
                    raise ValueError(f'{name}: {v!r} {m["unit"]} outside allowed range [{lo}, {hi}]')


@dataclass(frozen=True)
class WingParams(_Validated):
    """Rigid rectangular flat-plate wing hinged at its leading edge (LE)."""

    span_m: float = _p(0.130, 'm', 'leading-edge length l_LE (wing span, Table I)', 0.01, 0.5)
    chord_m: float = _p(0.060, 'm', 'chord c (rectangular wing, Table I)', 0.005, 0.3)
    root_offset_m: float = _p(0.005, 'm', 'flapping axis to wing root along the LE (wing joint; assumed)', 0.0, 0.1)
    mass_kg: float = _p(0.00065, 'kg', 'wing mass (paper: 650 mg), uniform plate', 1e-5, 0.02)
    pitch_limit_rad: float = _p(math.radians(40.0), 'rad', 'passive pitch end stop theta_max (+-40 deg)', 0.05, 1.5)
    n_elements: int = _p(12, '-', 'blade elements per wing (midpoint rule)', 2, 400)


@dataclass(frozen=True)
class MechanismParams(_Validated):
    """Scotch yoke + rack and pinion: phi = phi_0 + (amplitude/2) sin(psi)."""

    amplitude_rad: float = _p(math.radians(190.0), 'rad', 'peak-to-peak flapping amplitude (190 deg design; prototype 188 deg)', 0.1, 2 * math.pi)
    zero_offset_rad: Tuple[float, float] = _p((0.0, 0.0), 'rad', 'mid-stroke offset phi_0 per wing (left, right); prototype -5 deg (+89/-99 deg)', -0.8, 0.8, length=2)
    pinion_diameter_m: float = _p(0.008, 'm', 'pinion pitch diameter d_pinion (design helper Eq. 2 only; assumed 16 teeth x module 0.5)', 0.001, 0.05)
    output_inertia_kgm2: float = _p(2e-8, 'kg m^2', 'pinion + wing joint + magnet + rack/yoke, referred to the flapping axis', 0.0, 1e-4)
    initial_crank_rad: Tuple[float, float] = _p((math.pi / 2, math.pi / 2), 'rad',
                                                'crank angle psi at start and Plant.reset, per wing (left, right); pi/2 parks the wings '
                                                'at the front stroke reversal (phi = phi_0 + A/2), as a robot rests; 0 is mid-stroke',
                                                -2 * math.pi, 2 * math.pi, length=2)


@dataclass(frozen=True)
class MotorParams(_Validated):
    """1S BLDC (AP03 7500 KV) as a DC motor behind a duty-cycle ESC and a 19x gear train."""

    kv_rpm_per_v: float = _p(7500.0, 'rpm/V', 'speed constant KV (K_e = K_t = 60/(2 pi KV))', 100.0, 1e5)
    supply_voltage_v: float = _p(3.7, 'V', 'bus voltage (1S, paper PSU 3.7 V)', 0.5, 30.0)
    resistance_ohm: float = _p(1.05, 'ohm', 'winding + ESC resistance; calibrated so 100 % throttle gives ~10.5 Hz (sim_model.md)', 0.01, 100.0)
    rotor_inertia_kgm2: float = _p(2.0e-8, 'kg m^2', 'rotor + gear train inertia at the motor shaft (estimate)', 1e-10, 1e-5)
    gear_ratio: float = _p(19.0, '-', 'reduction motor shaft : crank (paper 19x)', 1.0, 200.0)
    static_friction_nm: float = _p(0.6e-3, 'N m', 'breakaway (stiction) torque of the transmission at the motor shaft', 0.0, 0.1)
    coulomb_friction_nm: float = _p(0.35e-3, 'N m', 'sliding (Coulomb) friction torque at the motor shaft', 0.0, 0.1)
    static_load_friction: float = _p(0.6, '-', 'load-dependent stiction: fraction of the wing\'s load torque on the stuck crank '
                                     'that the train\'s static friction also resists (1 - static backdrive efficiency; '
                                     'estimate sim_model.md, Drive)', 0.0, 1.0)
    viscous_friction_nms: float = _p(1.0e-7, 'N m s/rad', 'viscous friction at the motor shaft', 0.0, 1e-3)
    deadband: float = _p(0.05, '-', 'ESC deadband on |command| (windings open inside it)', 0.0, 0.5)
    kv_scale: Tuple[float, float] = _p((1.0, 1.0), '-', 'per-wing KV scale factor (left, right) for deliberate mismatch', 0.5, 1.5, length=2)
    resistance_scale: Tuple[float, float] = _p((1.0, 1.0), '-', 'per-wing resistance scale factor (left, right)', 0.5, 2.0, length=2)
    friction_scale: Tuple[float, float] = _p((1.0, 1.0), '-', 'per-wing friction scale factor (static, Coulomb, viscous) (left, right)', 0.0, 5.0, length=2)

    @property
    def k_t(self) -> float:
        """Torque constant K_t = back-EMF constant K_e (N m/A = V s/rad)."""
        return 60.0 / (2.0 * math.pi * self.kv_rpm_per_v)


@dataclass(frozen=True)
class BodyParams(_Validated):
    """Rigid body of the free-flying robot (base_link at the centre of mass)."""

    mass_kg: float = _p(0.030, 'kg', 'total mass incl. wings (Table I target 30 g)', 0.001, 1.0)
    d_y_m: float = _p(0.020, 'm', 'lateral offset D_y of each unit centre of rotation', 0.0, 0.2)
    d_z_m: float = _p(0.030, 'm', 'height D_z of the units above the centre of mass', -0.2, 0.2)
    inertia_kgm2: Tuple[float, float, float] = _p((2.99e-5, 2.54e-5, 1.72e-5), 'kg m^2',
                                                  'principal inertia (Ixx, Iyy, Izz) about the CoM, base_link axes (plant.body_inertia_estimate, sim_model.md)', 1e-8, 1.0, length=3)
    ground_enabled: bool = _p(False, '-', 'free mode: ground plane at z = 0 of odom, touched by the landing gear '
                              '(spring-damper feet with Coulomb friction, sim_model.md); the start pose rests on it')
    gear_half_length_m: float = _p(0.030, 'm', 'landing gear: feet at x = +-this (base_link; assumed, the paper gives no gear)', 0.0, 0.5)
    gear_half_width_m: float = _p(0.030, 'm', 'landing gear: feet at y = +-this (base_link)', 0.0, 0.5)
    gear_height_m: float = _p(0.045, 'm', 'landing gear: feet this far below the centre of mass (below the 39 mm battery box)', 0.001, 0.5)
    gear_top_m: float = _p(0.045, 'm', 'hull points at z = +this above the centre of mass (same x, y as the feet): what touches '
                           'the ground when the body lands upside down (the wings do not collide)', 0.0, 0.5)
    gear_stiffness_n_m: float = _p(200.0, 'N/m', 'contact stiffness per foot, normal and tangential (4 feet: 0.37 mm static sag)', 1.0, 1e6)
    gear_damping_ns_m: float = _p(1.0, 'N s/m', 'contact damping per foot, normal and tangential (damping ratio 0.41 of the bounce)', 0.0, 1e4)
    gear_friction: float = _p(0.6, '-', 'Coulomb friction coefficient foot/ground (static = sliding)', 0.0, 5.0)
    launch_cradle: bool = _p(False, '-', 'with ground_enabled: the body starts held in a launch cradle (pose fixed) that lets go '
                             'at the first stroke reversal of the parked crank after a crank cycle whose mean aerodynamic lift exceeded '
                             'the weight (take-off without attitude control on the ground; the gear alone lets the body rock over)')


@dataclass(frozen=True)
class AeroParams(_Validated):
    """Quasi-steady blade-element model of the paper (Eqs. 3-11)."""

    rho_kg_m3: float = _p(1.225, 'kg/m^3', 'air density', 0.1, 2.0)
    rotational_coefficient: float = _p(1.55, '-', 'C_r of the rotational force (Sane & Dickinson 2002)', 0.0, 10.0)
    cl_coeffs: Tuple[float, float, float, float] = _p((0.225, 1.58, 2.13, 0.1257), '-',
                                                      'C_l = a + b sin(k alpha - p), alpha in rad (Dickinson 1999)', -10.0, 10.0, length=4)
    cd_coeffs: Tuple[float, float, float, float] = _p((1.92, 1.55, 2.04, 0.1714), '-',
                                                      'C_d = a - b cos(k alpha - p), alpha in rad (Dickinson 1999)', -10.0, 10.0, length=4)
    cop_model: str = _p('dickson', '-', "chordwise centre of pressure: 'dickson' x/c = 0.05 + 0.82 alpha/pi, or 'fixed'", choices=('dickson', 'fixed'))
    cop_fixed_fraction: float = _p(0.25, '-', "x_cp/c when cop_model = 'fixed' (paper's Simscape: quarter chord)", 0.0, 1.0)
    rotational_cop_fraction: float = _p(0.5, '-', 'x/c where the rotational force acts (assumed mid-chord)', 0.0, 1.0)
    translational: bool = _p(True, '-', 'include translational lift and drag (Eqs. 4-8)')
    rotational: bool = _p(True, '-', 'include the rotational force (Eq. 9)')
    added_mass: bool = _p(True, '-', 'include the added-mass force (Eq. 10)')
    added_mass_model: str = _p('impulse', '-', "'impulse': -d/dt of the fluid impulse (zero cycle mean); 'normal': Eq. 10 normal part only", choices=('impulse', 'normal'))


@dataclass(frozen=True)
class ServoParams(_Validated):
    """Tilt servos: rate-limited tracking of the setpoint."""

    rate_limit_rad_s: float = _p(10.5, 'rad/s', 'slew rate (micro servo 0.1 s / 60 deg)', 0.01, 1000.0)
    limit_rad: float = _p(math.pi / 2, 'rad', 'tilt travel +-limit (+-90 deg)', 0.0, math.pi / 2)


@dataclass(frozen=True)
class SimParams(_Validated):
    """Top-level parameter set of the plant; sub-sections are nested dataclasses."""

    dt_s: float = _p(1.0e-3, 's', 'fixed integration step (1 ms: real-time default; see sim_model.md convergence)', 1e-6, 0.01)
    plant_mode: str = _p('rig', '-', "'rig' (body fixed, load cell) or 'free' (6-DOF rigid body)", choices=('rig', 'free'))
    motor_model: str = _p('dc', '-', "'dc' (BLDC + friction) or 'ideal' (constant crank speed)", choices=('dc', 'ideal'))
    ideal_frequency_hz: float = _p(10.0, 'Hz', 'ideal drive: crank frequency at command 1.0 (scales with command)', 0.0, 100.0)
    wind_mps: Tuple[float, float, float] = _p((0.0, 0.0, 0.0), 'm/s', 'steady air velocity in odom axes (rig: base_link); the paper fan = (-6, 0, 0)', -50.0, 50.0, length=3)
    seed: int = _p(0, '-', 'seed of the sensor-noise generator', 0, 2**32 - 1)
    gravity: bool = _p(True, '-', 'gravity on the body and on the wings')
    aero: bool = _p(True, '-', 'aerodynamic loads on')
    wing_inertia_coupling: bool = _p(True, '-', 'free mode: wing inertial reaction on the body (momentum exchange)')
    imu_accel_noise_mps2: float = _p(0.0, 'm/s^2', 'IMU specific-force white noise std (off by default)', 0.0, 100.0)
    imu_gyro_noise_rad_s: float = _p(0.0, 'rad/s', 'IMU angular-rate white noise std (off by default)', 0.0, 10.0)
    joint_noise_rad: float = _p(0.0, 'rad', 'flap/tilt angle measurement noise std (off by default)', 0.0, 1.0)
    wing: WingParams = field(default_factory=WingParams)
    mechanism: MechanismParams = field(default_factory=MechanismParams)
    motor: MotorParams = field(default_factory=MotorParams)
    body: BodyParams = field(default_factory=BodyParams)
    aero_model: AeroParams = field(default_factory=AeroParams)
    servo: ServoParams = field(default_factory=ServoParams)

    def validate(self) -> 'SimParams':
        """Raise ValueError naming the first bad field and its allowed range."""
        self._check('')
        return self

    def replace(self, **changes) -> 'SimParams':
        return dataclasses.replace(self, **changes)

    def to_flat(self) -> Dict[str, Any]:
        """Flat ``{'section.key': value}`` view (tuples kept as tuples)."""
        return {k: v for k, v, *_ in _walk(self, '')}

    @classmethod
    def from_flat(cls, overrides: Mapping[str, Any], base: 'SimParams' = None) -> 'SimParams':
        """Build from flat overrides, e.g. ``{'wing.span_m': 0.13, 'dt_s': 5e-4}``.

        Unknown keys raise ValueError with the closest known names; values are
        coerced to the field type (lists -> tuples, integral floats -> int) and
        the result is validated.
        """
        base = base if base is not None else cls()
        known = base.to_flat()
        for key in overrides:
            if key not in known:
                close = difflib.get_close_matches(key, list(known), n=3)
                hint = f'; did you mean {close}?' if close else ''
                raise ValueError(f'unknown parameter {key!r}{hint}')
        top: Dict[str, Any] = {}
        sub: Dict[str, Dict[str, Any]] = {}
        for key, val in overrides.items():
            val = _coerce(key, known[key], val)
            if '.' in key:
                sec, name = key.split('.', 1)
                sub.setdefault(sec, {})[name] = val
            else:
                top[key] = val
        for sec, ch in sub.items():
            top[sec] = dataclasses.replace(getattr(base, sec), **ch)
        return dataclasses.replace(base, **top).validate()


def _coerce(key: str, default: Any, val: Any) -> Any:
    if isinstance(default, bool):
        if isinstance(val, bool):
            return val
        raise ValueError(f'{key}: expected a bool, got {val!r}')
    if isinstance(default, tuple):
        if not isinstance(val, (list, tuple)):
            raise ValueError(f'{key}: expected a list of {len(default)} numbers, got {val!r}')
        return tuple(float(v) for v in val)
    if isinstance(default, int):
        if isinstance(val, float) and val.is_integer():
            val = int(val)
        if not isinstance(val, int) or isinstance(val, bool):
            raise ValueError(f'{key}: expected an integer, got {val!r}')
        return val
    if isinstance(default, float):
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ValueError(f'{key}: expected a number, got {val!r}')
        return float(val)
    if isinstance(default, str):
        if not isinstance(val, str):
            raise ValueError(f'{key}: expected a string, got {val!r}')
    return val


def _walk(obj, prefix):
    for f in dataclasses.fields(obj):
        val = getattr(obj, f.name)
        if dataclasses.is_dataclass(val):
            yield from _walk(val, prefix + f.name + '.')
        else:
            m = f.metadata
            yield prefix + f.name, val, m.get('unit', ''), m.get('lo'), m.get('hi'), m.get('choices'), m.get('doc', '')


def describe(params: SimParams = None) -> List[Tuple[str, Any, str, str, str]]:
    """Rows (flat key, default, unit, allowed, description) for docs/ROS descriptors."""
    params = params if params is not None else SimParams()
    rows = []
    for key, val, unit, lo, hi, choices, doc in _walk(params, ''):
        allowed = ' / '.join(map(str, choices)) if choices else ('bool' if isinstance(val, bool) else f'[{lo}, {hi}]')
        rows.append((key, val, unit, allowed, doc))
    return rows
