"""flight_control:=true gives wing_sync the free-flight split-cycle settings and the mode manager
the harness's take-off ramp, and only then."""
from pathlib import Path

import yaml

from tiltwing_control.config import WING_SYNC, wing_sync_configs

ROOT = Path(__file__).resolve().parents[2]


def overlay():
    return yaml.safe_load((ROOT / 'config' / 'control_free_flight.yaml').read_text())


def test_overlay_sets_valid_wing_sync_parameters_only():
    doc = overlay()
    assert sorted(doc) == ['/**/mode_manager', '/**/wing_sync']
    params = doc['/**/wing_sync']['ros__parameters']
    specs = {s.name: s for s in WING_SYNC}
    names = set(specs)
    assert set(params) <= names
    for k, v in params.items():
        s = specs[k]
        assert (v in s.choices) if s.choices else (s.lo <= v <= s.hi), k
    base = yaml.safe_load((ROOT / 'config' / 'control.yaml').read_text())
    merged = {}
    for section in base.values():
        merged.update(section.get('ros__parameters', {}))
    merged.update(params)
    _, sync = wing_sync_configs({k: v for k, v in merged.items() if k in names})
    assert sync.roll_actuation == 'split_cycle'
    assert sync.split_cycle_phase_rad == params['sync.split_cycle_phase_rad']


def test_flight_launch_loads_it_with_flight_control_only():
    from ament_index_python.packages import get_package_share_directory
    import tiltwing_common.launch_xml as lx
    path = get_package_share_directory('tiltwing_control') + '/launch/flight.launch.xml'
    for flight_control, expected in (('true', True), ('false', False)):
        acts = lx.load(path, {'flight_control': flight_control})
        files = {a.name: [c for c in a.command('python') if c.endswith('.yaml')] for a in acts}
        for name in ('wing_sync', 'mode_manager'):
            assert any(f.endswith('control_free_flight.yaml') for f in files[name]) is expected, name
        others = [f for name, fs in files.items() if name not in ('wing_sync', 'mode_manager') for f in fs]
        assert not any(f.endswith('control_free_flight.yaml') for f in others)


def test_overlay_gives_the_mode_manager_a_valid_take_off_ramp():
    from tiltwing_control.config import MODE_MANAGER, mode_manager_configs
    params = overlay()['/**/mode_manager']['ros__parameters']
    names = {s.name for s in MODE_MANAGER}
    assert set(params) <= names
    _, modes = mode_manager_configs(params)
    assert modes.spin_up_s == params['modes.spin_up_s'] == 0.5
