"""Behaviour of the performance suite's code (bench/perf): attribution, statistics, records.

No timing is asserted: the analysis is fed synthetic records with known answers, and a
smoke run of the harness only has to complete and write the fields the table needs.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / 'bench'))

from perf import analysis as A  # noqa: E402
from perf.worker import parse_schedule  # noqa: E402

MS = 1_000_000


def test_summary_reports_percentiles_in_ms():
    s = A.summary_ms([k * MS for k in range(1, 101)])      # 1..100 ms
    assert s['n'] == 100
    assert s['p50_ms'] == pytest.approx(50.5)
    assert s['p99_ms'] == pytest.approx(99.01)
    assert s['max_ms'] == pytest.approx(100.0)
    assert np.isnan(A.summary_ms([])['p50_ms'])


def test_loss_counts_samples_never_received():
    assert A.loss([1, 2, 3, 4, 5], [5, 1, 3, 99]) == {'sent': 5, 'received': 3, 'lost': 2}


def _stream(n, period, first=10 * MS):
    return [first + k * period for k in range(n)]


def test_align_matches_a_subsequence_by_content():
    # 10 published commands with distinct data; the sink missed the first two (not yet
    # matched) and the sixth (overwritten while it was starved).
    tx = [(k, 1000 + k, 0.5 + 0.01 * k, 0.4 - 0.01 * k) for k in range(10)]
    got = [k for k in range(2, 10) if k != 5]
    rx = [(5000 + k, 0.5 + 0.01 * k, 0.4 - 0.01 * k) for k in got]
    arr = A.align(tx, rx)
    assert arr is not None
    for k in range(10):
        assert arr[k] == (5000 + k if k in got else -1)


def test_align_refuses_a_foreign_stream():
    tx = [(k, k, float(k), 0.0) for k in range(5)]
    assert A.align(tx, [(1, 7.5, 0.0)]) is None
    assert A.align(tx, []) is None


def test_event_driven_commands_give_the_per_sample_latency():
    # One command per sample, published 0.3 ms after the stamp, arriving 0.2 ms later.
    samples = _stream(50, 1 * MS)
    tx = [(s, s + 300_000, 0.1 + 1e-3 * i, 0.2) for i, s in enumerate(samples)]
    rx = [(s + 500_000, 0.1 + 1e-3 * i, 0.2) for i, s in enumerate(samples)]
    r = A.sample_latencies(samples, samples, tx, rx)
    assert r['aligned'] and r['unreflected'] == 0 and r['sink_missed'] == 0
    assert r['latency_ns'] == [500_000] * 50


def test_timer_commands_include_the_wait_for_the_tick():
    # Samples every 1 ms, a command every 4 ms carrying the newest sample: a sample waits
    # for the next tick, so its latency grows with its distance from the tick.
    samples = _stream(40, 1 * MS)
    ticks = [samples[0] + 4 * MS * j + 500_000 for j in range(10)]
    tx, rx = [], []
    for j, t in enumerate(ticks):
        newest = max(s for s in samples if s <= t)
        tx.append((newest, t, float(j), 0.0))
        rx.append((t + 100_000, float(j), 0.0))
    r = A.sample_latencies(samples, samples, tx, rx)
    lat = np.array(r['latency_ns'])
    # sample k is in the command of the first tick at or after it: 0.6, 1.6, 2.6, 3.6 ms late
    assert sorted(set(lat.tolist())) == [600_000, 1_600_000, 2_600_000, 3_600_000]
    assert r['unreflected'] == 3          # the last samples come after the last tick


def test_a_command_the_sink_missed_is_not_blamed_on_a_later_one():
    samples = _stream(5, 1 * MS)
    tx = [(s, s + 100_000, float(i), 0.0) for i, s in enumerate(samples)]
    rx = [(s + 200_000, float(i), 0.0) for i, s in enumerate(samples) if i != 2]
    r = A.sample_latencies(samples, samples, tx, rx)
    assert r['sink_missed'] == 1 and len(r['latency_ns']) == 4


def test_samples_the_node_never_received_are_not_in_the_latency():
    samples = _stream(5, 1 * MS)
    got = [s for i, s in enumerate(samples) if i != 3]
    tx = [(s, s + 100_000, float(i), 0.0) for i, s in enumerate(got)]
    rx = [(s + 200_000, float(i), 0.0) for i, s in enumerate(got)]
    r = A.sample_latencies(samples, got, tx, rx)
    assert len(r['latency_ns']) == 4 and r['latency_ns'] == [200_000] * 4


def test_stages_split_commands_published_inside_their_sample_callback():
    s = 100 * MS
    rx_trace = [(s, s + 200_000, s + 600_000)]
    tx = [(s, s + 500_000, 1.0, 2.0),          # inside the callback: split
          (s, s + 900_000, 1.0, 2.0)]          # a timer command afterwards: not split
    st = A.stages([s], rx_trace, tx, [s + 800_000, s + 1_000_000])
    assert st['sample_to_callback']['n'] == 1
    assert st['sample_to_callback']['p50_ms'] == pytest.approx(0.2)
    assert st['callback_to_publish']['p50_ms'] == pytest.approx(0.3)
    assert st['publish_to_sink']['p50_ms'] == pytest.approx(0.3)


def test_proc_stat_parsing_and_cpu_share():
    line = '4242 (a (b) c) S 1 4242 4242 0 -1 4194304 0 0 0 0 150 50 0 0 20 0 1 0 0 0 0'
    assert A.parse_stat(line) == (4242, 1, 4242, 200)
    with open('/proc/self/stat') as f:
        pid, _, pgrp, ticks = A.parse_stat(f.read())
    assert pid == os.getpid() and ticks >= 0
    assert A.group_ticks(pgrp) >= ticks
    assert A.cpu_percent(100, 150, 1.0, clk_tck=100) == pytest.approx(50.0)
    assert A.machine_busy_ticks() > 0


def test_schedule_syntax():
    assert parse_schedule('warmup@500:6,317:3,1000:0.5') == [('warmup', 500.0, 6.0), ('317', 317.0, 3.0),
                                                              ('1000', 1000.0, 0.5)]


def test_core_costs_prints_its_fields():
    r = subprocess.run([sys.executable, str(ROOT / 'bench' / 'perf' / 'core_costs.py'), '--quick', '--json'],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ('wing_sync_per_sample_us', 'wing_sync_per_sample_python_bool_us', 'mode_manager_per_tick_us'):
        assert d[key]['p50'] > 0 and d[key]['p99'] >= d[key]['p50']
    assert sorted(int(k) for k in d['mode_manager_per_tick_us_vs_newton_iterations']) == [1, 2, 4, 8]


def test_smoke_run_of_the_suite_writes_its_json(tmp_path):
    """floor and chain end to end with tiny windows: real processes, real nodes, real DDS."""
    out = tmp_path / 'perf.json'
    r = subprocess.run([sys.executable, str(ROOT / 'bench' / 'perf_suite.py'), '--smoke', '--only', 'floor,chain',
                        '--variants', 'default', '--out', str(out), '--raw-dir', str(tmp_path / 'raw')],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    d = json.loads(out.read_text())
    assert 'FLOOR' in d['table'] and 'CHAIN' in d['table']
    assert set(d['floor']['pingpong']) == {'js_sensor', 'js_reliable', 'fma_sensor', 'fma_reliable'}
    for v in d['floor']['pingpong'].values():
        assert v['rtt']['n'] + v['lost'] > 0
    assert {'317', '1000', '2000'} <= set(d['floor']['stream'])
    chain = d['chain']['default']
    assert chain['hover_request_ok'] and chain['motor_aligned']
    for rate in ('317', '1000'):
        seg = chain['segments'][rate]
        assert seg['wing_sync']['sent'] > 0
        assert seg['latency']['n'] > 0
        assert set(seg['cpu_pct']) >= {'wing_sync', 'mode_manager', 'machine'}
    # the node traces were written on shutdown and the commands came from the samples
    raw = tmp_path / 'raw'
    trace = json.loads((raw / 'default_wing_sync.json').read_text())
    assert trace['rx'] and trace['tx']
