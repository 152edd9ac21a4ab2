"""Flight-control core (tiltwing_control.attitude): signs, anti-windup, filtering, validation.

Pure core, no ROS. Signs are REP-103 (base_link x forward, y left, z up): positive roll
lowers the right wing, positive pitch is nose down, positive yaw is nose left; a body
rotated positively about an axis must get a negative moment about it.
"""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tiltwing_control import attitude as A
from tiltwing_control.attitude import (DIRECTIONAL, GLIDE, HOVER, IDLE, AttitudeAverage, CycleAverage,
                                       FlightControlConfig, FlightController, HarmonicNotch, RateAxis,
                                       attitude_error, flight_control_config, quat_from_euler,
                                       quat_to_euler, quat_to_matrix, tilt_of, yaw_of)

ROOT = Path(__file__).resolve().parents[2]
D = math.radians
G = 9.80665
DT = 0.01


def raw_config(**changes):
    """Unfiltered measurements (no flapping in these tests), everything else default."""
    return FlightControlConfig().replace(**{'filter.kind': 'none', **changes})


def hovering(config=None, rpy=(0.0, 0.0, 0.0), rate=(0.0, 0.0, 0.0), pos=(0.0, 0.0, 1.0),
             vel=(0.0, 0.0, 0.0), mode=HOVER, target=None):
    """A controller in steady flight with one set of measurements at t = 0."""
    c = FlightController(config or raw_config())
    c.set_flight_mode(0.0, mode, mode if target is None else target)
    c.add_imu(0.0, quat_from_euler(*rpy), rate)
    c.add_odometry(0.0, pos, vel)
    return c


def step(c, t, rpy=(0.0, 0.0, 0.0), rate=(0.0, 0.0, 0.0), pos=(0.0, 0.0, 1.0), vel=(0.0, 0.0, 0.0)):
    c.add_imu(t, quat_from_euler(*rpy), rate)
    c.add_odometry(t, pos, vel)
    return c.update(t)


# ----------------------------------------------------------------------------- quaternions
def test_quaternion_helpers_are_consistent():
    for rpy in [(0.1, -0.2, 0.3), (-0.5, 0.4, -2.0), (0.0, 0.0, math.pi - 0.01)]:
        q = quat_from_euler(*rpy)
        assert np.allclose(quat_to_euler(q), rpy, atol=1e-12)
        r = quat_to_matrix(q)
        assert np.allclose(A.quat_to_matrix(A.matrix_to_quat(r)), r, atol=1e-12)
    # positive roll about +x takes +y (left) up: the right wing goes down (REP-103)
    r = quat_to_matrix(quat_from_euler(D(10), 0, 0))
    assert r[2, 1] > 0
    # positive pitch about +y takes +x (nose) down
    r = quat_to_matrix(quat_from_euler(0, D(10), 0))
    assert r[2, 0] < 0
    assert yaw_of(quat_from_euler(0.1, 0.2, 1.0)) == pytest.approx(1.0, abs=1e-12)
    assert tilt_of(quat_from_euler(D(3), D(4), 1.0)) == pytest.approx(D(5.0), abs=D(0.01))


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_attitude_error_is_the_rotation_vector_in_the_body_frame(axis):
    rpy = [0.0, 0.0, 0.0]
    rpy[axis] = D(12)
    e = attitude_error(quat_from_euler(*rpy), quat_from_euler(0, 0, 0))
    want = np.zeros(3)
    want[axis] = D(12)
    assert np.allclose(e, want, atol=1e-12)
    # the shortest way round: 350 deg of yaw is -10 deg
    e = attitude_error(quat_from_euler(0, 0, D(350)), quat_from_euler(0, 0, 0))
    assert e[2] == pytest.approx(D(-10), abs=1e-9)


def test_tilt_first_error_keeps_roll_and_pitch_apart_during_a_turn():
    """The loops' error (A.tilt_first_error): for small errors the rotation vector (to first
    order: products of the small angles differ), but a large
    heading error (a commanded turn) leaves the tilt error on its own axes, where the rotation
    vector of the whole error turns it by half the heading angle (45 deg at 90 deg)."""
    small = quat_from_euler(D(2), D(-1.5), D(3))
    assert np.allclose(A.tilt_first_error(small, quat_from_euler(0, 0, 0)),
                       attitude_error(small, quat_from_euler(0, 0, 0)), atol=D(0.2))
    q = quat_from_euler(D(3), 0.0, D(90))          # rolled 3 deg, heading 90 deg off
    e = A.tilt_first_error(q, quat_from_euler(0, 0, 0))
    assert np.allclose(e, [D(3), 0.0, D(90)], atol=D(0.01))
    assert abs(attitude_error(q, quat_from_euler(0, 0, 0))[1]) > D(1.5)     # what it avoids
    # the heading error wraps the short way round
    e = A.tilt_first_error(quat_from_euler(0, D(4), D(-170)), quat_from_euler(0, 0, D(170)))
    assert np.allclose(e, [0.0, D(4), D(20)], atol=D(0.01))


