"""Actuator core: ESC/servo mapping, arming, rate/range limits, failsafe."""

import math

import pytest

from tiltwing_hal.actuator_core import ActuatorCore, ActuatorLimits, EscConfig, ServoConfig

L_ESC, R_ESC, L_SERVO, R_SERVO = 0, 1, 2, 3


def core(**limits):
    lim = dict(arm_time_s=1.0, command_timeout_s=0.2, motor_rate_per_s=1000.0, tilt_rate_rad_s=1000.0)
    lim.update(limits)
    return ActuatorCore(
        escs=(EscConfig(channel=L_ESC), EscConfig(channel=R_ESC, reverse=True)),
        servos=(ServoConfig(channel=L_SERVO, pulse_at_minus90_us=1050, pulse_at_0_us=1480, pulse_at_plus90_us=1930),
                ServoConfig(channel=R_SERVO, pulse_at_minus90_us=1050, pulse_at_0_us=1520, pulse_at_plus90_us=1990,
                            direction=-1)),
        limits=ActuatorLimits(**lim))


def armed(**limits):
    c = core(**limits)
    c.update(0.0)
    c.update(1.01)
    assert c.state == 'armed'
    return c


def test_esc_mapping_bidirectional_and_unidirectional():
    esc = EscConfig(channel=0)
    assert esc.pulse_us(0.0) == 1500 and esc.pulse_us(0.01) == 1500 and esc.pulse_us(-0.01) == 1500
    assert esc.pulse_us(1.0) == 2000 and esc.pulse_us(-1.0) == 1000
    assert esc.pulse_us(0.021) == pytest.approx(1540, abs=1)
    assert esc.pulse_us(0.51) == pytest.approx(1540 + 460 * 0.5, abs=0.5)
    assert esc.pulse_us(-0.51) == pytest.approx(1460 - 460 * 0.5, abs=0.5)
    rev = EscConfig(channel=0, reverse=True)
    assert rev.pulse_us(1.0) == 1000
    uni = EscConfig(channel=0, bidirectional=False, neutral_us=1000, forward_start_us=1050, forward_max_us=2000)
    assert uni.pulse_us(0.0) == 1000 and uni.pulse_us(-1.0) == 1000 and uni.pulse_us(1.0) == 2000
    with pytest.raises(ValueError):
        EscConfig(channel=0, forward_start_us=1400)


def test_servo_mapping_endpoints_direction_and_clamp():
    s = ServoConfig(channel=0, pulse_at_minus90_us=1050, pulse_at_0_us=1480, pulse_at_plus90_us=1930)
    assert s.pulse_us(0.0) == 1480
    assert s.pulse_us(math.pi / 2) == pytest.approx(1930)
    assert s.pulse_us(-math.pi / 2) == pytest.approx(1050)
    assert s.pulse_us(math.pi / 4) == pytest.approx(1480 + 225)
    m = ServoConfig(channel=0, direction=-1)
    assert m.pulse_us(math.pi / 2) == pytest.approx(1000) and m.pulse_us(-math.pi / 2) == pytest.approx(2000)
    c = ServoConfig(channel=0, pulse_at_minus90_us=800, pulse_at_plus90_us=2200, min_us=900, max_us=2100)
    assert c.pulse_us(math.pi / 2) == 2100 and c.pulse_us(-math.pi / 2) == 900
    with pytest.raises(ValueError):
        ServoConfig(channel=0, pulse_at_0_us=2100)
    with pytest.raises(ValueError):
        ServoConfig(channel=0, direction=2)


def test_arming_holds_neutral_and_ignores_throttle():
    c = core()
    out = c.update(0.0)
    assert out.state == 'arming' and out.pulses_us[L_ESC] == 1500 and out.pulses_us[R_ESC] == 1500
    assert out.pulses_us[L_SERVO] == 1480 and out.pulses_us[R_SERVO] == 1520
    assert 'arming' in c.motor_command([0.5, 0.5], 0.5)
    assert c.update(0.6).pulses_us[L_ESC] == 1500
    out = c.update(1.01)
    assert out.state == 'armed' and out.pulses_us[L_ESC] == 1500   # not replayed
    assert c.motor_command([0.5, 0.5], 1.02) is None
    out = c.update(1.03)
    assert out.pulses_us[L_ESC] > 1700 and out.pulses_us[R_ESC] < 1300   # right ESC reversed


def test_tilt_commands_map_per_side():
    c = armed()
    c.motor_command([0.0, 0.0], 1.02)
    assert c.tilt_command([math.pi / 2, math.pi / 2], 1.02) is None
    out = c.update(1.03)
    assert out.pulses_us[L_SERVO] == pytest.approx(1930)
    assert out.pulses_us[R_SERVO] == pytest.approx(1050)   # mirrored servo
    assert out.tilts == pytest.approx((math.pi / 2, math.pi / 2))


