import math

import pytest

from tiltwing_common.checks import InputError, RejectionThrottle, check_scalar, check_vector


def test_vector_accepts_in_range():
    assert list(check_vector([0.5, -1.0], 'data', 2, -1.0, 1.0)) == [0.5, -1.0]


@pytest.mark.parametrize('values, needle', [
    ([0.5], "has 1 element(s); expected exactly 2"),
    ([0.5, 1.5], "'data[1] (right)' = 1.5 is out of range; allowed range [-1, 1]"),
    ([math.nan, 0.0], "'data[0] (left)' = nan is not finite"),
    ([0.0, math.inf], "'data[1] (right)' = inf is not finite"),
])
def test_vector_rejections_name_field_and_range(values, needle):
    with pytest.raises(InputError) as e:
        check_vector(values, 'data', 2, -1.0, 1.0, names=['left', 'right'])
    assert needle in str(e.value)


def test_scalar_rejects_non_numbers():
    with pytest.raises(InputError, match="'mode' = 'x' is not a number"):
        check_scalar('x', 'mode')


def test_rejection_throttle_is_per_field_and_counts_everything():
    now = [0.0]
    th = RejectionThrottle(period_s=1.0, clock=lambda: now[0])
    assert th.should_log('motor', 'data[0]')
    assert not th.should_log('motor', 'data[0]')      # same field within the period
    assert th.should_log('motor', 'data[1]')          # another field is not hidden
    assert th.should_log('tilt', 'data[0]')           # nor another source
    now[0] = 1.5
    assert th.should_log('motor', 'data[0]')
    assert th.total == 5 and th.counts[('motor', 'data[0]')] == 3


def test_input_error_carries_the_field():
    with pytest.raises(InputError) as e:
        check_vector([0.0, 9.0], 'data', 2, -1.0, 1.0)
    assert e.value.field == 'data[1]'