def test_a_turn_does_not_cross_the_tilt_loops():
    """With a 90 deg heading error and a pure roll error, the controller's moment demand is on
    the roll axis (and yaw), not on pitch."""
    c = FlightController(raw_config(**{'attitude.max_rate_rad_s': (5.0, 5.0, 0.5)}))
    c.set_flight_mode(0.0, HOVER, HOVER)
    c.set_yaw_setpoint(0.0, 0.0)
    c.set_attitude_setpoint(0.0, quat_from_euler(0, 0, 0))
    out = None
    for k in range(3):
        t = k * DT
        c.add_imu(t, quat_from_euler(D(4), 0.0, D(90)), (0.0, 0.0, 0.0))
        out = c.update(t)
    assert out.wrench[1] < 0.0                              # the roll is corrected
    assert abs(out.wrench[2]) < 0.05 * abs(out.wrench[1])    # and nothing leaks into pitch


def test_cycle_average_keeps_its_own_copy_of_each_sample():
    """A caller that reuses (mutates) its array after add() does not change the stored samples."""
    avg = CycleAverage(1, 1.0, 2.0)
    x = np.zeros(1)
    for k in range(5):
        x[0] = float(k)
        avg.add(0.25 * k, x)
    assert avg.value()[0] == pytest.approx(2.0, abs=1e-12)


# ----------------------------------------------------------------------------- signs
@pytest.mark.parametrize('axis,name', [(0, 'roll'), (1, 'pitch'), (2, 'yaw')])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_an_attitude_error_gets_a_correcting_moment_rep103(axis, name, sign):
    rpy = [0.0, 0.0, 0.0]
    rpy[axis] = sign * D(5)
    c = hovering()
    c.set_attitude_setpoint(0.0, quat_from_euler(0, 0, 0))       # heading 0, keep position hold
    c.update(0.0)
    c.add_imu(0.01, quat_from_euler(*rpy), (0.0, 0.0, 0.0))
    c.add_odometry(0.01, (0, 0, 1), (0, 0, 0))
    out = c.update(0.01)
    torque = np.array(out.wrench[1:])
    assert np.sign(torque[axis]) == -sign, (name, torque)
    assert np.sign(out.rate_setpoint_rad_s[axis]) == -sign
    # the other axes are not driven the wrong way by much
    others = [i for i in range(3) if i != axis]
    assert np.all(np.abs(torque[others]) <= 0.3 * abs(torque[axis]) + 1e-9)


@pytest.mark.parametrize('axis', [0, 1, 2])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_a_body_rate_is_damped(axis, sign):
    rate = [0.0, 0.0, 0.0]
    rate[axis] = sign * 1.0
    c = hovering()
    c.update(0.0)
    out = step(c, DT, rate=rate)
    assert np.sign(out.wrench[1 + axis]) == -sign


def test_collective_thrust_holds_altitude_and_is_tilt_compensated():
    def thrust_after(z, vz=0.0, rpy=(0.0, 0.0, 0.0), steps=30):
        c = hovering(pos=(0, 0, z), vel=(0, 0, vz), rpy=rpy)
        c.set_position_setpoint(0.0, (0.0, 0.0, 1.0))
        out = c.update(0.0)
        for k in range(1, steps):       # the altitude reference moves at the climb-rate limit
            out = step(c, k * DT, rpy=rpy, pos=(0, 0, z), vel=(0, 0, vz))
        return out.wrench[0]
    hover = thrust_after(1.0)
    assert hover == pytest.approx(0.030 * G, rel=1e-6)           # weight, no error
    assert thrust_after(0.9) > hover
    assert thrust_after(1.1) < hover
    assert thrust_after(1.0, vz=-0.3, steps=1) > hover
    tilted = hovering(rpy=(D(20), 0, 0))
    tilted.set_position_setpoint(0.0, (0.0, 0.0, 1.0))
    assert tilted.update(0.0).wrench[0] == pytest.approx(hover / math.cos(D(20)), rel=1e-6)


