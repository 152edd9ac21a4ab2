"""Scotch yoke + rack and pinion kinematics and the paper's design relations (Eqs. 1, 2)."""
import math

import numpy as np
import pytest

from tiltwing_sim import mechanism as mech


def test_eq1_clap_amplitude():
    # 2 asin(20/130) + pi = 197.70 deg (computed by hand: asin(0.153846) = 8.8499 deg)
    assert math.degrees(mech.clap_amplitude_rad(0.020, 0.130)) == pytest.approx(197.70, abs=0.01)
    assert mech.clap_amplitude_rad(0.0, 0.1) == pytest.approx(math.pi)       # coincident axes: 180 deg
    with pytest.raises(ValueError):
        mech.clap_amplitude_rad(0.2, 0.1)


def test_eq2_pin_eccentricity_and_rack_kinematics():
    A, d = math.radians(190.0), 0.008
    e = mech.pin_eccentricity_m(A, d)
    assert e == pytest.approx(0.25 * 3.31613 * 0.008, rel=1e-4)             # 6.632 mm
    assert mech.amplitude_from_pin_rad(e, d) == pytest.approx(A)
    # the rack travel 2 e_pin turns the pinion (radius d/2) by the full stroke A
    travel = mech.rack_displacement_m(math.pi / 2, e) - mech.rack_displacement_m(-math.pi / 2, e)
    assert travel / (d / 2) == pytest.approx(A)
    phi_top, _, _ = mech.flap_kinematics(math.pi / 2, A)
    assert phi_top == pytest.approx(mech.rack_displacement_m(math.pi / 2, e) / (d / 2))


def test_prototype_stroke_from_extremes():
    amp, off = mech.stroke_from_extremes(mech.PROTOTYPE_MAX_RAD, mech.PROTOTYPE_MIN_RAD)
    assert math.degrees(amp) == pytest.approx(188.0)
    assert math.degrees(off) == pytest.approx(-5.0)
    phi_max, _, _ = mech.flap_kinematics(math.pi / 2, amp, off)
    phi_min, _, _ = mech.flap_kinematics(-math.pi / 2, amp, off)
    assert math.degrees(phi_max) == pytest.approx(89.0) and math.degrees(phi_min) == pytest.approx(-99.0)


def test_derivatives_match_finite_differences():
    A, off = math.radians(188), math.radians(-5)
    for psi in np.linspace(-3, 3, 13):
        h = 1e-6
        p0, d1, d2 = mech.flap_kinematics(psi, A, off)
        pp = mech.flap_kinematics(psi + h, A, off)[0]
        pm = mech.flap_kinematics(psi - h, A, off)[0]
        assert d1 == pytest.approx((pp - pm) / (2 * h), abs=1e-6)
        assert d2 == pytest.approx((pp - 2 * p0 + pm) / h ** 2, abs=1e-3)
        assert mech.crank_from_flap(p0, A, off, rising=d1 >= 0) == pytest.approx(math.atan2(math.sin(psi), math.cos(psi)), abs=1e-9)


def test_tip_gap_at_the_clap():
    # 190 deg: both tips at phi = +-95 deg, 20 mm off the midline minus R sin(5 deg)
    R, dy = 0.135, 0.020
    gap = mech.tip_gap_m(math.radians(95), math.radians(95), R, dy)
    assert gap == pytest.approx(2 * (dy - R * math.sin(math.radians(5))), abs=1e-9)
    # at the Eq. 1 amplitude for this tip radius the tips touch
    half = 0.5 * mech.clap_amplitude_rad(dy, R)
    assert mech.tip_gap_m(half, half, R, dy) == pytest.approx(0.0, abs=1e-12)
    # mid-stroke the tips are far apart
    assert mech.tip_gap_m(0.0, 0.0, R, dy) == pytest.approx(2 * (dy + R))
