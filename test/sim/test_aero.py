"""Blade-element aerodynamics (paper Eqs. 3-11): coefficients, directions, fast path vs reference."""
import math

import numpy as np
import pytest

from tiltwing_sim import study
from tiltwing_sim.aero import (TERMS, BladeElementModel, cop_fraction,
                               drag_coefficient, lift_coefficient)
from tiltwing_sim.params import AeroParams, SimParams, WingParams
from tiltwing_sim.plant import Plant


# hand-computed from C_l = 0.225 + 1.58 sin(2.13 a - 0.1257), C_d = 1.92 - 1.55 cos(2.04 a - 0.1714)
@pytest.mark.parametrize('alpha_deg,cl,cd', [
    (0.0, 0.026917, 0.392712),
    (45.0, 1.804560, None),
    (50.0, 1.784241, 1.978947),
    (90.0, None, 3.460874),
])
def test_coefficients_equal_published_fits(alpha_deg, cl, cd):
    a = math.radians(alpha_deg)
    if cl is not None:
        assert float(lift_coefficient(a)) == pytest.approx(cl, abs=2e-6)
    if cd is not None:
        assert float(drag_coefficient(a)) == pytest.approx(cd, abs=2e-6)


def test_radian_phases_are_dickinsons_degree_fits():
    # Dickinson et al. 1999 (degrees): C_L = 0.225 + 1.58 sin(2.13 a - 7.20), C_D = 1.92 - 1.55 cos(2.04 a - 9.82)
    a = np.linspace(0, 90, 19)
    assert np.allclose(lift_coefficient(np.radians(a)), 0.225 + 1.58 * np.sin(np.radians(2.13 * a - 7.20)), atol=2e-4)
    assert np.allclose(drag_coefficient(np.radians(a)), 1.92 - 1.55 * np.cos(np.radians(2.04 * a - 9.82)), atol=2e-4)


def test_centre_of_pressure_model():
    assert float(cop_fraction(0.0)) == pytest.approx(0.05)
    assert float(cop_fraction(math.pi / 2)) == pytest.approx(0.46)
    assert float(cop_fraction(1.0, 'fixed', 0.25)) == 0.25


def _model(n=12, **aero):
    return BladeElementModel(WingParams(n_elements=n), AeroParams(**aero))