@pytest.mark.parametrize('target,check', [
    ((1.0, 0.0), lambda r, p: p > D(1)),        # ahead: nose down (+pitch, REP-103)
    ((-1.0, 0.0), lambda r, p: p < -D(1)),
    ((0.0, 1.0), lambda r, p: r < -D(1)),       # to the left: left wing up = -roll
    ((0.0, -1.0), lambda r, p: r > D(1)),
])
def test_position_hold_tilts_toward_the_target(target, check):
    c = hovering()
    c.set_position_setpoint(0.0, (target[0], target[1], 1.0))
    out = c.update(0.0)
    r, p, _ = quat_to_euler(out.attitude_setpoint)
    assert check(r, p), (r, p)
    assert out.horizontal_mode == 'position'
    assert tilt_of(out.attitude_setpoint) <= FlightControlConfig().horizontal.max_tilt_rad + 1e-9


def test_velocity_setpoint_in_the_heading_frame_and_its_timeout():
    c = hovering(rpy=(0, 0, D(90)))                  # facing +y of odom
    c.update(0.0)
    c.set_velocity_setpoint(0.0, (1.0, 0.0, 0.0), 0.0, frame='heading')   # forward
    out = c.update(DT)
    assert out.horizontal_mode == 'velocity'
    b3 = quat_to_matrix(out.attitude_setpoint)[:, 2]
    assert b3[1] > 0.01 and abs(b3[0]) < 1e-6        # thrust tilted toward +y of odom
    assert abs(yaw_of(out.attitude_setpoint) - D(90)) < 1e-9
    # no repeat within setpoint_timeout_s: hold the position reached
    t = DT
    while t < 1.0:
        t += DT
        out = step(c, t, rpy=(0, 0, D(90)), pos=(0.0, 0.3, 1.0))
    assert out.horizontal_mode == 'position'
    assert out.position_setpoint_m[:2] == pytest.approx((0.0, 0.3))


def test_yaw_rate_setpoint_turns_the_heading_setpoint():
    c = hovering()
    c.update(0.0)
    t = 0.0
    for _ in range(20):
        t += DT
        c.set_velocity_setpoint(t, (0.0, 0.0, 0.0), 0.5)
        out = step(c, t)
    assert out.yaw_setpoint_rad == pytest.approx(0.5 * 0.2, abs=1e-9)
    assert out.wrench[3] > 0                          # nose left: positive yaw moment


def test_a_pure_heading_attitude_setpoint_only_turns_and_a_tilted_one_flies_it():
    c = hovering()
    c.set_position_setpoint(0.0, (0.5, 0.0, 1.0))
    c.set_attitude_setpoint(0.0, quat_from_euler(0, 0, D(45)))
    out = c.update(0.0)
    assert out.horizontal_mode == 'position' and out.yaw_setpoint_rad == pytest.approx(D(45))
    q = quat_from_euler(D(5), 0, D(45))
    c.set_attitude_setpoint(0.0, q)
    out = c.update(DT)
    assert out.horizontal_mode == 'attitude' and np.allclose(out.attitude_setpoint, q)
    with pytest.raises(ValueError, match=r'tilt .* outside the allowed range'):
        c.set_attitude_setpoint(0.0, quat_from_euler(D(40), 0, 0))


# ----------------------------------------------------------------------------- modes
def test_idle_demands_nothing_and_forgets_the_integrators():
    c = hovering(rpy=(D(5), 0, 0))
    for k in range(50):
        step(c, k * DT, rpy=(D(5), 0, 0))
    assert c._axes[0].integral != 0.0
    c.set_flight_mode(0.5, IDLE, IDLE)
    out = step(c, 0.5, rpy=(D(5), 0, 0))
    assert not out.active and out.wrench == (0.0, 0.0, 0.0, 0.0) and out.state == 'idle'
    assert c._axes[0].integral == 0.0


def test_spin_up_holds_the_moments_and_does_not_integrate():
    cfg = raw_config(**{'modes.spin_up_hold_s': 0.2})
    c = hovering(cfg, rpy=(D(5), D(5), 0), mode=IDLE, target=HOVER)
    for k in range(15):
        out = step(c, k * DT, rpy=(D(5), D(5), 0))
        assert out.state == 'spin_up' and out.wrench[1:] == (0.0, 0.0, 0.0)
        assert out.wrench[0] > 0.0                       # thrust for the take-off
    out = step(c, 0.3, rpy=(D(5), D(5), 0))
    assert out.wrench[1] < 0 and out.wrench[2] < 0      # moments once the blend is under way
    assert c._axes[0].integral == 0.0                   # still spinning up: no integration