def test_rate_limits():
    c = armed(motor_rate_per_s=2.0, tilt_rate_rad_s=1.0, command_timeout_s=1.0)
    c.motor_command([1.0, 1.0], 1.01)
    c.tilt_command([1.0, -1.0], 1.01)
    out = c.update(1.11)
    assert out.motors[0] == pytest.approx(0.2) and out.tilts[0] == pytest.approx(0.1)
    assert out.tilts[1] == pytest.approx(-0.1)
    c.motor_command([1.0, 1.0], 1.11)
    out = c.update(1.61)
    assert out.motors[0] == pytest.approx(1.0)


def test_range_limits_clamp_tilt_and_motor_limit():
    c = armed(tilt_limit_rad=1.0, motor_limit=0.8)
    note = c.tilt_command([1.5, -1.5], 1.01)
    assert 'clamped' in note
    c.motor_command([1.0, -1.0], 1.01)
    out = c.update(1.02)
    assert out.tilts == pytest.approx((1.0, -1.0)) and out.motors == pytest.approx((0.8, -0.8))
    assert c.rejections['tilt_command.data (limit)'] == 1


@pytest.mark.parametrize('bad', [[float('nan'), 0.0], [0.0, float('inf')], [1.5, 0.0], [0.0, -1.0001]])
def test_failsafe_on_bad_motor_command(bad):
    c = armed()
    c.motor_command([0.6, 0.6], 1.01)
    c.tilt_command([0.3, 0.2], 1.01)
    assert c.update(1.02).pulses_us[L_ESC] > 1600
    why = c.motor_command(bad, 1.03)
    assert why and 'motor_command.data[' in why
    out = c.update(1.04)
    assert out.state == 'failsafe' and out.failsafe_reason == why
    assert out.pulses_us[L_ESC] == 1500 and out.pulses_us[R_ESC] == 1500
    assert out.tilts == pytest.approx((0.3, 0.2))   # held
    assert any('FAILSAFE' in text for _, text in c.drain_events())
    # tilt commands do not move the held tilts while in failsafe
    c.tilt_command([1.0, 1.0], 1.05)
    assert c.update(1.06).tilts == pytest.approx((0.3, 0.2))
    # a valid command ends it (not latched by default)
    assert c.motor_command([0.4, 0.4], 1.07) is None
    out = c.update(1.08)
    assert out.state == 'armed' and out.pulses_us[L_ESC] > 1600


def test_failsafe_on_bad_tilt_command():
    c = armed()
    c.motor_command([0.6, 0.6], 1.01)
    c.tilt_command([0.3, 0.2], 1.01)
    c.update(1.02)
    why = c.tilt_command([float('nan'), 0.0], 1.03)
    assert 'tilt_command.data[0] (left)' in why
    out = c.update(1.04)
    assert out.state == 'failsafe' and out.motors == (0.0, 0.0) and out.tilts == pytest.approx((0.3, 0.2))


def test_failsafe_on_timeout_and_resume():
    c = armed()
    c.motor_command([0.5, 0.5], 1.01)
    assert c.update(1.1).state == 'armed'
    out = c.update(1.3)
    assert out.state == 'failsafe' and 'no motor command' in out.failsafe_reason
    assert out.pulses_us[L_ESC] == 1500
    c.motor_command([0.5, 0.5], 1.31)
    assert c.update(1.32).state == 'armed'


def test_failsafe_latch_needs_zero_first():
    c = armed(failsafe_latch=True)
    c.motor_command([0.5, 0.5], 1.01)
    c.update(1.3)
    assert c.state == 'failsafe'
    assert 'latched' in c.motor_command([0.5, 0.5], 1.31)
    assert c.update(1.32).state == 'failsafe'
    c.motor_command([0.0, 0.0], 1.33)
    assert c.update(1.34).state == 'armed'


def test_wrong_length_rejected_without_output_change():
    c = armed()
    c.motor_command([0.5, 0.5], 1.01)
    c.update(1.02)
    why = c.motor_command([0.1, 0.2, 0.3], 1.03)
    assert 'expected [left, right]' in why
    out = c.update(1.04)
    assert out.state == 'armed' and out.motors == pytest.approx((0.5, 0.5))
    assert c.rejections['motor_command.data (length)'] == 1


def test_unidirectional_negative_clamped():
    c = ActuatorCore(
        escs=(EscConfig(channel=0, bidirectional=False, neutral_us=1000, forward_start_us=1050, forward_max_us=2000),
              EscConfig(channel=1, bidirectional=False, neutral_us=1000, forward_start_us=1050, forward_max_us=2000)),
        servos=(ServoConfig(channel=2), ServoConfig(channel=3)),
        limits=ActuatorLimits(arm_time_s=0.0, motor_rate_per_s=1000.0))
    c.update(0.0)
    note = c.motor_command([-0.5, 0.5], 0.01)
    assert 'unidirectional' in note
    out = c.update(0.02)
    assert out.pulses_us[0] == 1000 and out.pulses_us[1] > 1400
