"""bench/soak.py: its bookkeeping, and a smoke run of the whole graph (12 simulated seconds)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / 'bench'))

import soak  # noqa: E402


def test_refusals_are_classified_only_by_the_documented_reasons():
    from tiltwing_control.modes import GLIDE, HOVER, DIRECTIONAL, IDLE, ModeInputs, ModeMachine
    m = ModeMachine()
    # the core's own answers: every refusal of a valid mode constant has a documented reason
    ok, r1 = m.request(DIRECTIONAL, 0.1)
    assert not ok and soak.classify(r1) == 'transition not allowed from here'
    ok, r2 = m.request(HOVER, 0.2, ModeInputs(feedback_ok=False))
    assert not ok and soak.classify(r2) == 'guard not met'
    assert m.request(HOVER, 0.3)[0]
    ok, r3 = m.request(GLIDE, 0.4)
    assert not ok and soak.classify(r3) == 'transition not allowed from here'
    assert m.request(IDLE, 0.5)[0]
    # anything else is not one
    ok, r4 = m.request(9, 0.6)
    assert not ok and soak.classify(r4) is None
    assert soak.classify('refused: time went backwards') is None


def test_rejection_lines_are_counted_from_the_nodes_log_format():
    from tiltwing_control.ros_util import Rejections

    class Log:
        lines = []

        def warning(self, s):
            self.lines.append(f'[WARN] [1.0] [mode_manager]: {s}')

    class FakeNode:
        log = Log()

        def get_logger(self):
            return self.log
    rej = Rejections(FakeNode(), period_s=0.0)
    from tiltwing_common.checks import InputError
    for _ in range(3):
        rej('control/wrench_command', InputError("field 'wrench.torque.x' = nan", 'wrench.torque.x'))
    counts = soak.logged_rejections('\n'.join(Log.lines) + '\n[INFO] [2.0] [mode_manager]: flight mode HOVER')
    assert counts == {('control/wrench_command', 'rejected'): 3}


def test_degraded_episodes_from_the_diagnostics_changes():
    levels = [(1.0, ''), (2.0, 'wing_sync/status stale'), (2.5, ''), (4.0, 'wing_sync/status stale')]
    assert soak.degraded_episodes(levels, 4.25) == {'wing_sync/status stale': [0.5, 0.25]}


@pytest.mark.ros
def test_smoke_run_prints_a_summary_and_loses_no_valid_command(tmp_path):
    out = tmp_path / 'soak.json'
    r = subprocess.run([sys.executable, str(ROOT / 'bench' / 'soak.py'), '--smoke', '--seed', '3',
                        '--json', str(out)], capture_output=True, text=True, timeout=300)
    assert '=== soak summary ===' in r.stdout, r.stdout[-3000:] + r.stderr[-3000:]
    R = json.loads(out.read_text())
    assert r.returncode == 0, (R['problems'], r.stdout[-3000:])
    assert R['simulated_s'] >= R['requested_sim_s'] - 0.1
    assert R['sent']['wrench_command'] > 100 and R['set_mode']['requests'] >= 1
    # every valid wrench command sent was counted by the mode manager, none refused anywhere
    assert R['wrench_lost'] == 0 and R['wrench_accepted_by_mode_manager'] == R['sent']['wrench_command']
    assert R['rejections']['mode_manager (diagnostics)'] == 0 and R['rejections']['sim (diagnostics)'] == 0
    assert R['rejections']['logged'] == {}
    assert R['set_mode']['unanswered'] == 0
    assert 'UNDOCUMENTED' not in R['set_mode']['refused_by_kind']
    assert sum(R['set_mode']['refused_by_kind'].values()) == R['set_mode']['refused']
    assert R['latency_ms']['n'] > 0 and R['latency_ms']['max'] >= R['latency_ms']['median'] > 0
    assert set(R['rss_kib']) == {'sim', 'wing_sync', 'mode_manager', 'dihedral_servo'}
    assert all(v['start'] > 0 and v['end'] > 0 for v in R['rss_kib'].values())
    assert all(R['alive_at_end'].values())
