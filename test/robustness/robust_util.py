"""Helpers of the robustness tests: node executables, their parameter tables, bad values."""
import math
import sys
import threading
import time


def exe(pkg, name):
    from ament_index_python.packages import get_package_prefix
    return [sys.executable, f'{get_package_prefix(pkg)}/lib/{pkg}/{name}']


def share(pkg):
    from ament_index_python.packages import get_package_share_directory
    return get_package_share_directory(pkg)


def node_specs():
    """{node name: its ParamSpec table}, taken from the nodes' own modules (no second copy)."""
    from tiltwing_control import attitude_node, dihedral_servo_node, mode_manager_node, wing_sync_node
    from tiltwing_hal import actuator_output_node, wing_angle_sensor_node
    from tiltwing_sim import sim_node
    return {
        'sim': sim_node.NODE_PARAMS + sim_node.physical_param_specs(),
        'wing_sync': wing_sync_node.all_params(),
        'mode_manager': mode_manager_node.all_params(),
        'dihedral_servo': dihedral_servo_node.all_params(),
        'attitude_controller': attitude_node.all_params(),
        'left_wing_angle_sensor': wing_angle_sensor_node.PARAMS,
        'actuator_output': actuator_output_node.PARAMS,
    }


def _beyond(lo, hi, integer):
    """A value just outside [lo, hi] (above if bounded above), or None if unbounded."""
    if hi is not None:
        v = hi + (1 if integer else max(1.0, abs(hi)) * 0.5)
    elif lo is not None:
        v = lo - (1 if integer else max(1.0, abs(lo)) * 0.5)
    else:
        return None
    return int(v) if integer else float(v)


def bad_value(spec):
    """A value `spec` must refuse at run time, or None if its type admits no bad value."""
    d = spec.default
    if spec.choices is not None:
        return 'no_such_choice'
    if isinstance(d, bool) or isinstance(d, str):
        return None
    if isinstance(d, (int, float)):
        return _beyond(spec.lo, spec.hi, isinstance(d, int))
    if isinstance(d, list) and d and isinstance(d[0], (int, float)) and not isinstance(d[0], bool):
        b = _beyond(spec.lo, spec.hi, isinstance(d[0], int))
        return None if b is None else [b] + list(d[1:])
    return None


def to_msg_value(v):
    from rclpy.parameter import Parameter
    return Parameter('x', value=v).get_parameter_value()


class Recorder:
    def __init__(self):
        self.lock = threading.Lock()
        self.msgs = []

    def __call__(self, msg):
        with self.lock:
            self.msgs.append((time.monotonic(), msg))

    def snapshot(self):
        with self.lock:
            return [m for _, m in self.msgs]

    def clear(self):
        with self.lock:
            self.msgs = []


def finite(*values):
    return all(math.isfinite(float(v)) for v in values)


# ------------------------------------------------------------------ DDS test helpers
def stamp_s(header) -> float:
    """A std_msgs/Header stamp in seconds."""
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


def set_param(node, target, name, value):
    """Set one parameter of node `target` through its set_parameters service; the result."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters
    from rostest_util import wait_for
    cli = node.create_client(SetParameters, f'{target}/set_parameters')
    assert cli.wait_for_service(timeout_sec=30.0)
    fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=to_msg_value(value))]))
    wait_for(fut.done, 20, what=f'set {name}')
    return fut.result().results[0]


def node_status(diag, name):
    """[(stamp s, level int, message, {key: value})] of the /diagnostics status `name` recorded by `diag`."""
    out = []
    for arr in diag.snapshot():
        for s in arr.status:
            if s.name == name:
                level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
                out.append((stamp_s(arr.header), level, s.message, {kv.key: kv.value for kv in s.values}))
    return out


def request_hover(set_mode, timeout_s: float = 40.0):
    """Ask mode_manager/set_mode for HOVER until it is accepted (a guard may not be met yet)."""
    from rostest_util import wait_for
    from tiltwing_msgs.msg import FlightMode
    from tiltwing_msgs.srv import SetMode
    assert set_mode.wait_for_service(timeout_sec=30.0)

    def hover():
        fut = set_mode.call_async(SetMode.Request(mode=FlightMode.HOVER))
        wait_for(fut.done, 10, what='set_mode')
        return fut.result().accepted
    wait_for(hover, timeout_s, what='HOVER accepted')
