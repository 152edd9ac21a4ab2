"""Property-based bad input over the pure validation cores (hypothesis, derandomised).

The cores every node runs its subscribed messages through: tiltwing_common.checks (plant
nodes, wing_sync), tiltwing_control.validation and ros_util.joint_samples (control nodes),
and the HAL's actuator core. For any input, either a valid value comes out or the error
names the field (and the allowed range); nothing invalid ever passes.
"""
import math

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from tiltwing_common.checks import InputError, check_scalar, check_vector

SETTINGS = settings(max_examples=300, derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

# Every float, NaN and ±inf included, with extra weight on the boundaries that matter.
any_float = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                      st.sampled_from([math.nan, math.inf, -math.inf, 1.0, -1.0, 1.0 + 1e-9,
                                       math.pi / 2, math.pi / 2 + 1e-9, 0.0]))
vectors = st.lists(any_float, min_size=0, max_size=5)


def _valid(vals, n, lo, hi):
    return len(vals) == n and all(math.isfinite(v) and lo <= v <= hi for v in vals)


@SETTINGS
@given(vals=vectors, lim=st.sampled_from([1.0, math.pi / 2]))
def test_common_check_vector_passes_only_valid_commands(vals, lim):
    if _valid(vals, 2, -lim, lim):
        out = check_vector(vals, 'data', 2, -lim, lim, names=('left', 'right'))
        assert list(out) == vals
        return
    with pytest.raises(InputError) as e:
        check_vector(vals, 'data', 2, -lim, lim, names=('left', 'right'))
    msg, field = str(e.value), e.value.field
    assert field.startswith('data') and f"field '{field}'" in msg
    if len(vals) != 2:
        assert 'expected exactly 2' in msg and field == 'data'
    else:
        assert f'allowed range [{-lim:.6g}, {lim:.6g}]' in msg
        bad = next(i for i, v in enumerate(vals) if not (math.isfinite(v) and -lim <= v <= lim))
        assert field == f"data[{bad}] ({('left', 'right')[bad]})"   # the first bad element


@SETTINGS
@given(value=st.one_of(any_float, st.text(max_size=4), st.none(), st.lists(st.floats(), max_size=2)))
def test_common_check_scalar_names_the_field(value):
    try:   # float() semantics: a numeric string converts (ROS fields are typed anyway)
        f = float(value)
    except (TypeError, ValueError):
        f = math.nan
    if math.isfinite(f) and -2.0 <= f <= 3.0:
        assert check_scalar(value, 'force.z', -2.0, 3.0) == f
    else:
        with pytest.raises(InputError, match=r"field 'force\.z'"):
            check_scalar(value, 'force.z', -2.0, 3.0)


@SETTINGS
@given(vals=vectors, n=st.integers(1, 3))
def test_control_validation_check_vector(vals, n):
    from tiltwing_control.validation import check_vector as cv
    if _valid(vals, n, -1.0, 1.0):
        assert list(cv('tilt', vals, n, -1.0, 1.0)) == vals
    else:
        with pytest.raises(ValueError, match=r'^tilt'):
            cv('tilt', vals, n, -1.0, 1.0)


@SETTINGS
@given(v=any_float, prev=st.one_of(st.none(), st.floats(0.0, 1e6)))
def test_control_validation_scalars(v, prev):
    from tiltwing_control import validation as va
    finite = math.isfinite(v)
    for fn, args, ok in ((va.check_finite, (), finite),
                         (va.check_range, (-1.0, 1.0), finite and -1.0 <= v <= 1.0),
                         (va.check_positive, (10.0,), finite and 0.0 < v <= 10.0),
                         (va.check_time, (prev,), finite and v >= 0.0 and (prev is None or v >= prev))):
        if ok:
            assert fn('x_s', v, *args) == v
        else:
            with pytest.raises(ValueError) as e:
                fn('x_s', v, *args)
            assert str(e.value).startswith('x_s')
            if fn is not va.check_finite and finite:
                assert 'allowed range' in str(e.value)
    w = va.wrap_pi(v) if finite else None
    assert w is None or -math.pi <= w < math.pi


names = st.lists(st.sampled_from(['left_flap', 'right_flap', 'left_tilt', 'other']), max_size=4)


@SETTINGS
@given(names=names, pos=vectors, vel=vectors)
def test_joint_samples_never_return_an_invalid_angle(names, pos, vel):
    from sensor_msgs.msg import JointState
    from tiltwing_control.ros_util import joint_samples
    msg = JointState(name=names, position=pos, velocity=vel)
    try:
        out = joint_samples(msg, ('left_flap', 'right_flap'))
    except InputError as exc:
        assert exc.field.startswith('position') and f"'{exc.field}'" in str(exc)
        return
    for joint, (p, v) in out.items():
        assert joint in ('left_flap', 'right_flap')
        assert math.isfinite(p) and abs(p) <= math.pi
        assert v is None or math.isfinite(v)


command = st.one_of(vectors, st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2))
events = st.lists(st.tuples(st.sampled_from(['motor', 'tilt']), command,
                            st.floats(0.0, 0.2)), min_size=1, max_size=40)


@SETTINGS
@given(evs=events)
def test_hal_actuator_core_pulses_always_in_range(evs):
    from tiltwing_hal.actuator_core import ActuatorCore, ActuatorLimits, EscConfig, ServoConfig
    escs = (EscConfig(channel=0), EscConfig(channel=1))
    servos = (ServoConfig(channel=2), ServoConfig(channel=3, direction=-1))
    core = ActuatorCore(escs=escs, servos=servos, limits=ActuatorLimits(arm_time_s=0.0, tilt_limit_rad=1.2))
    t = 0.0
    for kind, vals, dt in evs:
        t += dt
        why = (core.motor_command if kind == 'motor' else core.tilt_command)(vals, t)
        lim = (1.0 if kind == 'motor' else math.pi / 2) + 1e-9   # the core's rounding tolerance
        bad_value = len(vals) == 2 and not all(math.isfinite(v) and abs(v) <= lim for v in vals)
        if len(vals) != 2 or bad_value:
            assert why and f'{kind}_command' in why and ('data[' in why or 'expected [left, right]' in why)
        out = core.update(t)
        if bad_value:   # NaN/inf/out of range on either topic: motors to neutral at once
            assert out.state == 'failsafe' and out.motors == (0.0, 0.0)
        assert all(math.isfinite(m) and abs(m) <= 1.0 for m in out.motors)
        assert all(math.isfinite(b) and abs(b) <= 1.2 + 1e-12 for b in out.tilts)
        for ch, us in out.pulses_us.items():
            assert math.isfinite(us)
            if ch in (0, 1):
                assert 1000.0 <= us <= 2000.0
            else:
                assert servos[ch - 2].min_us <= us <= servos[ch - 2].max_us