def test_glide_controls_roll_and_pitch_only():
    c = hovering(rpy=(D(5), D(5), D(30)), mode=GLIDE)
    out = c.update(0.0)
    assert out.state == 'glide' and out.wrench[0] == 0.0 and out.wrench[3] == 0.0
    assert out.wrench[1] < 0 and out.wrench[2] < 0


def test_directional_b_flies_upright_and_thrusts_along_the_cruise_axis():
    c = hovering(mode=DIRECTIONAL)
    c.set_position_setpoint(0.0, (5.0, 0.0, 1.0))
    out = c.update(0.0)
    assert tilt_of(out.attitude_setpoint) < 1e-9          # upright: the stroke planes tilt instead
    beta = FlightControlConfig().modes.cruise_tilt_rad
    assert out.wrench[0] == pytest.approx(0.030 * G / math.cos(beta), rel=1e-6)
    # approach A flies like hover: the body tilts
    a = hovering(raw_config(**{'modes.directional_approach': 'A'}), mode=DIRECTIONAL)
    a.set_position_setpoint(0.0, (5.0, 0.0, 1.0))
    assert tilt_of(a.update(0.0).attitude_setpoint) > D(1)


def test_stale_measurements_stop_the_demand_or_the_outer_loops():
    c = hovering()
    c.set_position_setpoint(0.0, (1.0, 0.0, 1.0))
    c.add_imu(0.25, quat_from_euler(0, 0, 0), (0, 0, 0))
    out = c.update(0.25)                                  # odometry 0.25 s old (< 0.3 s)
    assert out.horizontal_mode == 'position'
    c.add_imu(0.4, quat_from_euler(0, 0, 0), (0, 0, 0))
    out = c.update(0.4)                                   # odometry stale: level, weight thrust
    assert out.horizontal_mode == 'off' and tilt_of(out.attitude_setpoint) < 1e-9
    assert out.wrench[0] == pytest.approx(0.030 * G)
    out = c.update(0.6)                                   # IMU stale too: no demand
    assert out.state == 'no_attitude' and not out.active


# ----------------------------------------------------------------------------- anti-windup
def test_rate_integral_is_bounded_and_frozen_while_saturated():
    cfg = raw_config()
    lim = cfg.rate.integral_limit_nm[0]
    ixx = cfg.vehicle.inertia_kgm2[0]
    c = hovering(cfg)
    integrals = []
    for k in range(400):                                   # 4 s of a 30 deg roll error
        step(c, k * DT, rpy=(D(30), 0, 0))
        integrals.append(c._axes[0].integral * ixx)
    # the integral grows toward the correcting side and stops at its own limit
    assert np.all(np.abs(np.array(integrals)) <= lim + 1e-12)
    assert integrals[-1] == pytest.approx(-lim)
    # with a torque limit the P part alone exceeds, the output is saturated from the start
    # and the integral does not wind up at all (conditional integration)
    sat = raw_config(**{'rate.torque_limit_nm': (0.0005, 0.008, 0.01)})
    c2 = hovering(sat)
    for k in range(400):
        out = step(c2, k * DT, rpy=(D(30), 0, 0))
        assert out.wrench[1] == pytest.approx(-0.0005) and 'roll' in out.saturated
    assert c2._axes[0].integral == 0.0


def test_unallocated_moment_stops_the_integral_in_that_direction():
    cfg = raw_config(**{'rate.kp_per_s': (0.1, 0.1, 0.1), 'rate.torque_limit_nm': (0.01, 0.01, 0.01)})
    c = hovering(cfg)
    c.update(0.0)
    # the mixer reports that part of the (negative) roll demand could not be produced
    for k in range(1, 100):
        c.set_unallocated(k * DT, (0.0, -0.002, 0.0, 0.0))
        step(c, k * DT, rpy=(D(30), 0, 0))
    assert c._axes[0].integral == 0.0
    # ... and integrates as soon as the mixer has authority again
    c.set_unallocated(1.0, (0.0, 0.0, 0.0, 0.0))
    step(c, 1.0, rpy=(D(30), 0, 0))
    step(c, 1.01, rpy=(D(30), 0, 0))
    assert c._axes[0].integral < 0.0