def test_hover_translational_lift_is_the_closed_form():
    """Wing held at theta = 40 deg, pure flapping flow: lift = 1/2 rho C_l(50 deg) c phidot^2 sum r^2 dr, along +z."""
    m = _model()
    phidot, th = 80.0, math.radians(40)
    m.evaluate([(phidot, th, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * 2)
    out = m.expand(m.last_raw[0])
    lift = out[7:14]
    drag = out[0:7]
    q = 0.5 * 1.225 * 0.06 * phidot ** 2 * m.S2
    assert lift[1] == pytest.approx(q * 1.784241, rel=1e-5)        # F_n (up)
    assert lift[0] == pytest.approx(0.0, abs=1e-12)                 # no tangential lift in hover
    assert drag[0] == pytest.approx(-q * 1.978947, rel=1e-5)       # drag opposes phidot > 0
    # mirrored stroke: lift still up, drag reverses
    m.evaluate([(-phidot, -th, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * 2)
    out2 = m.expand(m.last_raw[0])
    assert out2[8] == pytest.approx(lift[1], rel=1e-12) and out2[0] == pytest.approx(-drag[0], rel=1e-12)


def _kin_cases():
    rng = np.random.default_rng(7)
    cases = [(90.0, 0.6, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0),        # hover downstroke
             (-60.0, -0.5, -35.0, 1.5, -2.0, 0.7, 0.0, 0.0),    # upstroke in wind
             (40.0, 0.1, 150.0, -3.0, 1.0, 2.0, 3.0, -4.0)]     # mid-rotation, body rates
    for _ in range(5):
        cases.append((rng.uniform(-120, 120), rng.uniform(-0.7, 0.7), rng.uniform(-200, 200),
                      *rng.uniform(-6, 6, 3), *rng.uniform(-20, 20, 2)))
    return cases


@pytest.mark.parametrize('kin', _kin_cases())
def test_fast_path_equals_element_by_element_reference(kin):
    """evaluate() integrates with affine spanwise moments; element_table() does it element by element."""
    m = _model(n=16)
    phidot, th, thd, aj, ai, ar, bj, bi = kin
    phidd = 321.0
    m.evaluate([kin, kin])
    fast = m.expand(m.last_raw[0])
    assert np.allclose(m.evaluate([kin, kin])[0][:7], fast[35:42], rtol=1e-12, atol=1e-15)
    ref = m.element_table(phidot, th, thd, aj + bj * m.r, ai + bi * m.r, ar, phiddot=phidd)
    r = m.r
    for j, name in enumerate(TERMS):
        F = ref[name + '_tn_n']
        blk = np.array(fast[7 * j:7 * j + 7])
        if name == 'added_mass':
            blk = blk + phidd * np.array(fast[28:35])
            assert blk[5] == pytest.approx(ref['added_mass_r_n'].sum(), abs=1e-12)
        assert blk[0] == pytest.approx(F[:, 0].sum(), rel=1e-9, abs=1e-12)        # F_t
        assert blk[1] == pytest.approx(F[:, 1].sum(), rel=1e-9, abs=1e-12)        # F_n
        assert blk[2] == pytest.approx((r * F[:, 0]).sum(), rel=1e-9, abs=1e-12)  # flap-axis moment
        assert blk[3] == pytest.approx((r * F[:, 1]).sum(), rel=1e-9, abs=1e-12)
    # totals are the sum of the four terms
    tot = np.array(fast[35:42])
    assert np.allclose(tot, sum(np.array(fast[7 * j:7 * j + 7]) for j in range(4)), atol=1e-15)


def test_attached_flow_matches_eqs_3_7_8():
    """The vector form equals the paper's Eq. 3 angle and Eqs. 7-8 wing-frame projection in attached flow."""
    m = _model(n=12)
    for phidot, th, vj, vi in [(70.0, 0.7, 1.0, -2.0), (-50.0, -0.6, -1.5, 1.0), (30.0, 0.3, 0.5, 0.5)]:
        tab = m.element_table(phidot, th, 0.0, vj, vi)
        # attached: the flow meets the leading edge first (Eq. 3's denominator < 0)
        att = (-np.sin(th) * phidot * m.r + np.sin(th) * vj + np.cos(th) * vi) < 0
        assert att.sum() >= 6
        tab = {k: v[att] for k, v in tab.items()}
        r = m.r[att]
        a_p = tab['alpha_paper_rad']
        assert np.allclose(np.abs(a_p), tab['alpha_rad'], atol=1e-12)           # Eq. 3, |alpha|
        V2 = vi ** 2 + (phidot * r) ** 2 - 2 * phidot * r * vj + vj ** 2       # Eq. 4 bracket
        L = 0.5 * 1.225 * lift_coefficient(np.abs(a_p)) * 0.06 * V2 * np.sign(a_p) * m.dr
        D = 0.5 * 1.225 * drag_coefficient(np.abs(a_p)) * 0.06 * V2 * m.dr
        Fsx = D * np.cos(a_p) - L * np.sin(a_p)                                  # Eq. 7
        Fsz = L * np.cos(a_p) + D * np.sin(a_p)                                  # Eq. 8
        W = tab['drag_wing_n'] + tab['lift_wing_n']
        assert np.allclose(W[:, 0], Fsx, rtol=1e-9, atol=1e-14)
        assert np.allclose(W[:, 1], Fsz, rtol=1e-9, atol=1e-14)


def test_rotational_force_is_eq9_along_the_normal_with_kramer_sign():
    m = _model()
    phidot, th = 60.0, math.radians(40)
    base = m.element_table(phidot, th, 0.0, 0.0, 0.0)
    up = m.element_table(phidot, th, -100.0, 0.0, 0.0)   # theta decreasing = angle of attack increasing
    rot = up['rotational_wing_n']
    assert np.allclose(rot[:, 0], 0.0)                    # normal to the plate
    expect = 1.55 * 1.225 * 0.06 ** 2 * (-100.0) * np.abs(phidot * m.r) * m.dr   # Eq. 9
    assert np.allclose(rot[:, 1], expect)
    # adds to the translational normal force (same sign): Kramer effect
    assert np.all(np.sign(rot[:, 1]) == np.sign((base['drag_wing_n'] + base['lift_wing_n'])[:, 1]))


def test_added_mass_impulse_form_has_zero_cycle_mean():
    """Potential-flow added mass is -d/dt of the fluid impulse: zero mean over a periodic cycle.

    The normal-only form (Eq. 10 as printed, 'normal') leaves a spurious mean spanwise force."""
    out = {}
    for model in ('impulse', 'normal'):
        p = SimParams.from_flat({'motor_model': 'ideal', 'aero_model.added_mass_model': model})
        out[model] = study.run_rig(p, 1.0, terms=True, settle_cycles=2, average_cycles=2, trace=True)
    imp = out['impulse']
    amp = np.abs(imp.trace['wrench'][:, 4, :3]).max()
    assert amp > 0.05                                                           # large instantaneous term
    assert np.abs(imp.mean_terms['added_mass'][0, :3]).max() < 0.02 * amp      # ... that averages out
    assert out['normal'].mean_terms['added_mass'][0, 0] < -0.04                # the spurious F_x


def test_term_wrenches_sum_to_total_and_are_separate_per_wing():
    p = SimParams.from_flat({'motor_model': 'ideal'})
    plant = Plant(p)
    plant.reset(crank_rad=(0.0, 1.0), tilt_rad=(0.3, -0.2))
    peak = np.zeros((5, 2, 6))
    for _ in range(237):
        plant.step((1.0, 1.0), (0.3, -0.2))
        peak = np.maximum(peak, np.abs(plant.term_wrenches()))
    tw = plant.term_wrenches()
    assert np.allclose(tw[0], tw[1:].sum(axis=0), atol=1e-14)
    assert np.allclose(tw[0], plant.unit_wrench(), atol=1e-12)
    assert not np.allclose(tw[:, 0], tw[:, 1])                   # the wings are in different phases
    for name in TERMS:                                            # every term contributes, on both wings
        assert np.all(peak[1 + TERMS.index(name)][:, [0, 2]].max(axis=1) > 1e-3), name
    o = plant.output()
    for j, name in enumerate(TERMS):
        assert np.allclose(o.term_force_unit_n[name], tw[j + 1, :, :3])
        assert np.allclose(o.term_torque_unit_nm[name], tw[j + 1, :, 3:])
