"""The wheel-world CLI's YAML -> message filling (tiltwing_common.cli.fill): nested messages,
sequences of messages (SetParameters, as `ros2 param set` sends it), and clear errors."""
import pytest

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Float64MultiArray
from tiltwing_common.cli import fill


def test_sequence_of_messages_is_filled_element_by_element():
    req = fill(SetParameters.Request(), {'parameters': [
        {'name': 'servo.variant', 'value': {'type': ParameterType.PARAMETER_STRING, 'string_value': 'paper'}},
        {'name': 'servo.paper_kp_per_rad', 'value': {'type': ParameterType.PARAMETER_DOUBLE, 'double_value': 2.5}}]})
    assert [p.name for p in req.parameters] == ['servo.variant', 'servo.paper_kp_per_rad']
    assert req.parameters[0].value.string_value == 'paper'
    assert req.parameters[1].value.double_value == 2.5


def test_primitive_sequences_and_nested_fields():
    msg = fill(Float64MultiArray(), {'data': [0.2, 0.3], 'layout': {'data_offset': 1}})
    assert list(msg.data) == [0.2, 0.3] and msg.layout.data_offset == 1


@pytest.mark.parametrize('values, words', [
    ({'parameters': {'name': 'x'}}, 'expected a list of Parameter'),
    ({'parameters': [{'nam': 'x'}]}, "no field 'nam'"),
    ({'params': []}, "no field 'params'"),
])
def test_bad_fields_are_refused_naming_them(values, words):
    with pytest.raises(SystemExit, match=words):
        fill(SetParameters.Request(), values)
