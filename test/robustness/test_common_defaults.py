"""The stack keeps its graph on this host unless the user chose a discovery range."""
import os
import subprocess
import sys
import time

import pytest

from tiltwing_common.runtime import localhost_by_default


@pytest.mark.parametrize('given, expected', [(None, 'LOCALHOST'), ('', 'LOCALHOST'),
                                             ('SUBNET', 'SUBNET'), ('OFF', 'OFF')])
def test_unset_range_becomes_localhost_a_chosen_one_is_kept(given, expected):
    env = {} if given is None else {'ROS_AUTOMATIC_DISCOVERY_RANGE': given}
    assert localhost_by_default(env) == expected
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == expected


def test_a_node_process_started_without_the_variable_runs_localhost(ros_domain):
    # A real node entry point (bad parameters make it exit right after the default is
    # applied): the range must be set in its environment before rclpy.init.
    code = ('import os, sys\n'
            'from tiltwing_common import runtime\n'
            'def factory():\n'
            '    print("RANGE=" + os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]); sys.stdout.flush()\n'
            '    raise runtime.ParameterError("stop here")\n'
            'sys.exit(runtime.run_node(factory, args=[]))\n')
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    env['ROS_DOMAIN_ID'] = str(ros_domain)
    r = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True, timeout=60)
    assert 'RANGE=LOCALHOST' in r.stdout, r.stdout + r.stderr
    assert r.returncode == 2 and 'stop here' in r.stderr


def test_array_parameters_as_rclpy_gives_them_are_range_checked():
    # rclpy hands DOUBLE_ARRAY values over as array.array: the check must see each element
    import array
    from tiltwing_common.params import ParamSpec
    s = ParamSpec('wind_mps', [0.0, 0.0, 0.0], 'wind, m/s', -50.0, 50.0)
    assert "'wind_mps' = 75.0 is out of range" in s.check(array.array('d', [75.0, 0.0, 0.0]))
    assert 'not finite' in s.check(array.array('d', [0.0, float('nan'), 0.0]))
    assert s.check(array.array('d', [1.0, 2.0, 3.0])) is None


def _udp_ports():
    ports = set()
    for path in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            with open(path) as f:
                next(f)
                for line in f:
                    ports.add(int(line.split()[1].rsplit(':', 1)[1], 16))
        except OSError:
            pass
    return ports


@pytest.mark.ros
@pytest.mark.parametrize('given, multicast', [(None, False), ('SUBNET', True)])
def test_a_node_started_without_a_range_does_not_listen_for_lan_discovery(ros_domain, tmp_path, given, multicast):
    """Behaviour, not configuration: the DDS participant of a node started with no range set
    binds no multicast discovery port (7400 + 250 domain); with SUBNET asked for, it does."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from rostest_util import wait_for
    from tiltwing_common.processes import ProcessGroup
    if not os.path.exists('/proc/net/udp'):
        pytest.skip('no /proc/net/udp on this system')
    group = ProcessGroup(env={'ROS_DOMAIN_ID': str(ros_domain)}, log_dir=str(tmp_path))
    group.env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    if given:
        group.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = given
    port = 7400 + 250 * ros_domain
    ctl = get_package_share_directory('tiltwing_control')
    with group:
        exe = f"{get_package_prefix('tiltwing_control')}/lib/tiltwing_control/dihedral_servo"
        p = group.start('dihedral_servo', [sys.executable, exe, '--ros-args',
                                           '--params-file', f'{ctl}/config/control.yaml'])
        wait_for(lambda: '[dihedral_servo]' in p.output() or p.returncode is not None, 60, what='the node up')
        assert p.returncode is None, p.output()
        if multicast:
            wait_for(lambda: port in _udp_ports(), 20, what=f'multicast discovery port {port} bound')
        else:
            time.sleep(1.0)   # not a timing assertion: give a wrong bind the chance to show
            assert port not in _udp_ports()


def test_params_file_checks_accept_rcl_layouts_and_name_what_is_wrong(tmp_path):
    from tiltwing_common.params import check_params_files, source_of
    good = tmp_path / 'good.yaml'
    good.write_text('/**:\n  ros__parameters:\n    a: 1\n'
                    'robot1:\n  wing_sync:\n    ros__parameters:\n      sync:\n        gain: 2.0\n')
    assert check_params_files(['x', '--params-file', str(good)]) is None
    argv = ['x', '--params-file', str(good)]
    assert source_of('sync.gain', '/robot1/wing_sync', argv) == f"parameter file '{good}'"
    assert source_of('sync.gain', '/wing_sync', argv) == 'the command line'     # other namespace
    assert source_of('a', '/anything', argv + ['-p', 'a:=3']) == 'the command line'
    bad = tmp_path / 'bad.yaml'
    bad.write_text('robot1:\n  wing_sync:\n    gain: 2.0\n')
    assert "section 'robot1/wing_sync' needs a 'ros__parameters' mapping ('gain' is directly under it)" \
        in check_params_files(['--params-file', str(bad)])
    bad.write_text('sim: [1, 2\n')
    assert 'malformed YAML at line 2' in check_params_files(['--params-file', str(bad)])
