"""The launch-file reader: what it starts is exactly what the XML says."""
from pathlib import Path

import pytest

from tiltwing_common import launch_xml
from tiltwing_common.launch_xml import LaunchError


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_args_params_remaps_and_conditions(tmp_path):
    params = write(tmp_path, 'p.yaml', '/**:\n  ros__parameters: {a: 1}\n')
    inner = write(tmp_path, 'inner.launch.xml', f'''<launch>
      <arg name="mode" default="x"/>
      <node pkg="tiltwing_sim" exec="sim_node" name="sim_$(var mode)" namespace="robot">
        <param from="{params}"/>
        <param name="plant_mode" value="$(var mode)"/>
        <remap from="a" to="b"/>
      </node>
    </launch>''')
    outer = write(tmp_path, 'outer.launch.xml', f'''<launch>
      <arg name="which" default="free"/>
      <arg name="flag" default="false"/>
      <include file="{inner}"><arg name="mode" value="$(var which)"/></include>
      <node pkg="tiltwing_sim" exec="aero_study" if="$(var flag)"/>
      <group unless="$(var flag)"><push-ros-namespace namespace="g"/>
        <node pkg="tiltwing_sim" exec="rig_experiments" args="--out x --quick"/>
      </group>
    </launch>''')
    nodes = launch_xml.load(outer, {'which': 'rig'})
    assert [n.executable for n in nodes] == ['sim_node', 'rig_experiments']
    sim, rig = nodes
    assert sim.name == 'sim_rig' and sim.namespace == '/robot'
    assert sim.params == {'plant_mode': 'rig'} and sim.params_files == [params]
    assert sim.remaps == [('a', 'b')]
    assert sim.ros_args() == ['--ros-args', '-r', '__node:=sim_rig', '-r', '__ns:=/robot',
                              '--params-file', params, '-p', 'plant_mode:=rig', '-r', 'a:=b']
    assert rig.namespace == '/g' and rig.args == ['--out', 'x', '--quick']
    flagged = launch_xml.load(outer, {'flag': 'true'})
    assert [n.executable for n in flagged] == ['sim_node', 'aero_study']


def test_an_including_files_value_reaches_the_included_file(tmp_path):
    """As ros2 launch: an included file's <arg> default applies only when the configuration
    is not already set by an including file (or the command line)."""
    inner = write(tmp_path, 'inner.launch.xml', """<launch>
      <arg name="real_time_factor" default="1.0"/>
      <node pkg="tiltwing_sim" exec="sim_node" name="sim">
        <param name="real_time_factor" value="$(var real_time_factor)"/>
      </node>
    </launch>""")
    outer = write(tmp_path, 'outer.launch.xml', f"""<launch>
      <arg name="real_time_factor" default="0.5"/>
      <include file="{inner}"/>
    </launch>""")
    plain = write(tmp_path, 'plain.launch.xml', f"""<launch><include file="{inner}"/></launch>""")
    assert launch_xml.load(outer)[0].params == {'real_time_factor': '0.5'}
    assert launch_xml.load(outer, {'real_time_factor': '2.0'})[0].params == {'real_time_factor': '2.0'}
    assert launch_xml.load(plain)[0].params == {'real_time_factor': '1.0'}


@pytest.mark.parametrize('body, needle', [
    ('<node pkg="p" exec="e"><env name="A" value="1"/></node>', '<env> inside <node> is not supported'),
    ('<timer period="1"/>', 'element not supported'),
    ('<node pkg="p" exec="$(var missing)"/>', "launch argument 'missing' is not set"),
    ('<node pkg="p" exec="e" if="maybe"/>', "must be true or false"),
    ('<arg name="x"/>', "argument 'x' has no default"),
])
def test_unsupported_or_wrong_files_fail_loudly(tmp_path, body, needle):
    f = write(tmp_path, 'bad.launch.xml', f'<launch>{body}</launch>')
    with pytest.raises(LaunchError, match=needle):
        launch_xml.load(f)


@pytest.mark.parametrize('pkg, name, args', [
    ('tiltwing_sim', 'sim.launch.xml', {}),
    ('tiltwing_sim', 'rig_experiments.launch.xml', {'quick': 'true'}),
    ('tiltwing_hal', 'hal.launch.xml', {'bus': 'i2c'}),
    ('tiltwing_control', 'plant.launch.xml', {'plant': 'hal'}),
    ('tiltwing_control', 'flight.launch.xml', {}),
    ('tiltwing_control', 'flight.launch.xml', {'plant': 'hal', 'flight_control': 'true', 'namespace': 'r1'}),
])
def test_installed_launch_files_resolve(pkg, name, args):
    """Every launch file the project installs loads, names executables that exist and
    parameter files that exist, and uses nothing this reader would ignore."""
    nodes = launch_xml.load(launch_xml.resolve(pkg, name), args)
    assert nodes
    for n in nodes:
        assert Path(n.executable_path()).exists()
        for f in n.params_files:
            assert Path(f).is_file()
    if args.get('namespace'):
        assert all(n.namespace == '/r1' for n in nodes)


def test_flight_graph_composition():
    names = lambda **a: sorted(n.label for n in launch_xml.load(  # noqa: E731
        launch_xml.resolve('tiltwing_control', 'flight.launch.xml'), a))
    control = ['dihedral_servo', 'mode_manager', 'wing_sync']
    assert names() == sorted(control + ['sim'])
    assert names(plant='hal') == sorted(control + ['actuator_output', 'left_wing_angle_sensor',
                                                   'right_wing_angle_sensor'])
    assert 'attitude_controller' in names(flight_control='true')
