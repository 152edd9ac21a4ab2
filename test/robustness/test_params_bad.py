"""Bad parameters: start-up refusals naming the file and key, run-time sets refused with a reason.

Real node processes in a private domain; the run-time sets go over DDS through each node's
set_parameters service, one request per node carrying a bad value for every parameter it
declares (taken from the node's own spec table, so a new parameter is covered unasked).
"""
import math

import pytest

from robustness.robust_util import bad_value, exe, node_specs, share, to_msg_value
from rostest_util import wait_for

pytestmark = pytest.mark.ros

SIM_CASES = {
    'out_of_range': ('sim:\n  ros__parameters:\n    command_timeout_s: 500.0\n',
                     ["parameter 'command_timeout_s'", 'allowed [0.01, 60]']),
    'wrong_type': ('sim:\n  ros__parameters:\n    command_timeout_s: fast\n',
                   ["parameter 'command_timeout_s'", 'STRING', 'DOUBLE']),
    'unknown_key': ('/**:\n  ros__parameters:\n    real_time_factr: 2.0\n',
                    ["unknown parameter 'real_time_factr'", "did you mean 'real_time_factor'"]),
    'bad_choice': ('sim:\n  ros__parameters:\n    plant_mode: orbit\n',
                   ["parameter 'plant_mode' = 'orbit'", "'rig', 'free'"]),
    'malformed': ('sim:\n  ros__parameters:\n    wind_mps: [0.0, 0.0\n', ['malformed YAML at line 4']),
    'no_section': ('sim:\n  command_timeout_s: 1.0\n', ["section 'sim' needs a 'ros__parameters'"]),
    'bad_fault': ('sim:\n  ros__parameters:\n    fault_command: "weak_motor:left:2"\n',
                  ["parameter 'fault_command'", 'weak_motor value = 2 is out of range; allowed [0, 1]']),
}
HAL_CASES = {
    'out_of_range': ('actuator_output:\n  ros__parameters:\n    tilt_limit_rad: 3.0\n',
                     ["parameter 'tilt_limit_rad'", 'allowed [0.01, 1.5708]']),
    'unknown_key': ('/**/actuator_output:\n  ros__parameters:\n    esc.neutral: 1500.0\n',
                    ["unknown parameter 'esc.neutral'", "did you mean 'esc.neutral_us'"]),
    'malformed': ('actuator_output:\n  ros__parameters:\n    bus: emulated\n   motor_limit: 1.0\n',
                  ['malformed YAML at line']),
}


def test_bad_parameter_files_fail_at_startup_naming_file_and_key(ros_graph, tmp_path):
    runs = []
    for cases, pkg, name, base in ((SIM_CASES, 'tiltwing_sim', 'sim_node', 'config/sim.yaml'),
                                   (HAL_CASES, 'tiltwing_hal', 'actuator_output', 'config/hal_actuator_output.yaml')):
        for case, (text, needles) in cases.items():
            path = tmp_path / f'{name}_{case}.yaml'
            path.write_text(text)
            # the project's file first: the bad one must be blamed, not the good one
            p = ros_graph.run(f'{name}_{case}', exe(pkg, name) + [
                '--ros-args', '--params-file', f'{share(pkg)}/{base}', '--params-file', str(path),
                '-p', 'real_time_factor:=0.0' if pkg == 'tiltwing_sim' else 'arm_time_s:=0.1'])
            runs.append((p, str(path), needles))
    for p, path, needles in runs:
        wait_for(lambda: p.returncode is not None, 60, what=f'{p.label} to refuse its parameters')
        out = p.output()
        assert p.returncode == 2, (p.label, out[-2000:])
        assert f"'{path}'" in out, (p.label, out[-2000:])
        for n in needles:
            assert n in out, (p.label, n, out[-2000:])
        assert 'Traceback' not in out, (p.label, out[-2000:])


def test_every_ranged_parameter_of_every_node_refuses_bad_sets_over_dds(ros_graph):
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import GetParameters, SetParameters
    ros_graph.launch('tiltwing_control', 'flight.launch.xml', plant='sim', flight_control='true')
    ros_graph.run('left_wing_angle_sensor', exe('tiltwing_hal', 'wing_angle_sensor') + [
        '--ros-args', '-r', '__node:=left_wing_angle_sensor', '-r', '__ns:=/hal',
        '--params-file', f"{share('tiltwing_hal')}/config/hal_wing_angle_sensor.yaml",
        '-p', 'bus:=emulated', '-p', 'rate_hz:=400.0'])
    ros_graph.run('actuator_output', exe('tiltwing_hal', 'actuator_output') + [
        '--ros-args', '-r', '__ns:=/hal',
        '--params-file', f"{share('tiltwing_hal')}/config/hal_actuator_output.yaml", '-p', 'bus:=emulated'])
    client = ros_graph.node('param_client')
    ros_graph.spin()
    checked = {}
    for node, specs in node_specs().items():
        fqn = f'/hal/{node}' if node in ('left_wing_angle_sensor', 'actuator_output') else f'/{node}'
        cases = [(s, bad_value(s)) for s in specs]
        cases = [(s, v) for s, v in cases if v is not None]
        # NaN for every double too: ranges alone would let it through rclpy's descriptor check
        cases += [(s, math.nan) for s in specs if isinstance(s.default, float) and s.dynamic]
        get = client.create_client(GetParameters, f'{fqn}/get_parameters')
        setp = client.create_client(SetParameters, f'{fqn}/set_parameters')
        assert get.wait_for_service(timeout_sec=60.0), f'{fqn} did not come up'
        names = [s.name for s, _ in cases]

        def values():
            fut = get.call_async(GetParameters.Request(names=names))
            wait_for(fut.done, 20, what=f'{fqn} get_parameters')
            return [v for v in fut.result().values]
        before = values()
        req = SetParameters.Request(parameters=[Parameter(name=s.name, value=to_msg_value(v)) for s, v in cases])
        fut = setp.call_async(req)
        wait_for(fut.done, 20, what=f'{fqn} set_parameters')
        results = fut.result().results
        assert len(results) == len(cases)
        for (s, v), r in zip(cases, results):
            assert not r.successful, f'{fqn}: {s.name} := {v!r} was accepted'
            # rclpy's descriptor check comes first ("out of range Min: .., Max: .."), then
            # declare()'s ("allowed [lo, hi]", "read at start-up only"): either names both
            assert s.name in r.reason, (fqn, s.name, r.reason)
            ranged = s.allowed() in r.reason or ('out of range' in r.reason and 'Min' in r.reason)
            startup = f"'{s.name}' is read at start-up only" in r.reason
            assert ranged or (startup and not s.dynamic), (fqn, s.name, v, r.reason)
        assert values() == before, f'{fqn}: a refused set changed a value'
        checked[fqn] = len(cases)
    assert len(checked) == 7 and all(n > 0 for n in checked.values()), checked
    for p in ros_graph.group.procs:
        assert p.returncode is None, (p.label, p.output()[-2000:])
