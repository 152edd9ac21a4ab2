"""Closed-loop free flight in pure Python: Plant ('free') + mixers (hover) + PLL + flight control.

The graph's cores at the graph's rates (test/flight/hover_harness.py), deterministic (seeded
sensor noise), from the plant's launch cradle 1 m up with the identified hover design
(config/control_attitude.yaml: roll on the raw IMU sample routed to the antisymmetric tilt,
yaw routed to the split-cycle differential and slow, pitch on the cycle average; wing_sync
with split-cycle roll at 90 deg), in today's event-driven graph timing (the harness default:
the mode manager mixes each demand on arrival, wing_sync commands per sample).

Issue 5's must-show, with the wing-angle sensor's noise (hover_harness.JOINT_NOISE_RAD, 0.2 deg:
twice the HAL's measured angle error on its emulated TLE493D): 30 s of hover with the whole
cycle-averaged attitude error (tilt and heading) within 5 deg and the altitude within 5 cm, on
two seeds. The heading is the weak axis: nothing yaws the body without rolling it. With 2.5x the
angle noise (STRESS_JOINT_NOISE_RAD) the whole attitude error reaches 5-6 deg (the stress
flight below). Measured figures: docs/flight_control.md, "Hover design".
"""
import math

import numpy as np
import pytest

from flight.hover_harness import NOISE, STRESS_JOINT_NOISE_RAD, fly_hover, standard_take_off
from tiltwing_control.attitude import quat_to_euler

#: issue 5's hover duration (about 20-35 s of wall time on the 2-core CI machine)
HOVER_S = 30.0
#: the graph timing before it became event-driven (see the module docstring)
TICK = {'mix_on_arrival': False, 'sync_rate_hz': 250.0}


_FLIGHTS = {}


def flight(seed: int, stress: bool = False):
    """Take-off from the cradle, SETTLE_S, then HOVER_S of hover (stopped if the tilt passes
    60 deg), in the event-driven graph timing (the harness default); flown once per module."""
    if (seed, stress) not in _FLIGHTS:
        po = {**NOISE, 'joint_noise_rad': STRESS_JOINT_NOISE_RAD} if stress else None
        _FLIGHTS[(seed, stress)] = fly_hover(HOVER_S, seed=seed, plant_overrides=po)
    return _FLIGHTS[(seed, stress)]


@pytest.fixture(scope='module')
def hover_flight():
    return flight(1)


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
    it is large (the release kick of the first strokes), and the thrust demand rises while the
    robot is below its altitude setpoint: the cascade has the right signs against the plant.
    The roll loop's moment is published on the yaw channel (rate.output_matrix), with + sign."""
    sim, _ = hover_flight
    a = sim.log.arrays()
    hold = sim.ctrl.config.modes.spin_up_hold_s
    active = a['t'] > hold + 0.05
    n = 0
    right = 0
    for i in np.flatnonzero(active):
        r, p, _ = quat_to_euler(a['q_avg'][i])
        rs, ps, _ = quat_to_euler(a['q_sp'][i])
        for err, m in ((p - ps, a['wrench'][i, 2]), (r - rs, a['wrench'][i, 3])):
            if abs(err) > math.radians(8.0):
                n += 1
                right += np.sign(m) == -np.sign(err)
    assert n >= 5
    assert right / n >= 0.8, (right, n)
    below = active & (a['pos_avg'][:, 2] < a['pos_sp'][:, 2] - 0.01)
    assert np.any(below) and np.all(a['wrench'][below, 0] > 0.03 * 9.80665 * 0.99)


def test_cradle_take_off_holds_level_then_lets_go_at_lift():
    """The body stays level and at rest in the cradle while the wings spin up, and the cradle
    lets go once a whole cycle's mean lift exceeds the weight (the plant decides), after HOVER
    is requested and before the spin-up is long over."""
    sim = standard_take_off(seed=1)
    sim.run(0.3)
    a = sim.log.arrays()
    assert sim.plant.held_in_cradle
    assert np.allclose(a['pos'][:, 2], 1.0, atol=1e-9)
    assert max(math.degrees(max(abs(x) for x in quat_to_euler(q)[:2])) for q in a['q_true']) < 1e-6
    sim.run(1.2)
    rel = sim.plant.cradle_release_s
    assert rel is not None and 0.3 < rel < 1.5


def test_hover_holds_its_position(hover_flight):
    """Position hold over the 30 s: within 10 cm of where the take-off began."""
    _, rep = hover_flight
    assert rep.max_horizontal_error_m < 0.10, rep


@pytest.mark.parametrize('seed', [1, 2])
def test_must_show_hover_within_5_deg_and_5_cm(seed):
    """Issue 5: hover within +-5 deg of attitude (the whole rotation, heading included) and
    +-5 cm of altitude, cycle-averaged, for 30 s after take-off, the PLL locked throughout."""
    _, rep = flight(seed)
    assert rep.completed, rep
    assert rep.window_s[1] - rep.window_s[0] >= HOVER_S - 0.02
    assert rep.max_attitude_error_deg <= 5.0 and rep.max_altitude_error_m <= 0.05, rep
    assert rep.locked_fraction == 1.0, rep


def test_hover_with_stress_angle_noise_stays_close_to_the_must_show():
    """With 2.5x the sensor's angle noise the 30 s hover still completes with the altitude
    within 5 cm and the PLL locked, and the whole attitude error within 8 deg (measured 6.0 /
    5.0 deg for seeds 1 / 2: the synchronisation's noise reaches the body through the roll loop)."""
    _, rep = flight(1, stress=True)
    assert rep.completed, rep
    assert rep.max_attitude_error_deg < 8.0 and rep.max_altitude_error_m <= 0.05, rep
    assert rep.locked_fraction == 1.0, rep


def test_hover_tolerates_8_ms_of_command_latency():
    """Robustness against the transport delay the harness does not otherwise model: with each
    wrench demand reaching the mode manager 8 ms late the hover still completes 10 s with the
    tilt within 10 deg and the altitude within 5 cm (measured margin: 10 ms diverges for one of
    three seeds, 15 ms for all; docs/flight_control.md)."""
    _, rep = fly_hover(10.0, seed=2, command_latency_s=0.008)
    assert rep.completed, rep
    assert rep.max_tilt_error_deg < 10.0 and rep.max_altitude_error_m < 0.05, rep


def test_hover_stays_within_the_must_show_with_the_earlier_tick_timing():
    """The same hover with the graph timing before it became event-driven (mixing on the
    100 Hz tick, one tick more latency; wing_sync at 250 Hz): a robustness check against
    command latency. The whole attitude error stays within 6 deg (measured 5.2 / 3.9 / 4.8 deg
    for seeds 1-3; before the yaw rate gain went from 8 to 11 it rolled past 60 deg after 5-7 s)."""
    _, rep = fly_hover(10.0, seed=1, **TICK)
    assert rep.completed, rep
    assert rep.max_attitude_error_deg < 6.0 and rep.max_altitude_error_m < 0.05, rep
