"""The paper's numbers on the simulated rig (issue 2, 'Must show')."""
import math

import numpy as np
import pytest

from tiltwing_sim import study
from tiltwing_sim.params import SimParams

PAPER_HOVER_LIFT_N = 0.269      # multibody prediction, 10 Hz, 190 deg, +-40 deg, 130 x 60 mm
PAPER_FULL_THROTTLE_HZ = 10.5   # measured at 100 % throttle


@pytest.fixture(scope='module')
def dc_full():
    return study.run_rig(SimParams(), 1.0, 0.0, settle_cycles=4, average_cycles=4)


def test_hover_ideal_motor_lift_matches_multibody_prediction():
    p = SimParams.from_flat({'motor_model': 'ideal', 'ideal_frequency_hz': 10.0})
    r = study.run_rig(p, 1.0, 0.0, settle_cycles=2, average_cycles=3)
    assert r.frequency_hz[0] == pytest.approx(10.0, rel=1e-9)
    assert r.force(0)[2] == pytest.approx(PAPER_HOVER_LIFT_N, rel=0.10)
    assert r.force(1)[2] == pytest.approx(r.force(0)[2], rel=1e-9)       # both wings alike
    assert r.periodicity < 1e-6


def test_tilt_sweep_vectors_constant_thrust_with_paper_signs():
    p = SimParams.from_flat({'motor_model': 'ideal'})
    betas = [-90, -60, -30, 0, 30, 60, 90]
    res = [study.run_rig(p, 1.0, math.radians(b), settle_cycles=2, average_cycles=2) for b in betas]
    T0 = study.thrust_vector(res[betas.index(0)])
    for b, r in zip(betas, res):
        F = r.force(0)
        T = study.thrust_vector(r)
        assert T == pytest.approx(T0, rel=0.05), b                      # constant within 5 %
        br = math.radians(b)
        assert F[2] == pytest.approx(T * math.cos(br), abs=0.03 * T), b   # F_z ~ T cos(beta)
        assert F[1] == pytest.approx(-T * math.sin(br), abs=0.03 * T), b  # F_y ~ -T sin(beta)
    # positive tilt vectors the left unit's thrust forward (+x of base_link = -Y_S)
    assert res[betas.index(30)].force(0)[1] < -0.05


def test_full_throttle_dc_frequency_and_symmetry(dc_full):
    r = dc_full
    assert r.frequency_hz[0] == pytest.approx(PAPER_FULL_THROTTLE_HZ, rel=0.10)
    hs = r.half_stroke
    assert hs['down_duration_s'] == pytest.approx(hs['up_duration_s'], rel=0.01)            # Scotch yoke symmetry
    assert hs['down_mean_wrench'][2] == pytest.approx(hs['up_mean_wrench'][2], rel=0.01)    # equal lift per half
    assert hs['down_mean_wrench'][1] == pytest.approx(-hs['up_mean_wrench'][1], rel=0.01)   # mirrored drag
    F, T = r.force(0), r.torque(0)
    assert abs(T[2]) < 0.01 * abs(T[1])          # T_z ~ 0 (paper: -0.4 N mm vs T_y -17 N mm)
    assert abs(F[1]) < 0.01 * F[2] and abs(T[0]) < 0.01 * abs(T[1])
    assert T[1] < 0                              # lift outboard of the axis: T_y < 0 as measured
    # F_x: small next to the lift for one unit (the model gives ~0.2 F_z, see sim_model.md) ...
    assert abs(F[0]) < 0.25 * F[2]
    # ... and cancelled by the mirrored unit in the body frame (the paper's symmetry argument)
    fl, fr = r.mean_wrench[0, :3], r.mean_wrench[1, :3]
    body_y = fl[0] * 1.0 + fr[0] * -1.0          # X_S is +y (left) and -y (right) of base_link
    assert abs(body_y) < 1e-6


def test_throttle_sweep_lift_nearly_linear_and_quadratic_in_frequency():
    res = study.throttle_sweep(SimParams(), (0.5, 0.6, 0.7, 0.8, 0.9, 1.0), settle_cycles=3, average_cycles=2)
    u = np.array([0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    lift = np.array([r.force(0)[2] for r in res])
    f = np.array([r.frequency_hz[0] for r in res])
    assert np.all(np.diff(lift) > 0) and np.all(np.diff(f) > 0)
    fit = np.polyfit(u, lift, 1)
    r2 = 1 - np.sum((np.polyval(fit, u) - lift) ** 2) / np.sum((lift - lift.mean()) ** 2)
    assert r2 > 0.99                              # "nearly linear response"
    k = np.sum(lift * f ** 2) / np.sum(f ** 4)   # lift ~ k f^2 ("characteristic quadratic")
    assert np.allclose(lift, k * f ** 2, rtol=0.10)


def test_glide_wing_held_at_zero_dihedral_lifts_in_the_head_wind():
    """Paper's glide test: held at phi_0 (not at the parked reversal), 6 m/s head wind."""
    g25, g45 = (study.glide_point(SimParams(), math.radians(b)) for b in (25, 45))
    assert g25.lift_n > g45.lift_n > 0.03                     # lift falls toward zero angle of attack
    assert g25.pitch_rad == pytest.approx(SimParams().wing.pitch_limit_rad)   # blown onto its stop
    assert g25.glide_ratio > 1.5
