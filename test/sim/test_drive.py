"""Drive: DC motor constants, ESC map, stiction, per-wing mismatch, ideal drive."""
import math

import numpy as np
import pytest

from tiltwing_sim.motor import DCMotor, ideal_crank_rate
from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant


def _run(flat, cmd, seconds, tilt=(0.0, 0.0)):
    plant = Plant(SimParams.from_flat(flat))
    psi0 = plant.crank_rad
    plant.run(int(seconds / plant.dt_s), cmd, tilt)
    return plant, np.subtract(plant.crank_rad, psi0)


def test_esc_map_and_motor_law():
    m = DCMotor.from_params(SimParams().motor, 0)
    assert math.isnan(m.voltage(0.03))                        # inside the deadband: open
    assert m.voltage(1.0) == pytest.approx(3.7) and m.voltage(-1.0) == pytest.approx(-3.7)
    assert m.voltage(2.0) == pytest.approx(3.7)               # clamped
    assert m.torque(3.7, m.no_load_speed(3.7)) == pytest.approx(0.0, abs=1e-15)
    assert m.torque(3.7, 0.0) == pytest.approx(m.stall_torque())
    assert m.torque(float('nan'), 100.0) == 0.0


def test_stiction_holds_below_breakaway_and_releases_above():
    m = DCMotor.from_params(SimParams().motor, 0)
    u_break = m.breakaway_command()
    assert 0.1 < u_break < 0.3                                # "large static friction"
    below, above = u_break - 0.03, u_break + 0.1
    _, dpsi = _run({}, (below, -below), 0.5)
    assert np.all(dpsi == 0.0)                                # not a microradian of creep
    plant, dpsi = _run({}, (above, -above), 0.5)
    assert dpsi[0] > 1.0 and dpsi[1] < -1.0                   # moves, both directions
    # the wing pitch is still free while the crank is stuck (gravity, wind act on it)
    # (at mid-stroke, where the head wind loads the wing broadside)
    plant, _ = _run({'wind_mps': (-6.0, 0.0, 0.0), 'mechanism.initial_crank_rad': (0.0, 0.0)},
                    (below, below), 0.3, tilt=(0.6, 0.6))
    assert all(plant._stuck) and abs(plant._th[0]) == pytest.approx(plant.params.wing.pitch_limit_rad)


def test_coulomb_friction_stops_a_coasting_crank():
    plant = Plant(SimParams())
    plant.run(300, (1.0, 1.0), (0, 0))
    assert plant._psid[0] > 30
    plant.run(400, (0.0, 0.0), (0, 0))                        # ESC open: friction and air stop it
    assert plant._psid[0] == 0.0 and plant._stuck[0]


def test_per_wing_motor_mismatch_changes_that_wing_only():
    # -5 % KV (= +5 % K_t, K_e): near 10.5 Hz the resistive drop (~2.1 V) exceeds the back EMF
    # (~1.6 V), so the extra torque per ampere wins and that wing runs slightly faster
    plant, dpsi = _run({'motor.kv_scale': [1.0, 0.95]}, (1.0, 1.0), 1.0)
    assert dpsi[1] > dpsi[0] * 1.001
    plant2, dpsi2 = _run({'motor.resistance_scale': [1.0, 1.05], 'motor.friction_scale': [1.0, 1.0]}, (1.0, 1.0), 1.0)
    assert dpsi2[1] < dpsi2[0]
    plant3, dpsi3 = _run({}, (1.0, 1.0), 1.0)
    assert dpsi3[0] == dpsi3[1]                               # identical motors stay identical


def test_zero_offset_per_wing_shifts_the_stroke():
    plant = Plant(SimParams.from_flat({'motor_model': 'ideal', 'mechanism.zero_offset_rad': [math.radians(-5), 0.0]}))
    phis = []
    for _ in range(200):
        plant.step((1.0, 1.0), (0, 0))
        phis.append(plant.output().flap_rad)
    phis = np.degrees(np.array(phis))
    assert phis[:, 0].max() == pytest.approx(90.0, abs=0.2) and phis[:, 0].min() == pytest.approx(-100.0, abs=0.2)
    assert phis[:, 1].max() == pytest.approx(95.0, abs=0.2)


def test_ideal_drive_is_constant_crank_speed_scaled_by_command():
    assert ideal_crank_rate(10.0, 0.5) == pytest.approx(2 * math.pi * 5.0)
    plant, dpsi = _run({'motor_model': 'ideal', 'ideal_frequency_hz': 10.0}, (1.0, -0.5), 0.4)
    assert dpsi[0] == pytest.approx(2 * math.pi * 10.0 * 0.4, rel=1e-3)
    assert dpsi[1] == pytest.approx(-2 * math.pi * 5.0 * 0.4, rel=1e-3)


def _glide_wind(flat, tilt_rad, cmd=(0.0, 0.0), ramp_s=0.5, rest_s=0.5):
    """Crank at mid-stroke, stroke planes tilted, the 6 m/s head wind ramped up (as a fan spins up)."""
    plant = Plant(SimParams.from_flat({'mechanism.initial_crank_rad': (0.0, 0.0), **flat}))
    n = int(ramp_s / plant.dt_s)
    for i in range(n):
        plant.wind_mps = (-6.0 * (i + 1) / n, 0.0, 0.0)
        plant.step(cmd, (tilt_rad, tilt_rad))
    plant.run(int(rest_s / plant.dt_s), cmd, (tilt_rad, tilt_rad))
    return plant


@pytest.mark.parametrize('tilt_deg', [25.0, 40.0])
def test_load_dependent_stiction_holds_the_glide_wind_on_the_stuck_crank(tilt_deg):
    """The wind's load on the crank of a wing at rest exceeds the load-independent stiction
    N tau_s, yet the train holds it (paper Table II: held at 6 m/s with the servo idle) because
    the static friction of teeth and bearings grows with the load they carry; without that
    term the same wing is blown back."""
    plant = _glide_wind({}, math.radians(tilt_deg))
    assert plant.crank_rad == (0.0, 0.0) and all(plant._stuck)
    c = plant.crank_load(0)
    parts = [v for k, v in c.items() if k.startswith('aero_')] + [c['gravity'], c['inertial'], c['pitch_coupling']]
    assert c['wing'] == pytest.approx(sum(parts), rel=1e-12, abs=1e-15)
    assert c['hold'] == pytest.approx(c['wing'] + c['motor']) and c['motor'] == 0.0
    assert abs(c['wing']) > c['stiction_const']                 # the old model's limit alone: slips
    assert abs(c['hold']) <= c['stiction_limit']
    assert c['stiction_load'] == pytest.approx(SimParams().motor.static_load_friction * abs(c['wing']))
    assert abs(c['aero_drag'] + c['aero_lift']) > 0.9 * abs(c['wing'])   # translational air load
    old = _glide_wind({'motor.static_load_friction': 0.0}, math.radians(tilt_deg))
    assert old.crank_rad[0] < -0.3                              # blown back, toward -phi


def test_motor_still_moves_the_wing_against_and_with_the_glide_wind():
    for u in (0.5, -0.5):
        plant = _glide_wind({}, math.radians(40.0), ramp_s=0.5, rest_s=0.0)
        plant.run(50, (u, u), (math.radians(40.0),) * 2)
        assert plant.crank_rad[0] * u > 0.05
