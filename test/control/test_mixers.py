"""Mixers: Eqs. 12-14 in REP-103, per-mode effectiveness, signs, saturation, blending, limits."""
import math

import numpy as np
import pytest

from tiltwing_control import mixers as mx
from tiltwing_control.mixers import (DIRECTIONAL, GLIDE, HOVER, IDLE, Geometry, Mixer, MixerConfig,
                                     PolynomialUnitModel, body_wrench, flapping_body_wrench,
                                     mirror_wrench_to_right, unit_force_to_base)

D = math.radians
HOVER_THRUST = 0.030 * 9.80665   # Table I target mass


def mixer(**kw):
    return Mixer(MixerConfig(**kw))


# ----------------------------------------------------------------------------- frames / Eqs. 12-14
def test_eqs_12_to_14_equal_the_rep103_cross_product():
    """The paper's Z-down equations, converted, are exactly sum(r x F + tau) in base_link."""
    rng = np.random.default_rng(3)
    g = Geometry()
    pos = {'left': np.array([0.0, g.d_y_m, g.d_z_m]), 'right': np.array([0.0, -g.d_y_m, g.d_z_m])}
    for _ in range(50):
        fl, tl, fr, tr = (rng.normal(size=3) for _ in range(4))
        w = body_wrench(g, fl, tl, fr, tr)
        m = np.zeros(3)
        f = np.zeros(3)
        for side, fs, ts in (('left', fl, tl), ('right', fr, tr)):
            fb = unit_force_to_base(fs, side)
            tb = unit_force_to_base(ts, side)   # torques transform like forces (proper rotation)
            f += fb
            m += np.cross(pos[side], fb) + tb
        np.testing.assert_allclose(w[:3], f, atol=1e-12)
        np.testing.assert_allclose(w[3:], m, atol=1e-12)


def test_unit_frames_follow_the_architecture():
    # Left: X_S = +y, Y_S = -x, Z_S = +z; right: X_S = -y, Y_S = +x, Z_S = +z.
    np.testing.assert_allclose(unit_force_to_base([1, 0, 0], 'left'), [0, 1, 0])
    np.testing.assert_allclose(unit_force_to_base([0, 1, 0], 'left'), [-1, 0, 0])
    np.testing.assert_allclose(unit_force_to_base([1, 0, 0], 'right'), [0, -1, 0])
    np.testing.assert_allclose(unit_force_to_base([0, 1, 0], 'right'), [1, 0, 0])


def test_left_unit_shows_the_papers_tilt_curves_and_the_right_is_its_mirror():
    u = PolynomialUnitModel()
    t = u.thrust_n(0.9)
    f, tq = u.wrench_s(0.9, D(60))
    # Paper: F_z ~ T cos(beta), F_y ~ -T sin(beta); T_y ~ -xbar F_z (negative), T_z negative sine.
    assert f[2] == pytest.approx(t * math.cos(D(60)))
    assert f[1] == pytest.approx(-t * math.sin(D(60)))
    assert tq[1] < 0 and tq[2] < 0
    fr, trr = mirror_wrench_to_right(f, tq)
    # Positive beta tilts both thrust vectors toward +x of base_link.
    assert unit_force_to_base(f, 'left')[0] > 0
    assert unit_force_to_base(fr, 'right')[0] > 0
    np.testing.assert_allclose(unit_force_to_base(fr, 'right')[[0, 2]], unit_force_to_base(f, 'left')[[0, 2]])


def test_symmetric_hover_has_no_moment():
    w = flapping_body_wrench(Geometry(), PolynomialUnitModel(), [0.7, 0.7, 0.0, 0.0])
    np.testing.assert_allclose(w[3:], 0.0, atol=1e-15)
    assert w[2] > 0


# ----------------------------------------------------------------------------- effectiveness
def test_hover_effectiveness_is_the_papers_allocation_derived_from_geometry():
    m = mixer()
    j = m.effectiveness(HOVER, HOVER_THRUST)
    unit = m.config.unit
    g = m.config.geometry
    k = unit.thrust_n(1.0)                   # dT/du (linear model)
    t = HOVER_THRUST / 2.0
    lat = g.d_y_m + unit.lift_centre_m       # lateral arm incl. the unit torque T_y = -xbar F_z
    expected = np.array([
        [k, k, 0, 0],                        # thrust: collective throttle
        [lat * k, -lat * k, 0, 0],           # roll: differential throttle
        [0, 0, g.d_z_m * t, g.d_z_m * t],    # pitch: symmetric tilt
        [0, 0, -lat * t, lat * t],           # yaw: differential tilt
    ])
    np.testing.assert_allclose(j, expected, rtol=1e-5, atol=1e-9)