def test_rate_axis_recovers_at_once_after_saturation():
    """Conditional integration: after a long saturated stretch the output leaves the limit as
    soon as the error reverses (no stored windup to unwind)."""
    ax = RateAxis()
    for _ in range(500):
        tq, sat = ax.update(DT, 5.0, 0.0, 10.0, 50.0, 0.0, 1e-5, 1e-4, 1e-3, True)
        assert sat and tq == pytest.approx(1e-4)
    tq, sat = ax.update(DT, -0.5, 0.0, 10.0, 50.0, 0.0, 1e-5, 1e-4, 1e-3, True)
    assert tq < 0 and not sat


def test_altitude_integral_learns_the_thrust_trim_within_its_limit():
    c = hovering(pos=(0, 0, 0.95))
    c.set_position_setpoint(0.0, (0.0, 0.0, 1.0))
    for k in range(300):
        step(c, k * DT, pos=(0, 0, 0.95))
    a = FlightControlConfig().altitude
    assert 0.0 < c._alt_int <= a.integral_limit_mps2
    assert c.update(3.0).wrench[0] <= a.thrust_max_n


# ----------------------------------------------------------------------------- filters
def flapping(t, f=10.0, mean=0.0, amp=1.0, phase=0.3):
    """A flapping-like oscillation: fundamental and two harmonics about a mean."""
    w = 2 * math.pi * f
    return mean + amp * (math.sin(w * t + phase) + 0.4 * math.sin(2 * w * t + 2 * phase) + 0.2 * math.cos(3 * w * t))


@pytest.mark.parametrize('phase', [0.0, 1.0, 2.5])
def test_cycle_average_rejects_the_flapping_oscillation(phase):
    rng = np.random.default_rng(3)
    f = 10.3
    avg = CycleAverage(1, 1.0 / f, 0.25)
    t = 0.0
    worst = 0.0
    while t < 2.0:
        t += 0.004 + rng.uniform(-4e-4, 4e-4)            # 250 Hz with jitter
        avg.add(t, [flapping(t, f, mean=0.7, phase=phase)])
        if t > 0.3:
            worst = max(worst, abs(avg.value()[0] - 0.7))
    assert worst < 0.01 * 1.6                             # < 1 % of the oscillation amplitude


def test_cycle_average_passes_slow_motion_with_half_a_period_of_delay():
    f = 10.0
    avg = CycleAverage(1, 1.0 / f, 0.25)
    ts = np.arange(0.0, 4.0, 0.004)
    out = []
    for t in ts:
        avg.add(t, [math.sin(2 * math.pi * 0.5 * t)])
        out.append(avg.value()[0])
    out = np.array(out)[ts > 1.0]
    delayed = np.sin(2 * math.pi * 0.5 * (ts[ts > 1.0] - 0.5 / f))
    assert np.max(np.abs(out - delayed)) < 0.01


def test_attitude_average_is_the_mean_attitude_of_a_swinging_body():
    f = 10.0
    avg = AttitudeAverage(1.0 / f, 0.25)
    for t in np.arange(0.0, 1.0, 0.004):
        pitch = D(3.0) + D(20.0) * math.sin(2 * math.pi * f * t)     # +-20 deg per stroke
        roll = D(-2.0) + D(2.0) * math.sin(2 * math.pi * f * t + 1.0)
        avg.add(t, quat_from_euler(roll, pitch, D(170.0)))
    r, p, y = quat_to_euler(avg.value())
    assert math.degrees(p) == pytest.approx(3.0, abs=0.15)
    assert math.degrees(r) == pytest.approx(-2.0, abs=0.15)
    assert math.degrees(y) == pytest.approx(170.0, abs=0.2)


def test_notch_option_removes_the_harmonics_with_little_delay():
    f = 10.0
    n = HarmonicNotch(1, f, 3, 2.0)
    ts = np.arange(0.0, 6.0, 0.004)
    ys = np.array([n.add(t, [flapping(t, f, mean=0.0)])[0] for t in ts])
    assert np.max(np.abs(ys[ts > 3.0])) < 0.02
    # a 1 Hz motion passes with a few degrees of lag only (the moving average: 18 deg)
    n = HarmonicNotch(1, f, 3, 2.0)
    ys = np.array([n.add(t, [math.sin(2 * math.pi * t)])[0] for t in ts])
    sel = ts > 3.0
    a, b = np.linalg.lstsq(np.c_[np.sin(2 * math.pi * ts[sel]), np.cos(2 * math.pi * ts[sel])], ys[sel],
                           rcond=None)[0]
    assert math.hypot(a, b) == pytest.approx(1.0, abs=0.01)
    assert -8.0 < math.degrees(math.atan2(b, a)) < 0.0


