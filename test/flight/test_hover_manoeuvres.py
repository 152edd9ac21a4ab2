"""Issue 5's manoeuvres in free-flight simulation (test/flight/hover_harness.py, event-driven
graph timing): a commanded yaw turn and a forward dash from hover, the robot upright throughout
and back in hover afterwards, and a vertical landing onto the landing gear. Measured figures: bench/report_hover.py, section 1b
(docs/flight_control.md, "Hover design").
"""
import math

import pytest

from flight.hover_harness import fly_dash, fly_directional_dash, fly_landing, fly_yaw_turn

TURN_RAD = math.radians(90.0)
DASH_MPS = 0.5
DASH_S = 2.0


@pytest.fixture(scope='module')
def yaw_turn():
    return fly_yaw_turn(TURN_RAD, seed=1)


@pytest.fixture(scope='module')
def dash():
    return fly_dash(DASH_MPS, DASH_S, seed=1)


def test_yaw_turn_reaches_the_commanded_heading_upright(yaw_turn):
    """A 90 deg heading setpoint (control/attitude_setpoint with zero tilt) is flown at the
    yaw rate limit: within 12 s the heading has turned by 90 +- 10 deg and sits within 10 deg
    of the setpoint, the cycle-averaged tilt never exceeds 10 deg and the altitude stays within
    5 cm; the position hold continues through the turn (within 10 cm)."""
    _, rep = yaw_turn
    assert rep.completed, rep
    assert abs(rep.heading_change_deg - math.degrees(TURN_RAD)) <= 10.0, rep
    assert abs(rep.final_heading_error_deg) <= 10.0, rep
    assert rep.max_tilt_deg < 10.0, rep
    assert rep.max_altitude_error_m <= 0.05, rep
    assert math.hypot(rep.forward_m, rep.lateral_m) < 0.10, rep


def test_yaw_turn_ends_in_hover(yaw_turn):
    """After the turn the robot hovers again: over the last 2 s the tilt error is within 5 deg
    and the horizontal speed below 0.1 m/s."""
    _, rep = yaw_turn
    assert rep.final_max_tilt_error_deg <= 5.0, rep
    assert rep.final_speed_mps < 0.1, rep


def test_forward_dash_moves_along_the_heading_upright(dash):
    """0.5 m/s forward in the heading frame (control/velocity_setpoint, frame_id base_link) for
    2 s: the robot covers at least 0.7 m along its heading and less than 0.2 m across it, tilts
    into the dash but stays upright (cycle-averaged tilt below 30 deg; the setpoint is limited
    to horizontal.max_tilt_rad), holds its altitude within 5 cm and its heading within 10 deg."""
    _, rep = dash
    assert rep.completed, rep
    assert rep.forward_m >= 0.7, rep
    assert abs(rep.lateral_m) < 0.2, rep
    assert 5.0 < rep.max_tilt_deg < 30.0, rep      # it did tilt to accelerate, and came back
    assert rep.max_altitude_error_m <= 0.05, rep
    assert abs(rep.heading_change_deg) < 10.0, rep


def test_forward_dash_ends_holding_the_position_reached(dash):
    """When the velocity setpoint expires the robot holds where it is: over the last 2 s the
    tilt error is within 5 deg and the horizontal speed below 0.1 m/s."""
    _, rep = dash
    assert rep.final_max_tilt_error_deg <= 5.0, rep
    assert rep.final_speed_mps < 0.1, rep


@pytest.fixture(scope='module')
def landing():
    return fly_landing(seed=1)


def test_vertical_landing_touches_down_upright_and_stops_the_motors(landing):
    """From hover, down at 0.15 m/s (control/velocity_setpoint) until the cycle-mean height is
    below 8 cm, then IDLE (mode_manager/set_mode): the robot comes down upright (cycle-averaged
    tilt below 10 deg; measured 3.5 / 2.8 deg, seeds 1 / 2), rests on its landing gear (centre of mass at the
    gear's 45 mm), IDLE with both motors at zero, and is still over the last second."""
    sim, rep = landing
    assert rep.completed, rep
    assert math.isfinite(rep.touchdown_s), rep
    assert rep.max_tilt_deg < 10.0, rep
    assert abs(rep.final_height_m - sim.plant.params.body.gear_height_m) < 0.005, rep
    assert rep.final_mode == 0 and rep.final_motor == (0.0, 0.0), rep
    assert rep.max_speed_after_s < 0.05, rep


def test_hover_directional_hover_with_approach_a_stays_upright():
    """HOVER -> DIRECTIONAL (the paper's approach A: the body tilted into the flight direction,
    hover allocation) -> a 0.5 m/s dash for 2 s -> HOVER, in free flight: both transitions are
    reported, the robot covers at least 0.7 m forward, the cycle-averaged tilt stays below
    30 deg (measured 19.6 / 21.2 deg for seeds 1 / 2, accelerating) and the altitude within 5 cm
    (measured 2.0 / 2.1 cm); 1.13 / 1.23 m forward."""
    _, rep = fly_directional_dash(seed=1)
    assert rep.completed, rep
    assert math.isfinite(rep.directional_s) and math.isfinite(rep.back_in_hover_s), rep
    assert rep.back_in_hover_s > rep.directional_s
    assert rep.forward_m >= 0.7, rep
    assert rep.max_tilt_deg < 30.0 and rep.max_altitude_error_m <= 0.05, rep
