"""docs/interfaces.md stays true to the graph contract and to the parameters the nodes declare."""
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / 'docs' / 'interfaces.md').read_text()
CONTRACT = ROOT.parent / 'shared' / 'INTERFACE.md'


@pytest.mark.skipif(not CONTRACT.exists(), reason='../shared/INTERFACE.md is not beside this clone')
def test_every_contract_name_is_documented():
    text = CONTRACT.read_text()
    names = set(re.findall(r'`(/[a-z_/]+)`', text))
    execs = set(re.findall(r'\| `tiltwing_\w+` \| `(\w+)` \|', text))
    assert names and execs
    missing = sorted(n for n in names | execs if f'`{n}`' not in DOC)
    assert not missing, f'docs/interfaces.md does not mention: {missing}'


def test_every_node_parameter_is_documented():
    from tiltwing_control import attitude_node, dihedral_servo_node, mode_manager_node, wing_sync_node
    from tiltwing_hal import actuator_output_node, wing_angle_sensor_node
    from tiltwing_sim.sim_node import FAULT_PARAMS, NODE_PARAMS, physical_param_specs
    specs = (NODE_PARAMS + FAULT_PARAMS + physical_param_specs() + wing_sync_node.all_params()
             + mode_manager_node.all_params() + dihedral_servo_node.all_params() + attitude_node.all_params()
             + wing_angle_sensor_node.PARAMS + actuator_output_node.PARAMS)
    missing = [s.name for s in specs if f'`{s.name}`' not in DOC]
    assert not missing, f'parameters missing from docs/interfaces.md: {missing}'


def test_message_definitions_match_the_doc():
    msgs = ROOT / 'src' / 'tiltwing_msgs'
    for rel in ('msg/FlightMode.msg', 'msg/WingSync.msg', 'srv/SetMode.srv'):
        for line in (msgs / rel).read_text().splitlines():
            line = line.split('#')[0].strip()
            if not line or line == '---':
                continue
            typ, rest = line.split(maxsplit=1)
            # Constants as `NAME=value`, fields as `type name`, exactly as declared.
            want = f'`{rest.replace(" ", "")}`' if '=' in rest else f'`{typ} {rest}`'
            assert want in DOC, f'{rel}: {want} is not in docs/interfaces.md'


def test_generated_parameter_tables_are_current():
    import importlib.util
    spec = importlib.util.spec_from_file_location('param_table', ROOT / 'tools' / 'param_table.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.render(DOC) == DOC, 'run: python tools/param_table.py docs/interfaces.md'