@pytest.mark.parametrize('kind', ['cycle_average', 'notch'])
def test_the_loops_ignore_the_flapping_swing(kind):
    """A level body swinging +-20 deg in pitch (+-18 rad/s) at the PLL's frequency: the moment
    demand stays small with the filters, and is saturated without them."""
    f = 10.6

    def run(k):
        c = FlightController(FlightControlConfig().replace(**{'filter.kind': k}))
        c.set_flight_mode(0.0, HOVER, HOVER)
        pitch_dem = []
        t = 0.0
        for i in range(1, 751):
            t = i * 0.004
            c.set_flapping_frequency(t, f, True)
            w = 2 * math.pi * f
            c.add_imu(t, quat_from_euler(0, D(20) * math.sin(w * t), 0), (0, D(20) * w * math.cos(w * t), 0))
            if i % 2 == 0:
                c.add_odometry(t, (0, 0, 1), (0, 0, 0))
            if i % 3 == 0:
                out = c.update(t)
                if t > 1.0:
                    pitch_dem.append(out.wrench[2])
        return np.array(pitch_dem)
    lim = FlightControlConfig().rate.torque_limit_nm[1]
    assert np.max(np.abs(run(kind))) < 0.1 * lim
    assert np.max(np.abs(run('none'))) >= lim * 0.999


def test_filter_window_follows_the_pll_frequency():
    c = FlightController()
    c.set_flight_mode(0.0, HOVER, HOVER)
    c.add_imu(0.0, (0, 0, 0, 1), (0, 0, 0))
    assert c.update(0.0).window_s == pytest.approx(1.0 / 10.0)        # nominal
    c.set_flapping_frequency(0.01, 8.0, True)
    assert c.update(0.01).window_s == pytest.approx(1.0 / 8.0)
    c.add_imu(0.6, (0, 0, 0, 1), (0, 0, 0))
    assert c.update(0.6).window_s == pytest.approx(1.0 / 10.0)        # stale: nominal again
    c.set_flapping_frequency(0.7, 100.0, True)
    assert c.update(0.7).window_s == pytest.approx(1.0 / 30.0)        # clamped


# ----------------------------------------------------------------------------- per-axis raw share, output routing
def _swinging_then_rolled(c, t_roll, t_end, roll=D(6), f=10.0):
    """IMU at 250 Hz: a +-20 deg pitch swing at f (the flapping), a roll step at t_roll."""
    outs = []
    c.set_flapping_frequency(0.0, f, True)
    t = 0.0
    while t < t_end - 1e-9:
        t = round(t + 0.004, 6)
        r = roll if t >= t_roll else 0.0
        pitch = D(20) * math.sin(2 * math.pi * f * t)
        c.add_imu(t, quat_from_euler(r, pitch, 0.0), (0.0, D(20) * 2 * math.pi * f * math.cos(2 * math.pi * f * t), 0.0))
        c.add_odometry(t, (0, 0, 1), (0, 0, 0))
        if abs(t * 100 - round(t * 100)) < 1e-6:
            outs.append((t, c.update(t)))
    return outs


def test_raw_share_takes_roll_without_the_averaging_delay_and_keeps_the_pitch_average():
    """filter.raw_weight (1, 0, 0): the roll loop sees a roll step at once (no half-period
    delay), while the pitch loop still acts on the cycle average of the swing (no ripple)."""
    base = FlightControlConfig().replace(**{'modes.spin_up_hold_s': 0.0})
    fast = base.replace(**{'filter.raw_weight': (1.0, 0.0, 0.0)})
    res = {}
    for name, cfg in (('avg', base), ('raw', fast)):
        c = FlightController(cfg)
        c.set_flight_mode(0.0, HOVER, HOVER)
        res[name] = _swinging_then_rolled(c, 0.5, 0.7)
    # 20 ms after the step: the raw path has the whole 6 deg of error, the average ~1/5 of it
    err = {k: next(o for t, o in v if t >= 0.52).attitude_error_rad[0] for k, v in res.items()}
    assert err['raw'] == pytest.approx(D(6), rel=0.05)
    assert err['avg'] < 0.4 * D(6)
    # the pitch moment stays free of the +-20 deg swing in both (cycle average on pitch)
    for k, v in res.items():
        pitch_m = [o.wrench[2] for t, o in v if 0.3 <= t < 0.5]
        assert max(abs(m) for m in pitch_m) < 0.1 * base.rate.torque_limit_nm[1], k


