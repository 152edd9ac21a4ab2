"""Closed-loop free flight in pure Python: Plant ('free') + mixers (hover) + PLL + flight control.

The graph's cores at the graph's rates (test/flight/hover_harness.py), deterministic (seeded
sensor noise). Issue 5's acceptance flight (hover within +-5 deg and +-5 cm for 30 s, a yaw
turn) is NOT achieved yet: roll cannot be stabilised by differential throttle in this plant
(measured causes in docs/flight_control.md, "Why hover fails"; figures from
bench/report_hover.py). Its tests are added when it flies; these pin what does work.
"""
import math

import numpy as np
import pytest

from flight.hover_harness import fly_hover, standard_take_off
from tiltwing_control.attitude import quat_to_euler



@pytest.fixture(scope='module')
def hover_flight():
    # Runs until 8 s of hover or until the attitude diverges (today: within about a second).
    return fly_hover(8.0, seed=1)


def test_same_seed_same_flight():
    a = standard_take_off(seed=5)
    b = standard_take_off(seed=5)
    a.run(0.6)
    b.run(0.6)
    la, lb = a.log.arrays(), b.log.arrays()
    for key in ('q_true', 'pos', 'wrench', 'motor', 'tilt'):
        assert np.array_equal(la[key], lb[key]), key
    c = standard_take_off(seed=6)
    c.run(0.6)
    assert not np.array_equal(la['wrench'], c.log.arrays()['wrench'])    # the seed matters


def test_spin_up_is_a_symmetric_motor_ramp_without_moment_demands():
    """During the IDLE -> HOVER blend the controller holds its moments (modes.spin_up_hold_s):
    the blended mixer then ramps both motors together and leaves the tilts at zero."""
    sim = standard_take_off(seed=1)
    hold = sim.ctrl.config.modes.spin_up_hold_s
    sim.run(hold - 0.01)
    a = sim.log.arrays()
    assert np.all(a['wrench'][:, 1:] == 0.0)
    assert np.allclose(a['motor'][:, 0], a['motor'][:, 1], rtol=0.0, atol=1e-12)
    assert np.max(np.abs(a['tilt'])) < 1e-12
    assert a['motor'][-1, 0] > a['motor'][0, 0]                     # ramping up
    assert np.all(a['wrench'][:, 0] > 0.0)                          # thrust for the take-off


def test_the_loops_act_against_the_take_off_disturbance(hover_flight):
    """In the closed loop the moment demands oppose the cycle-averaged attitude error whenever
    it is large (the take-off kick of the first strokes), and the thrust demand rises while the
    robot is below its altitude setpoint: the cascade has the right signs against the plant."""
    sim, _ = hover_flight
    a = sim.log.arrays()
    hold = sim.ctrl.config.modes.spin_up_hold_s
    active = a['t'] > hold + 0.05
    n = 0
    right = 0
    for i in np.flatnonzero(active):
        r, p, _ = quat_to_euler(a['q_avg'][i])
        rs, ps, _ = quat_to_euler(a['q_sp'][i])
        for err, m in ((p - ps, a['wrench'][i, 2]), (r - rs, a['wrench'][i, 1])):
            if abs(err) > math.radians(10.0):
                n += 1
                right += np.sign(m) == -np.sign(err)
    assert n >= 5
    assert right / n >= 0.8, (right, n)
    below = active & (a['pos_avg'][:, 2] < a['pos_sp'][:, 2] - 0.05)
    assert np.any(below) and np.all(a['wrench'][below, 0] > 0.03 * 9.80665 * 0.99)
