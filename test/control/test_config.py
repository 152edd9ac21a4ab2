"""config/control.yaml against the parameter tables the nodes declare from."""
import dataclasses
from pathlib import Path

import pytest
import yaml

from tiltwing_control import config as C

ROOT = Path(__file__).resolve().parents[2]
YAML = ROOT / 'config' / 'control.yaml'
TABLES = {'wing_sync': (C.WING_SYNC, C.WING_SYNC_CLASSES),
          'mode_manager': (C.MODE_MANAGER, C._MIXER_CLASSES),
          'dihedral_servo': (C.DIHEDRAL_SERVO, C.DIHEDRAL_CLASSES)}
NESTED = {'geometry', 'unit', 'glide'}


@pytest.fixture(scope='module')
def params():
    doc = yaml.safe_load(YAML.read_text())
    return {k.split('/')[-1]: v['ros__parameters'] for k, v in doc.items()}


def test_every_core_field_has_a_parameter():
    for node, (table, classes) in TABLES.items():
        have = {(s.target, s.field) for s in table}
        for target, cls in classes.items():
            for f in dataclasses.fields(cls):
                if f.name in NESTED and target == 'mixer':
                    continue
                assert (target, f.name) in have, f'{node}: {target}.{f.name} has no parameter'


def test_yaml_has_every_table_parameter_in_range(params):
    for node, (table, _) in TABLES.items():
        p = params[node]
        for s in table:
            assert s.name in p, f'{node}: {s.name} missing from {YAML.name}'
            v = p[s.name]
            vals = v if isinstance(v, list) else [v]
            for x in vals:
                if s.choices:
                    assert x in s.choices, (s.name, x)
                elif s.lo is not None and not isinstance(x, bool):
                    assert s.lo <= x <= s.hi, (s.name, x, s.lo, s.hi)


def test_yaml_builds_valid_core_configs(params):
    C.wing_sync_configs(params['wing_sync'])
    C.mode_manager_configs(params['mode_manager'])
    C.dihedral_servo_config(params['dihedral_servo'])


def test_cross_field_rules_are_refused_with_the_parameter_named():
    with pytest.raises(ValueError, match='loop_bandwidth_hz'):
        C.wing_sync_configs({'sync.loop_bandwidth_hz': 20.0})
    with pytest.raises(ValueError, match='hover_priorities'):
        C.mode_manager_configs({'mixer.hover_priorities': [1.0, 2.0]})
    with pytest.raises(ValueError, match='settle_band_rad'):
        C.dihedral_servo_config({'servo.settle_band_rad': 0.5})


def test_optional_gains_default_to_the_design():
    _, sync = C.wing_sync_configs({})
    assert sync.kp_per_rad is None
    _, sync = C.wing_sync_configs({'sync.kp_per_rad': 0.3})
    assert sync.gains()[0] == 0.3


def test_every_parameter_is_documented():
    doc = (ROOT / 'docs' / 'control.md').read_text()
    missing = [s.name for table, _ in TABLES.values() for s in table if f'`{s.name}`' not in doc]
    assert not missing, f'parameters missing from docs/control.md: {missing}'


def test_node_parameters_are_in_the_yaml_and_documented(params):
    from tiltwing_control import dihedral_servo_node, mode_manager_node, wing_sync_node
    doc = (ROOT / 'docs' / 'control.md').read_text()
    for node, mod in (('wing_sync', wing_sync_node), ('mode_manager', mode_manager_node),
                      ('dihedral_servo', dihedral_servo_node)):
        for s in mod.NODE_PARAMS:
            assert s.name in params[node], f'{node}: {s.name} missing from {YAML.name}'
            assert s.check(params[node][s.name]) is None
            assert f'`{s.name}`' in doc