def test_directional_a_is_the_hover_allocation():
    m = mixer()
    np.testing.assert_allclose(m.effectiveness(DIRECTIONAL, HOVER_THRUST, 'A'),
                               m.effectiveness(HOVER, HOVER_THRUST), atol=1e-12)


@pytest.mark.parametrize('cruise_deg', [30.0, 60.0, 80.0])
def test_directional_b_mixing_depends_on_the_cruise_tilt(cruise_deg):
    m = mixer(cruise_tilt_rad=D(cruise_deg))
    j = m.effectiveness(DIRECTIONAL, HOVER_THRUST, 'B')
    b = D(cruise_deg)
    # Differential pair (throttle, tilt) -> (roll, yaw) is the hover pair rotated by the tilt.
    roll_u, roll_b = j[1, 0], j[1, 2]
    yaw_u, yaw_b = j[3, 0], j[3, 2]
    assert roll_b / j[3, 2] == pytest.approx(math.tan(b), rel=1e-5)     # roll/yaw share of diff. tilt
    assert yaw_u / roll_u == pytest.approx(-math.tan(b), rel=1e-5)      # yaw/roll share of diff. throttle
    # Thrust along the cruise axis is collective throttle only.
    np.testing.assert_allclose(j[0, 2:], 0.0, atol=1e-9)
    assert j[0, 0] == pytest.approx(j[0, 1])


def test_b_at_high_cruise_tilt_swaps_roll_and_yaw_actuators_as_the_paper_says():
    m = mixer(cruise_tilt_rad=D(80))
    j = m.effectiveness(DIRECTIONAL, HOVER_THRUST, 'B')
    n = np.abs(j) * np.array([0.3, 0.3, D(30), D(30)])   # per comparable actuator deflection
    assert n[1, 2] > 3 * n[1, 0]    # roll: differential tilt dominates
    assert n[3, 0] > 3 * n[3, 2]    # yaw: differential throttle dominates


# ----------------------------------------------------------------------------- signs
def _alloc(m, demand, mode, approach=None):
    return m.allocate(demand, None, mode, approach=approach)


def _d(thrust=HOVER_THRUST, roll=0.0, pitch=0.0, yaw=0.0):
    return [thrust, roll, pitch, yaw]


@pytest.mark.parametrize('mode,approach', [(HOVER, None), (DIRECTIONAL, 'A')])
@pytest.mark.parametrize('sgn', [1.0, -1.0])
def test_hover_signs_every_axis(mode, approach, sgn):
    m = mixer()
    base = _alloc(m, _d(), mode, approach).actuators
    # +roll (REP-103: right wing down) = more thrust on the LEFT unit (Eq. 12: positive roll for
    # a lower right-unit thrust); tilts unchanged.
    a = _alloc(m, _d(roll=sgn * 0.004), mode, approach).actuators
    assert sgn * (a[0] - a[1]) > 0.05
    assert a[2] == pytest.approx(base[2], abs=1e-6) and a[3] == pytest.approx(base[3], abs=1e-6)
    # +pitch (REP-103: nose down) = both thrust vectors tilted forward (+beta). In the paper's
    # frame that is a NEGATIVE pitch: its positive pitch tilts both units about the right unit's
    # +X_S (backward), Eq. 13.
    a = _alloc(m, _d(pitch=sgn * 0.003), mode, approach).actuators
    assert sgn * a[2] > D(5) and a[2] == pytest.approx(a[3], abs=1e-9)
    assert a[0] == pytest.approx(a[1], abs=1e-9)
    # +yaw (REP-103: nose left) = right thrust forward, left backward. The paper's positive yaw
    # (nose right, Z_B down) has the right unit tilting about its +X_S (backward), Eq. 14.
    a = _alloc(m, _d(yaw=sgn * 0.006), mode, approach).actuators
    assert sgn * a[3] > D(5) and a[2] == pytest.approx(-a[3], abs=1e-9)
    assert a[0] == pytest.approx(a[1], abs=1e-9)
    # thrust: collective throttle.
    a = _alloc(m, _d(thrust=HOVER_THRUST * (1 + 0.2 * sgn)), mode, approach).actuators
    assert sgn * (a[0] - base[0]) > 0.05 and a[0] == pytest.approx(a[1])