def test_raw_share_over_a_quarter_period_takes_the_step_after_that_quarter():
    """filter.raw_window_cycles 0.25: the raw share is the mean over T/4 (25 ms at 10 Hz): a
    roll step is partly in the error after 20 ms and wholly after the quarter period."""
    cfg = FlightControlConfig().replace(**{'modes.spin_up_hold_s': 0.0, 'filter.raw_weight': (1.0, 0.0, 0.0),
                                           'filter.raw_window_cycles': 0.25})
    c = FlightController(cfg)
    c.set_flight_mode(0.0, HOVER, HOVER)
    res = _swinging_then_rolled(c, 0.5, 0.6)
    err = {round(t, 3): o.attitude_error_rad[0] for t, o in res}
    assert 0.5 * D(6) < err[0.52] < 0.95 * D(6)
    assert err[0.54] == pytest.approx(D(6), rel=0.05)


def test_output_matrix_routes_each_loop_to_its_wrench_axes():
    """rate.output_matrix: roll loop -> yaw channel (+1), yaw loop -> roll channel (-1); a roll
    error then only appears on the published yaw moment, with the matrix's sign."""
    m = (0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0)
    plain, routed = raw_config(), raw_config(**{'rate.output_matrix': m})
    for rpy, loop in (((D(5), 0, 0), 0), ((0, 0, D(5)), 2)):
        outs = []
        for cfg in (plain, routed):
            c = hovering(cfg)
            c.set_attitude_setpoint(0.0, quat_from_euler(0, 0, 0))
            c.update(0.0)
            outs.append(np.array(step(c, DT, rpy=rpy).wrench[1:]))
        want = np.array(m).reshape(3, 3) @ outs[0]
        assert np.allclose(outs[1], want, atol=1e-12)
        assert abs(outs[0][loop]) > 0          # the plain loop acts on its own axis
        assert outs[1][loop] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match=r'rate\.output_matrix is singular'):
        raw_config(**{'rate.output_matrix': (1, 0, 0, 0, 1, 0, 0, 0, 0)})
    with pytest.raises(ValueError, match=r'rate\.output_matrix must have exactly 9 elements'):
        raw_config(**{'rate.output_matrix': (1, 0, 0)})


def test_output_matrix_maps_the_mixers_saturation_back_to_the_loop():
    """The mixer reports the yaw channel unallocated: with roll routed to that channel it is
    the roll integral that stops (and the yaw integral keeps integrating)."""
    m = (0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0)
    cfg = raw_config(**{'rate.output_matrix': m, 'rate.ki_per_s2': (50.0, 50.0, 50.0)})
    c = hovering(cfg)
    c.set_attitude_setpoint(0.0, quat_from_euler(0, 0, 0))
    c.update(0.0)
    for k in range(1, 30):
        c.set_unallocated(k * DT, (0.0, 0.0, 0.0, 0.005))       # + yaw channel not allocated
        step(c, k * DT, rate=(-0.5, 0.0, -0.5))                 # both loops push +: roll -> +yaw channel
    assert c._axes[0].integral == 0.0
    assert c._axes[2].integral > 0.0


def test_glide_ignores_the_output_matrix():
    m = (0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0)
    c = hovering(raw_config(**{'rate.output_matrix': m}), mode=GLIDE, rpy=(D(5), 0, 0))
    out = c.update(0.0)
    assert out.wrench[1] < 0.0 and out.wrench[3] == 0.0


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize('name,value,match', [
    ('rate.kp_per_s', (1.0, -2.0, 1.0), r'rate\.kp_per_s\[pitch\] = -2 outside the allowed range \[0, 1000\]'),
    ('attitude.max_rate_rad_s', (1.0, 1.0, 99.0), r'attitude\.max_rate_rad_s\[yaw\] = 99 outside the allowed range'),
    ('vehicle.mass_kg', 0.0, r'vehicle\.mass_kg = 0 outside the allowed range \[0\.001, 10\]'),
    ('altitude.thrust_max_n', -1.0, r'altitude\.thrust_max_n = -1 outside the allowed range'),
    ('horizontal.max_tilt_rad', 2.0, r'horizontal\.max_tilt_rad = 2 outside the allowed range'),
    ('filter.kind', 'kalman', r"filter\.kind = 'kalman' is not one of"),
    ('filter.max_frequency_hz', 2.0, r'filter\.max_frequency_hz = 2 outside the allowed range \[4, 200\]'),
    ('modes.directional_approach', 'C', r"modes\.directional_approach = 'C' is not one of"),
    ('rate.ki_per_s2', (math.nan, 1.0, 1.0), r'rate\.ki_per_s2\[roll\] must be a finite number'),
])
def test_bad_configuration_is_refused_naming_the_field_and_range(name, value, match):
    with pytest.raises(ValueError, match=match):
        flight_control_config({name: value})


