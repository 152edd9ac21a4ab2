"""Parameters: paper defaults, validation messages, the flat mapping the ROS node uses."""
import math

import pytest

from tiltwing_sim.params import MotorParams, SimParams, describe


def test_defaults_are_the_papers_and_validate():
    p = SimParams().validate()
    assert p.wing.span_m == 0.130 and p.wing.chord_m == 0.060          # Table I wing
    assert p.wing.mass_kg == pytest.approx(0.65e-3)                      # 650 mg
    assert math.degrees(p.wing.pitch_limit_rad) == pytest.approx(40.0)   # +-40 deg
    assert math.degrees(p.mechanism.amplitude_rad) == pytest.approx(190.0)
    assert p.motor.kv_rpm_per_v == 7500 and p.motor.supply_voltage_v == 3.7 and p.motor.gear_ratio == 19
    assert p.body.mass_kg == 0.030 and p.body.d_y_m == 0.020 and p.body.d_z_m == 0.030
    assert p.aero_model.rho_kg_m3 == 1.225 and p.aero_model.rotational_coefficient == 1.55
    assert math.degrees(p.servo.limit_rad) == pytest.approx(90.0)
    # noise is off by default
    assert p.imu_accel_noise_mps2 == p.imu_gyro_noise_rad_s == p.joint_noise_rad == 0.0


def test_motor_constants_from_kv():
    m = MotorParams()
    assert m.k_t == pytest.approx(60.0 / (2 * math.pi * 7500), rel=1e-12)     # 1.2732e-3 N m/A
    no_load_rpm = m.supply_voltage_v * m.kv_rpm_per_v
    assert no_load_rpm == pytest.approx(27750)                                   # paper: 27,750 rpm
    assert no_load_rpm / 60 / m.gear_ratio == pytest.approx(24.3, abs=0.1)      # paper: "ca. 24 Hz"


@pytest.mark.parametrize('key,value,fragment', [
    ('wing.span_m', -0.1, 'wing.span_m'),
    ('dt_s', 1.0, 'dt_s'),
    ('motor.kv_scale', [1.0, 3.0], 'motor.kv_scale'),
    ('mechanism.zero_offset_rad', [0.1], 'expected 2 values'),
    ('plant_mode', 'flying', "['rig', 'free']"),
])
def test_validation_names_field_and_range(key, value, fragment):
    with pytest.raises(ValueError) as e:
        SimParams.from_flat({key: value})
    assert fragment in str(e.value)
    if isinstance(value, float) and key != 'plant_mode':
        assert '[' in str(e.value) and ']' in str(e.value)    # allowed range is in the message


def test_unknown_key_is_rejected_with_a_suggestion():
    with pytest.raises(ValueError, match=r"unknown parameter 'wing.span'.*wing.span_m"):
        SimParams.from_flat({'wing.span': 0.1})


def test_type_errors():
    with pytest.raises(ValueError, match='bool'):
        SimParams.from_flat({'gravity': 1})
    with pytest.raises(ValueError, match='integer'):
        SimParams.from_flat({'wing.n_elements': 12.5})
    with pytest.raises(ValueError, match='finite'):
        SimParams.from_flat({'wing.span_m': float('nan')})


def test_flat_round_trip_and_coercion():
    p = SimParams.from_flat({'wing.n_elements': 24.0, 'wind_mps': [1, 2, 3], 'motor.kv_scale': [0.97, 1.03],
                             'plant_mode': 'free'})
    assert p.wing.n_elements == 24 and isinstance(p.wing.n_elements, int)
    assert p.wind_mps == (1.0, 2.0, 3.0) and p.motor.kv_scale == (0.97, 1.03)
    assert SimParams.from_flat(p.to_flat()) == p
    keys = {row[0] for row in describe()}
    assert keys == set(SimParams().to_flat())
    assert all(row[2] for row in describe())          # every parameter has a unit (or '-')
