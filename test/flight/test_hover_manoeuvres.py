"""Issue 5's manoeuvres in free-flight simulation (test/flight/hover_harness.py, event-driven
graph timing): a commanded yaw turn and a forward dash from hover, the robot upright
throughout and back in hover afterwards. Measured figures: bench/report_hover.py, section 1b
(docs/flight_control.md, "Hover design").
"""
import math

import pytest

from flight.hover_harness import fly_dash, fly_yaw_turn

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