def test_unknown_parameter_is_refused():
    with pytest.raises(ValueError, match='unknown flight-control parameter.*rate.kp'):
        flight_control_config({'rate.kp': 1.0})


@pytest.mark.parametrize('call,match', [
    (lambda c: c.add_imu(0.0, (0, 0, 0, 1), (math.nan, 0, 0)), r'imu\.angular_velocity\[x\] must be a finite number'),
    (lambda c: c.add_imu(0.0, (0, 0, 0, 0), (0, 0, 0)), r'imu\.orientation norm .* outside the allowed range'),
    (lambda c: c.add_odometry(0.0, (0, 0, math.inf), (0, 0, 0)), r'odom\.position\[z\] must be a finite number'),
    (lambda c: c.set_position_setpoint(0.0, (0, 0, 1e6)), r'position_setpoint\[z\] = 1e\+06 outside the allowed range'),
    (lambda c: c.set_velocity_setpoint(0.0, (0, 0, 0), 5.0), r'velocity_setpoint\.angular\.z = 5 outside the allowed range \[-1, 1\]'),
    (lambda c: c.set_velocity_setpoint(0.0, (0, 0, 0), 0.0, 'body'), r"velocity_setpoint\.frame = 'body' is not one of"),
    (lambda c: c.set_attitude_setpoint(0.0, (0, 0, 0, 2)), r'attitude_setpoint\[w\] = 2 outside the allowed range'),
    (lambda c: c.set_flight_mode(0.0, 7, 7), r'flight_mode\.mode = 7 is not one of'),
    (lambda c: c.set_flapping_frequency(0.0, -1.0), r'wing_sync\.frequency_hz = -1 outside the allowed range'),
    (lambda c: c.set_unallocated(0.0, (0, 0, 0)), r'unallocated must have exactly 4 elements'),
])
def test_bad_input_is_refused_naming_the_field(call, match):
    with pytest.raises(ValueError, match=match):
        call(FlightController())


def test_time_must_not_go_backwards():
    c = FlightController()
    c.update(1.0)
    with pytest.raises(ValueError, match=r't_s = 0\.5 is earlier than the previous time 1'):
        c.update(0.5)
    c.add_imu(1.0, (0, 0, 0, 1), (0, 0, 0))
    with pytest.raises(ValueError, match='earlier than the previous sample'):
        c.add_imu(0.9, (0, 0, 0, 1), (0, 0, 0))


def test_set_config_rebuilds_the_filters_only_when_they_change():
    c = hovering(FlightControlConfig())
    att = c._att
    c.set_config(c.config.replace(**{'rate.kp_per_s': (1.0, 1.0, 1.0)}))
    assert c._att is att
    c.set_config(c.config.replace(**{'filter.kind': 'notch'}))
    assert c._att is not att


# ----------------------------------------------------------------------------- parameters
def test_yaml_has_every_parameter_in_range_and_builds():
    doc = yaml.safe_load((ROOT / 'config' / 'control_attitude.yaml').read_text())
    params = doc['/**/attitude_controller']['ros__parameters']
    for name, _, _, default, _, lo, hi, choices in A.attitude_controller_table():
        assert name in params, f'{name} missing from config/control_attitude.yaml'
        vals = params[name] if isinstance(params[name], list) else [params[name]]
        for v in vals:
            if choices:
                assert v in choices, (name, v)
            elif lo is not None and not isinstance(v, bool):
                assert lo <= v <= hi, (name, v, lo, hi)
    flight_control_config({k: v for k, v in params.items() if '.' in k})


def test_every_parameter_is_documented():
    doc = (ROOT / 'docs' / 'flight_control.md').read_text()
    missing = [r[0] for r in A.attitude_controller_table() if f'`{r[0]}`' not in doc]
    assert not missing, f'parameters missing from docs/flight_control.md: {missing}'


def test_node_parameters_are_in_the_yaml_and_documented():
    from tiltwing_control import attitude_node
    params = yaml.safe_load((ROOT / 'config' / 'control_attitude.yaml').read_text())
    params = params['/**/attitude_controller']['ros__parameters']
    doc = (ROOT / 'docs' / 'flight_control.md').read_text()
    for s in attitude_node.all_params():
        assert s.name in params and s.check(params[s.name]) is None, s.name
        assert f'`{s.name}`' in doc, s.name
