"""Mixer signs and moment curves against the simulated rig's unit wrenches (tiltwing_sim).

The unit model is fitted to the sim rig's own throttle sweep (as the lead would fit it to
the rig data), the mixer allocates a demand, the rig runs both units at the allocated
commands and the cycle-averaged unit wrenches (frame S) are summed into body moments with
the paper's Eqs. 12-14 (converted to REP-103).
"""
import math

import numpy as np
import pytest

from control.sim_harness import rig_mean_wrench
from tiltwing_control.mixers import (DIRECTIONAL, HOVER, Geometry, Mixer, MixerConfig,
                                     PolynomialUnitModel, body_wrench)

D = math.radians


@pytest.fixture(scope='module')
def fitted_mixer():
    u = np.array([0.4, 0.55, 0.7, 0.85, 1.0])
    fz, ty, fx = [], [], []
    for v in u:
        w = rig_mean_wrench([v, v], [0.0, 0.0])
        fz.append(w[0, 2])
        ty.append(w[0, 4])
        fx.append(w[0, 0])
    unit = PolynomialUnitModel.fit(u, fz, ty, degree=2)
    unit = PolynomialUnitModel(unit.thrust_coeffs_n, unit.lift_centre_m,
                               spanwise_force_per_thrust=float(np.dot(fx, fz) / np.dot(fz, fz)))
    return Mixer(MixerConfig(unit=unit, motor_min_flapping=0.3))


def rig_moment(m, demand, mode=HOVER, approach=None):
    a = m.allocate(demand, None, mode, approach=approach)
    w = rig_mean_wrench(list(a.motor), list(a.tilt_rad))
    body = body_wrench(Geometry(), w[0, :3], w[0, 3:], w[1, :3], w[1, 3:])
    return a, body


THRUST = 0.30


@pytest.mark.parametrize('axis,amount', [(1, 0.004), (2, 0.003), (3, 0.008)])
@pytest.mark.parametrize('sgn', [1.0, -1.0])
def test_hover_moment_on_the_rig_has_the_demanded_sign(fitted_mixer, axis, amount, sgn):
    _, base = rig_moment(fitted_mixer, [THRUST, 0, 0, 0])
    d = [THRUST, 0.0, 0.0, 0.0]
    d[axis] = sgn * amount
    a, body = rig_moment(fitted_mixer, d)
    produced = body[3 + axis - 1] - base[3 + axis - 1]
    assert np.sign(produced) == sgn
    # The model-based allocation is quantitatively close on the rig (same physics family).
    assert abs(produced) == pytest.approx(amount, rel=0.35)
    # The other two moments stay small.
    for other in {1, 2, 3} - {axis}:
        assert abs(body[3 + other - 1] - base[3 + other - 1]) < 0.35 * amount


@pytest.mark.parametrize('axis,amount', [(1, 0.0015), (3, 0.004)])
def test_directional_b_moment_on_the_rig_has_the_demanded_sign(fitted_mixer, axis, amount):
    m = Mixer(MixerConfig(unit=fitted_mixer.config.unit, cruise_tilt_rad=D(60), motor_min_flapping=0.3))
    _, base = rig_moment(m, [THRUST, 0, 0, 0], DIRECTIONAL, 'B')
    for sgn in (1.0, -1.0):
        d = [THRUST, 0.0, 0.0, 0.0]
        d[axis] = sgn * amount
        _, body = rig_moment(m, d, DIRECTIONAL, 'B')
        assert np.sign(body[2 + axis] - base[2 + axis]) == sgn


def test_rig_roll_is_monotonic_and_nearly_linear_over_the_differential_range(fitted_mixer):
    demands = np.linspace(-0.008, 0.008, 5)
    got = []
    for v in demands:
        _, body = rig_moment(fitted_mixer, [THRUST, v, 0.0, 0.0])
        got.append(body[3])
    got = np.array(got)
    assert np.all(np.diff(got) > 0)
    fit = np.polyfit(demands, got, 1)
    assert np.max(np.abs(got - np.polyval(fit, demands))) < 0.1 * np.ptp(got)