@pytest.mark.parametrize('sgn', [1.0, -1.0])
def test_directional_b_signs_every_axis(sgn):
    b = D(80)
    m = mixer(cruise_tilt_rad=b)
    base = _alloc(m, _d(), DIRECTIONAL, 'B').actuators
    assert base[2] == pytest.approx(b) and base[3] == pytest.approx(b)
    # roll = differential tilt: +roll = right unit further forward, left back (its thrust
    # vector rises and lifts the left side); with the differential-throttle coupling removed.
    a = _alloc(m, _d(roll=sgn * 0.002), DIRECTIONAL, 'B').actuators - base
    assert sgn * (a[3] - a[2]) > D(3)
    assert abs(a[0] - a[1]) < 0.25 * abs(a[3] - a[2])
    # pitch = symmetric tilt: +pitch (nose down) = both further forward.
    a = _alloc(m, _d(pitch=sgn * 0.0005), DIRECTIONAL, 'B').actuators - base
    assert sgn * a[2] > D(1) and a[2] == pytest.approx(a[3], abs=1e-9)
    # yaw = differential throttle: +yaw (nose left) = more thrust on the right unit (pushing forward).
    a = _alloc(m, _d(yaw=sgn * 0.004), DIRECTIONAL, 'B').actuators - base
    assert sgn * (a[1] - a[0]) > 0.05


@pytest.mark.parametrize('sgn', [1.0, -1.0])
def test_glide_signs(sgn):
    m = mixer()
    base = _alloc(m, [0, 0, 0, 0], GLIDE).actuators
    g = m.config.glide
    # Incidence alpha = 90 deg - theta_max - beta at the trim.
    assert g.aoa_rad(base[2]) == pytest.approx(m.config.glide_trim_aoa_rad)
    assert base[0] == 0.0 and base[1] == 0.0           # no thrust: the motors belong to the servo
    # +roll (right wing down) = more lift on the left = more incidence left = lower beta left.
    a = _alloc(m, [0, sgn * 0.0005, 0, 0], GLIDE).actuators - base
    assert sgn * (a[3] - a[2]) > D(2) and a[2] == pytest.approx(-a[3], abs=1e-6)
    # pitch = symmetric tilt, in the direction the model's moment arms give (with the default
    # geometry the drag acting 30 mm above the CoM dominates: less incidence = nose down).
    j = m.effectiveness(GLIDE, 0.0)
    a = _alloc(m, [0, 0, sgn * 0.0003, 0], GLIDE).actuators - base
    assert a[2] == pytest.approx(a[3], abs=1e-9)
    assert np.sign(a[2]) == sgn * np.sign(j[2, 2])
    assert j[2, 2] > 0    # default: +beta (less incidence) pitches nose down


def test_glide_pitch_sign_follows_the_aero_centre_not_a_hand_set_gain():
    far_aft = mx.GlideAeroModel(aero_centre_x_m=-0.15)   # lift well behind the CoM dominates
    m = Mixer(MixerConfig(glide=far_aft))
    assert m.effectiveness(GLIDE, 0.0)[2, 2] < 0
    a = m.allocate([0, 0, 0.0003, 0], None, GLIDE).actuators
    assert a[2] < m.config.glide.tilt_for_aoa(m.config.glide_trim_aoa_rad)   # more incidence


# ----------------------------------------------------------------------------- saturation / priorities
def test_hover_yaw_yields_before_pitch():
    m = mixer()
    a = m.allocate(_d(pitch=0.008, yaw=0.05), None, HOVER)
    assert a.achieved[2] == pytest.approx(0.008, rel=1e-3)
    assert a.unallocated[3] > 0.01
    assert abs(a.unallocated[2]) < 1e-5


def test_hover_thrust_yields_before_roll():
    m = mixer()
    a = m.allocate(_d(thrust=0.40, roll=0.011), None, HOVER)
    assert a.achieved[1] == pytest.approx(0.011, rel=1e-3)
    assert a.unallocated[0] > 0.01          # thrust gave way
    assert 'motor_left' in a.saturated


def test_unallocated_is_demand_minus_achieved_and_zero_when_feasible():
    m = mixer()
    d = _d(roll=0.002, pitch=0.001, yaw=-0.003)
    a = m.allocate(d, None, HOVER)
    np.testing.assert_allclose(a.unallocated, 0.0, atol=1e-7)
    a = m.allocate(_d(roll=0.1), None, HOVER)
    np.testing.assert_allclose(np.array(a.achieved) + np.array(a.unallocated), _d(roll=0.1), atol=1e-12)


