"""tiltwing_common.params on a real rclpy node: ranges, choices, int overrides, read-only."""
import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from tiltwing_common.params import ParameterError, ParamSpec, declare

SPECS = [ParamSpec('rate_hz', 100.0, 'rate, Hz', 1.0, 1000.0),
         ParamSpec('mode', 'rig', 'plant mode', choices=('rig', 'free')),
         ParamSpec('wind_mps', [0.0, 0.0, 0.0], 'wind, m/s', -50.0, 50.0),
         ParamSpec('seed', 0, 'seed', 0, 10, dynamic=False)]


@pytest.fixture
def ctx(ros_domain):
    c = rclpy.Context()
    rclpy.init(context=c, domain_id=ros_domain)  # a private domain, like every DDS test
    yield c
    rclpy.try_shutdown(context=c)


def make(ctx, **overrides):
    node = Node('p', context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    return node, declare(node, SPECS)


def test_integer_overrides_are_accepted_for_doubles(ctx):
    node, p = make(ctx, rate_hz=50, wind_mps=[1, 2, 3])
    assert p['rate_hz'] == 50.0 and isinstance(p['rate_hz'], float)
    assert p['wind_mps'] == [1.0, 2.0, 3.0]
    node.destroy_node()


@pytest.mark.parametrize('overrides, needle', [
    ({'rate_hz': 5000.0}, "'rate_hz'"),
    ({'mode': 'space'}, "parameter 'mode' = 'space': allowed one of 'rig', 'free'"),
    ({'wind_mps': [0.0, 99.0, 0.0]}, "parameter 'wind_mps' = 99.0 is out of range: allowed [-50, 50]"),
])
def test_bad_startup_values_name_the_key(ctx, overrides, needle):
    with pytest.raises(ParameterError, match=needle.replace('[', r'\[').replace(']', r'\]')):
        make(ctx, **overrides)


def test_runtime_sets_are_checked_and_startup_only_is_read_only(ctx):
    node, p = make(ctx)
    r = node.set_parameters([Parameter('rate_hz', value=2000.0)])[0]
    assert not r.successful and 'rate_hz' in r.reason
    r = node.set_parameters([Parameter('mode', value='free')])[0]
    assert r.successful and p['mode'] == 'free'
    r = node.set_parameters([Parameter('seed', value=3)])[0]
    assert not r.successful and "'seed' is read at start-up only" in r.reason
    assert '(read at start-up)' in node.describe_parameter('seed').description
    assert 'allowed: [1, 1000]' in node.describe_parameter('rate_hz').additional_constraints
    node.destroy_node()
