"""The whole graph flies the mission from its launch file (mission.launch.xml quick:=true),
over real DDS, on the simulated plant (plant_mode rig: the body on the load cell).

The simulation runs at half real time (real_time_factor 0.5) on its own clock, every node
on use_sim_time: the graph's command paths then stay well inside the glide servo's latency
margin even on a loaded 2-core machine (bench/servo_latency.py; docs/mission.md). The
mission's result must not depend on the machine: two runs with the same seed give the same
phase outcomes and forces.
"""
import json
import math

import pytest

from rostest_util import wait_for

pytestmark = pytest.mark.ros

GRAPH = ['dihedral_servo', 'mission', 'mode_manager', 'sim', 'wing_sync']


def fly(ros_graph, out):
    procs = ros_graph.launch('tiltwing_control', 'mission.launch.xml', quick='true', out_dir=str(out),
                             real_time_factor='0.5', mcap=str(out / 'mission.mcap'))
    assert sorted(p.label for p in procs) == GRAPH
    client = next(p for p in procs if p.label == 'mission')
    wait_for(lambda: client.returncode is not None, 300.0, what='the mission to finish')
    assert client.returncode == 0, ros_graph.output('mission')
    codes = ros_graph.stop_processes()
    for label in GRAPH:
        assert codes[label] == 0, (label, codes[label], ros_graph.output(label))
    return {r['phase']: r for r in json.loads((out / 'summary.json').read_text())['phases']}, \
        json.loads((out / 'summary.json').read_text())['notes']


def test_mission_through_the_whole_graph(ros_graph_factory, tmp_path):
    runs = []
    for k in range(2):
        with ros_graph_factory() as g:
            runs.append(fly(g, tmp_path / f'run{k}'))
    (a, notes_a), (b, notes_b) = runs
    names = ['take-off', 'hover manoeuvres', 'directional flight', 'hover', 'glide', 'hover after glide', 'landing']
    assert list(a) == names
    for name, r in a.items():
        assert r['accepted'] and r['transition_s'] is not None, (name, r)
    # Take-off and hover: the PLL locks; the rig carries the weight the mixer asked for.
    for name in ('take-off', 'hover', 'hover after glide'):
        assert a[name]['pll_locked_after_s'] is not None, name
        assert a[name]['mean_force_body_n'][2] == pytest.approx(0.294, rel=0.25), name
    # Directional flight (approach B): the thrust turns forward.
    assert a['directional flight']['mean_force_body_n'][0] > 0.1
    # Glide in the 6 m/s stream: lift over drag, no flapping energy, dihedral reached.
    g = a['glide']
    assert g['glide_ratio'] is not None and g['glide_ratio'] > 0.5
    d = a['directional flight']
    # (the glide phase includes the 1 s spin-down from hover)
    assert g['energy_proxy_u2_s'] / g['duration_s'] < 0.3 * d['energy_proxy_u2_s'] / d['duration_s']
    dihedral = next(n for n in notes_a if n.startswith('glide: dihedral'))
    errs = [float(x) for x in dihedral.split('error ')[1].split(' deg')[0].split(' / ')]
    assert max(errs) < 2.0, dihedral
    # Landing: IDLE reached, motors stopped.
    assert a['landing']['mode'] == 'IDLE'
    # Same seed, same result: phase outcomes, and the forces each phase is about (lift; the
    # forward thrust of directional flight) to within the timing of the service calls.
    assert list(b) == names
    for name in names:
        assert b[name]['accepted'] == a[name]['accepted']
        if a[name]['mean_force_body_n'] is not None:
            assert b[name]['mean_force_body_n'][2] == pytest.approx(a[name]['mean_force_body_n'][2], abs=0.02), name
    assert b['directional flight']['mean_force_body_n'][0] == pytest.approx(
        a['directional flight']['mean_force_body_n'][0], abs=0.02)
    assert b['glide']['glide_ratio'] == pytest.approx(a['glide']['glide_ratio'], rel=0.05)
    for p in ('summary.md', 'timeseries.csv', 'mode_timeline.png', 'wings.png', 'commands.png', 'forces.png',
              'trajectory_attitude.png'):
        assert (tmp_path / 'run0' / p).stat().st_size > 500
    assert not math.isnan(a['take-off']['energy_proxy_u2_s'])
    # The MCAP recording opens with an independent ROS 2 decoder and holds the run.
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    seen, modes, t_ns = {}, set(), []
    with open(tmp_path / 'run0' / 'mission.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            seen[channel.topic] = schema.name
            t_ns.append(message.log_time)
            if channel.topic == '/flight_mode':
                modes.add(decoded.mode)
    assert seen['/wings/joint_states'] == 'sensor_msgs/msg/JointState'
    assert seen['/control/wrench_command'] == 'geometry_msgs/msg/WrenchStamped'
    assert {'/flight_mode', '/wing_sync/status', '/actuators/motor_command', '/actuators/tilt_command',
            '/sim/odom', '/glide/dihedral_command'} <= set(seen), sorted(seen)
    assert {0, 1, 2, 3} <= modes
    # stamped on the graph's (simulated) clock: the run's simulated span, not the wall's
    span_s = (max(t_ns) - min(t_ns)) * 1e-9
    assert 0.5 * sum(r['duration_s'] for r in a.values()) < span_s < 2.0 * sum(r['duration_s'] for r in a.values())