def test_glide_roll_yields_before_pitch_and_yaw_is_not_an_axis():
    m = mixer()
    alone = m.allocate([0, 0.0, 0.001, 0.0], None, GLIDE)
    assert abs(alone.unallocated[2]) < 1e-7                  # feasible on its own ...
    a = m.allocate([0, 0.01, 0.001, 0.001], None, GLIDE)
    assert a.unallocated[1] > 0.005                          # ... and kept when roll saturates
    assert abs(a.unallocated[2]) < 1e-6
    assert a.unallocated[0] == 0.0


def test_b_yaw_yields_first():
    m = mixer(cruise_tilt_rad=D(60))
    a = m.allocate(_d(roll=0.004, yaw=0.1), None, DIRECTIONAL, approach='B')
    assert a.achieved[1] == pytest.approx(0.004, rel=1e-2)
    assert a.unallocated[3] > 0.05


def test_large_pitch_is_exact_not_linearised():
    """Gauss-Newton on the model: the moment produced equals the demand up to saturation."""
    m = mixer()
    a = m.allocate(_d(pitch=0.006), None, HOVER)     # needs ~40 deg of symmetric tilt
    assert a.achieved[2] == pytest.approx(0.006, rel=1e-4)
    assert a.achieved[0] == pytest.approx(HOVER_THRUST, rel=1e-4)


@pytest.mark.parametrize('axis,limit', [(1, 0.0113), (2, 0.0101), (3, 0.039)])
def test_model_moment_is_monotonic_and_nearly_linear_over_the_papers_range(axis, limit):
    """Roll to the paper's +-11.3 N mm, pitch to +-10.1 N mm, yaw to +-39 N mm (at full thrust budget)."""
    m = mixer()
    demands = np.linspace(-limit, limit, 21)
    thrust = 0.25 if axis != 1 else HOVER_THRUST
    got = []
    for v in demands:
        d = [thrust, 0.0, 0.0, 0.0]
        d[axis] = v
        got.append(m.allocate(d, None, HOVER).achieved[axis])
    got = np.array(got)
    assert np.all(np.diff(got) > 0)
    fit = np.polyfit(demands, got, 1)
    resid = got - np.polyval(fit, demands)
    assert np.max(np.abs(resid)) < 0.05 * limit
    assert abs(got[-1]) > 0.75 * limit


# ----------------------------------------------------------------------------- blending
def test_blending_blends_the_effectiveness_not_the_outputs():
    m = mixer(cruise_tilt_rad=D(60))
    d = _d(roll=0.002, yaw=0.002)
    a0 = m.allocate(d, None, HOVER, DIRECTIONAL, sigma=0.0, approach='B')
    a1 = m.allocate(d, None, HOVER, DIRECTIONAL, sigma=1.0, approach='B')
    np.testing.assert_allclose(a0.actuators, m.allocate(d, None, HOVER).actuators, atol=1e-9)
    np.testing.assert_allclose(a1.actuators, m.allocate(d, None, DIRECTIONAL, approach='B').actuators, atol=1e-9)
    # Half-way: the solution satisfies the blended model (0.5 h_hover + 0.5 h_B) exactly ...
    ah = m.allocate(d, None, HOVER, DIRECTIONAL, sigma=0.5, approach='B')
    x = ah.actuators
    h_mod = m.mode_model(HOVER, d[0])
    b_mod = m.mode_model(DIRECTIONAL, d[0], 'B')
    y = 0.5 * m.outputs(h_mod, x) + 0.5 * m.outputs(b_mod, x)
    ref = 0.5 * b_mod.reference_moment
    np.testing.assert_allclose(y[1:] - ref, d[1:], atol=1e-7)
    # ... and is not the average of the two end allocations.
    assert np.max(np.abs(x - 0.5 * (a0.actuators + a1.actuators))) > 1e-3


SIGMAS = np.linspace(0.05, 1.0, 20)


