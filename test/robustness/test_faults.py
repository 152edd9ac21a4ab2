"""tiltwing_sim.faults: what each injected fault does to commands and measurements."""
import math

import pytest

from tiltwing_sim.faults import FaultInjector, parse, parse_schedule


def inj(*cmds, t=0.0):
    f = FaultInjector(seed=1)
    for c in cmds:
        f.command(c, t)
    return f


@pytest.mark.parametrize('text, needle', [
    ('explode:left', "fault kind 'explode': allowed one of dropout"),
    ('dropout', "needs a side"),
    ('dropout:middle', "needs a side"),
    ('noise:left:-1', 'noise value = -1 is out of range; allowed [1e-06, 3.14159]'),
    ('noise:left:nan', 'noise value = nan is out of range'),
    ('weak_motor:right:1.5', 'weak_motor value = 1.5 is out of range; allowed [0, 1]'),
    ('freeze:left:0.3', 'freeze takes no value'),
    ('dropout:left/-2', 'duration (after /) = -2 is out of range'),
    ('dropout:left/abc', "duration (after /) 'abc' is not a number"),
    ('clear:bogus', "clear: fault kind 'bogus'"),
])
def test_malformed_commands_are_refused_naming_the_part(text, needle):
    with pytest.raises(ValueError, match=None) as e:
        inj(text)
    assert needle in str(e.value)


def test_schedule_items_need_a_start_and_are_sorted():
    s = parse_schedule('weak_motor:left:0.6@3.0; dropout:both/0.2@1.0')
    assert [(f.kind, f.side, f.start_s) for f in s] == [('dropout', 'left', 1.0), ('dropout', 'right', 1.0),
                                                          ('weak_motor', 'left', 3.0)]
    with pytest.raises(ValueError, match='expected kind:side'):
        parse_schedule('dropout:left')


def test_dropout_hides_one_wing_for_its_duration():
    f = inj('dropout:left/0.5', t=1.0)
    assert f.apply_flap(0, 0.3, 2.0, 0.99) == (0.3, 2.0)      # not yet
    assert f.apply_flap(0, 0.3, 2.0, 1.2) is None
    assert f.apply_flap(1, 0.3, 2.0, 1.2) == (0.3, 2.0)       # the other wing unaffected
    assert f.apply_flap(0, 0.3, 2.0, 1.5) == (0.3, 2.0)       # over
    assert f.active(1.2) and not f.active(1.6)


def test_freeze_holds_the_onset_value_with_zero_velocity_until_cleared():
    f = inj('freeze:right')
    assert f.apply_flap(1, 0.7, 5.0, 0.1) == (0.7, 0.0)
    assert f.apply_flap(1, -0.4, 5.0, 0.2) == (0.7, 0.0)
    assert f.command('clear:freeze', 0.3) == 'cleared 1 fault(s)'
    assert f.apply_flap(1, -0.4, 5.0, 0.4) == (-0.4, 5.0)


def test_noise_has_the_requested_spread_and_no_bias():
    f = inj('noise:left:0.1')
    err = [f.apply_flap(0, 0.2, 0.0, 0.01 * i)[0] - 0.2 for i in range(4000)]
    mean = sum(err) / len(err)
    sd = math.sqrt(sum((e - mean) ** 2 for e in err) / len(err))
    assert abs(mean) < 0.01 and sd == pytest.approx(0.1, rel=0.08)


def test_reset_is_a_gap_then_a_jump():
    f = inj('reset:left:0.4/0.1', t=2.0)
    assert f.apply_flap(0, 0.1, 1.0, 2.05) is None
    assert f.apply_flap(0, 0.1, 1.0, 2.11) == pytest.approx((0.5, 1.0))
    assert f.apply_flap(0, 0.1, 1.0, 9.0) == pytest.approx((0.5, 1.0))   # until cleared
    f.clear()
    assert f.apply_flap(0, 0.1, 1.0, 9.1) == (0.1, 1.0)


def test_stuck_servo_holds_the_true_tilt_at_onset():
    f = inj('tilt_stuck:left')
    assert f.needs_true_tilt(0.0)
    assert f.apply_tilt([0.8, 0.8], 0.0, 0.001, true_tilt=[0.2, 0.3]) == [0.2, 0.8]
    assert not f.needs_true_tilt(0.1)
    assert f.apply_tilt([-0.8, -0.8], 0.1, 0.001) == [0.2, -0.8]


def test_slow_servo_setpoint_moves_at_the_given_rate():
    f = inj('tilt_slow:both:0.5')
    out = f.apply_tilt([1.0, -1.0], 0.0, 0.01, true_tilt=[0.0, 0.0])
    assert out == pytest.approx([0.005, -0.005])
    for i in range(1, 100):
        out = f.apply_tilt([1.0, -1.0], 0.01 * i, 0.01)
    assert out == pytest.approx([0.5, -0.5])   # 1 s at 0.5 rad/s


def test_weak_motor_scales_one_side_and_a_new_fault_replaces_the_old():
    f = inj('weak_motor:right:0.6')
    assert f.apply_motor([0.5, 0.5], 0.0) == pytest.approx([0.5, 0.3])
    f.command('weak_motor:right:0.9', 0.0)
    assert f.apply_motor([0.5, 0.5], 0.0) == pytest.approx([0.5, 0.45])
    assert len(f.faults) == 1
    f.command('clear', 0.0)
    assert f.apply_motor([0.5, 0.5], 0.0) == [0.5, 0.5] and not f.faults


def test_both_sides_and_defaults():
    fs = parse('weak_motor:both')
    assert [(x.side, x.value) for x in fs] == [('left', 0.5), ('right', 0.5)]
    assert parse('reset:left')[0].duration_s == pytest.approx(0.05)