@pytest.mark.parametrize('direction', ['spin_up', 'stop'])
def test_idle_blend_is_consistent_and_never_overshoots(direction):
    """IDLE <-> HOVER: the blended model is the flapping physics (IDLE is it with a zero box),
    so what the allocator reports is what the units make, small demands are met exactly for
    every sigma from 0.1 on, and a demand beyond the blended box is met partly with its own
    sign on the kept axes (roll, pitch) -- never overshot (it was, by 1/sigma, with a zero IDLE
    Jacobian under a non-zero IDLE output)."""
    m = mixer()
    g, unit = m.config.geometry, m.config.unit
    feasible = [(-0.05e-3, 0.04e-3, 0.0), (0.4e-3, 0.0, 0.0), (0.0, -0.15e-3, 0.0), (0.0, 0.0, 0.3e-3),
                (0.3e-3, 0.1e-3, -0.1e-3)]
    too_big = [(5e-3, -5e-3, 10e-3), (-8e-3, 6e-3, 0.0)]
    for s in SIGMAS:
        mode, target, sigma = (IDLE, HOVER, s) if direction == 'spin_up' else (HOVER, IDLE, 1.0 - s)
        for dm in feasible + too_big:
            m.reset()
            a = m.allocate([HOVER_THRUST, *dm], None, mode, target, sigma=sigma)
            made = flapping_body_wrench(g, unit, a.actuators)[3:]
            np.testing.assert_allclose(a.achieved[1:], made, atol=1e-12)      # reported = physics
            dmv = np.array(dm)
            for i in (0, 1):                                                  # roll, pitch: kept axes
                assert made[i] * dmv[i] >= -1e-9, (s, dm, made)
                assert abs(made[i]) <= abs(dmv[i]) * (1 + 1e-3) + 1e-9, (s, dm, made)
            if dm in feasible and s >= 0.1:
                np.testing.assert_allclose(made, dmv, atol=1e-3 * np.max(np.abs(dmv)))
                assert np.max(np.abs(a.unallocated[1:])) < 1e-3 * np.max(np.abs(dmv))
    # The case: at sigma 0.1 the old blend produced (0.59, -0.03, 0.11) mN m.
    m.reset()
    a = m.allocate([HOVER_THRUST, -0.05e-3, 0.04e-3, 0.0], None, IDLE, HOVER, sigma=0.1)
    np.testing.assert_allclose(np.array(a.achieved[1:]) * 1e3, [-0.05, 0.04, 0.0], atol=1e-4)


def test_entering_glide_ramps_the_motors_down_through_the_bounds():
    m = mixer()
    us = [m.allocate(_d(), None, HOVER, GLIDE, sigma=s).motor[0] for s in np.linspace(0, 1, 11)]
    assert us[0] > 0.5 and us[-1] == 0.0
    # The thrust target fades with sigma while the tilts ramp to the glide incidence; the
    # collective never rises noticeably and then ramps down with the blended bounds.
    assert max(us) < 1.02 * us[0]
    assert np.all(np.diff(us[3:]) < 0)


# ----------------------------------------------------------------------------- rate limits
def test_rate_limits_hold_and_are_reported():
    m = mixer(tilt_rate_rad_per_s=2.0, motor_rate_per_s=1.0)
    m.reset([0.7, 0.7, 0.0, 0.0], 0.0)
    a = m.allocate(_d(yaw=0.03), 0.01, HOVER)
    assert abs(a.tilt_rad[0]) <= 0.02 + 1e-12 and abs(a.tilt_rad[1]) <= 0.02 + 1e-12
    assert 'tilt_left' in a.rate_limited
    a2 = m.allocate(_d(thrust=0.4), 0.02, HOVER)
    assert abs(a2.motor[0] - a.motor[0]) <= 0.01 + 1e-12
    # Priorities still apply inside the rate-limited box: roll is served first.
    m.reset([0.7, 0.7, 0.0, 0.0], 0.0)
    a = m.allocate(_d(roll=0.01, thrust=0.4), 0.01, HOVER)
    assert a.motor[0] - a.motor[1] > 0.0


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize('demand,field', [
    ([math.nan, 0, 0, 0], 'force_z'), ([0.3, math.inf, 0, 0], 'roll'), ([0.3, 0, 2.0, 0], 'pitch'),
    ([0.3, 0, 0, -9.0], 'yaw'), ([0.3, 0, 0], 'exactly 4')])
def test_bad_demands_are_refused_with_the_field_and_range(demand, field):
    with pytest.raises(ValueError, match=field):
        mixer().allocate(demand, None, HOVER)


def test_bad_mode_sigma_and_time():
    m = mixer()
    with pytest.raises(ValueError, match='mode'):
        m.allocate(_d(), None, 7)
    with pytest.raises(ValueError, match='sigma'):
        m.allocate(_d(), None, HOVER, GLIDE, sigma=1.5)
    m.allocate(_d(), 1.0, HOVER)
    with pytest.raises(ValueError, match='earlier'):
        m.allocate(_d(), 0.5, HOVER)


@pytest.mark.parametrize('kw,field', [({'motor_min_flapping': -0.1}, 'motor_min_flapping'),
                                      ({'cruise_tilt_rad': 2.0}, 'cruise_tilt_rad'),
                                      ({'directional_approach': 'C'}, 'directional_approach'),
                                      ({'glide_aoa_max_rad': 3.0}, 'glide_aoa_max_rad')])
def test_bad_config(kw, field):
    with pytest.raises(ValueError, match=field):
        MixerConfig(**kw)


def test_unit_model_validation_and_fit():
    with pytest.raises(ValueError, match='increasing'):
        PolynomialUnitModel(thrust_coeffs_n=(0.0, -0.1))
    u = np.linspace(0.3, 1.0, 8)
    fz = 0.05 * u + 0.2 * u ** 2
    ty = -0.07 * fz
    model = PolynomialUnitModel.fit(u, fz, ty, degree=2)
    assert model.thrust_coeffs_n[1] == pytest.approx(0.05, rel=1e-6)
    assert model.thrust_coeffs_n[2] == pytest.approx(0.2, rel=1e-6)
    assert model.lift_centre_m == pytest.approx(0.07, rel=1e-6)
    assert model.throttle_for_thrust(model.thrust_n(0.63)) == pytest.approx(0.63, abs=1e-9)
    with pytest.raises(ValueError, match='throttle'):
        PolynomialUnitModel.fit([0.5, 1.5], [0.1, 0.2])


def test_idle_model_keeps_everything_at_zero():
    a = mixer().allocate(_d(roll=0.01), None, IDLE)
    np.testing.assert_allclose(a.actuators, 0.0)


def test_bounded_solver_survives_a_failing_svd(monkeypatch):
    """An SVD that does not converge falls back to TRF, then to 'hold', never raises."""
    import numpy as np
    from tiltwing_control import mixers as m
    real = m.lsq_linear
    calls = []

    def flaky(a, b, bounds, method):
        calls.append(method)
        if method == 'bvls':
            raise np.linalg.LinAlgError('SVD did not converge')
        return real(a, b, bounds=bounds, method=method)
    monkeypatch.setattr(m, 'lsq_linear', flaky)
    a, b = np.eye(2), np.array([0.5, 3.0])
    x = m._bounded_lsq(a, b, np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert calls == ['bvls', 'trf'] and x == pytest.approx([0.5, 1.0], abs=1e-6)

    def broken(a, b, bounds, method):
        raise np.linalg.LinAlgError('SVD did not converge')
    monkeypatch.setattr(m, 'lsq_linear', broken)
    assert list(m._bounded_lsq(a, b, np.array([-1.0, -1.0]), np.array([1.0, 1.0]))) == [0.0, 0.0]


@pytest.mark.parametrize('coeffs', [(0.0, 0.207), (0.0, 0.0577, 0.2054), (0.01, 0.05, 0.1, 0.05)])
def test_the_analytic_flapping_jacobian_is_the_central_difference(coeffs):
    """The mixer differentiates the polynomial unit model analytically; it must agree with the
    numerical derivative of the same outputs everywhere, including next to the throttle limits
    (where it falls back to differencing) and for a unit with spanwise force and torque."""
    unit = PolynomialUnitModel(thrust_coeffs_n=coeffs, lift_centre_m=0.07, spanwise_force_per_thrust=0.2,
                               torque_x_per_thrust_m=0.01)
    m = Mixer(MixerConfig(unit=unit))
    rng = np.random.default_rng(3)
    xs = [np.r_[rng.uniform(0.0, 1.0, 2), rng.uniform(-1.5, 1.5, 2)] for _ in range(100)]
    xs += [np.array([1.0, 0.0, 0.3, -0.2]), np.array([5e-7, 1.0 - 5e-7, 0.0, 0.0])]
    for mode in (HOVER, DIRECTIONAL):
        model = m.mode_model(mode, 0.3, approach='B')
        for x in xs:
            num = np.zeros((4, 4))
            for j in range(4):
                dx = np.zeros(4)
                dx[j] = 1e-6
                num[:, j] = (m.outputs(model, x + dx) - m.outputs(model, x - dx)) / 2e-6
            assert m.jacobian(model, x) == pytest.approx(num, rel=1e-6, abs=1e-9), (mode, x)
