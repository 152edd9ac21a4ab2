"""Pure analysis of the benchmark records (numpy, no ROS): statistics, loss, attribution.

All times are integer nanoseconds of one clock (CLOCK_REALTIME on this machine).
"""
from __future__ import annotations

from typing import Dict, List, Optional, Sequence

import numpy as np


def summary_ms(ns: Sequence[int]) -> Dict[str, float]:
    """n, p50, p99, max (and mean) of latencies given in ns, reported in ms."""
    a = np.asarray(ns, dtype=np.float64) * 1e-6
    if a.size == 0:
        return {'n': 0, 'p50_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan'),
                'mean_ms': float('nan')}
    p50, p99 = np.percentile(a, [50.0, 99.0])
    return {'n': int(a.size), 'p50_ms': float(p50), 'p99_ms': float(p99), 'max_ms': float(a.max()),
            'mean_ms': float(a.mean())}


def loss(sent: Sequence[int], received: Sequence[int]) -> Dict[str, int]:
    """Samples (identified by their unique stamps) that were sent but never received."""
    s = np.asarray(sent, dtype=np.int64)
    r = np.asarray(received, dtype=np.int64)
    got = np.isin(s, r)
    return {'sent': int(s.size), 'received': int(got.sum()), 'lost': int(s.size - got.sum())}


def align(tx: Sequence[Sequence[float]], rx: Sequence[Sequence[float]], max_skip: int = 2000) -> Optional[np.ndarray]:
    """Arrival time of each published command, matched by order and content.

    ``tx`` rows are (newest input stamp, publish time, data...) from the node's trace, ``rx``
    rows (arrival time, data...) from the sink. A topic delivers in order, but the sink may
    miss commands: those published before the writer matched it, and, on a reliable
    keep-last-10 topic, those the writer overwrote while the sink was starved of CPU. So
    the received sequence is a subsequence of the published one: each received command is
    matched to the next published one with the same data (exact copies of the same
    doubles), skipping at most ``max_skip``. Returns len(tx) arrival times (-1 where the
    sink has no copy), or None when a received command has no match (not the same stream).
    """
    if len(rx) == 0 or len(tx) == 0:
        return None
    txd = [tuple(row[2:]) for row in tx]
    out = np.full(len(tx), -1, dtype=np.int64)
    i = 0
    for row in rx:
        key = tuple(row[1:])
        stop = min(len(txd), i + max_skip + 1)
        while i < stop and txd[i] != key:
            i += 1
        if i >= stop:
            return None
        out[i] = int(row[0])
        i += 1
    return out


def first_reflecting(samples: Sequence[int], newest: Sequence[int]) -> np.ndarray:
    """Per sample stamp, the index of the first command computed with it (or a later one).

    ``newest[k]`` is the stamp of the newest input the node had when it computed command k
    (non-decreasing up to resets, so its running maximum is used). -1: no command yet.
    """
    s = np.asarray(samples, dtype=np.int64)
    nw = np.maximum.accumulate(np.asarray(newest, dtype=np.int64)) if len(newest) else np.zeros(0, np.int64)
    idx = np.searchsorted(nw, s, side='left')
    idx[idx >= nw.size] = -1
    return idx


def sample_latencies(samples: Sequence[int], received_by_node: Sequence[int], tx, rx) -> Dict:
    """Chain latency per sample the node received: arrival of the first command computed
    with it minus its stamp. Samples whose command the sink missed are counted apart
    (``sink_missed``), not attributed to a later command."""
    s = np.asarray(samples, dtype=np.int64)
    r = np.asarray(received_by_node, dtype=np.int64)
    s_got = s[np.isin(s, r)]
    arr = align(tx, rx)
    if arr is None:
        return {'aligned': False, 'latency_ns': [], 'unreflected': 0, 'sink_missed': 0}
    k = first_reflecting(s_got, [row[0] for row in tx])
    has = k >= 0
    a = np.full(s_got.size, -1, dtype=np.int64)
    a[has] = arr[k[has]]
    ok = a >= 0
    return {'aligned': True, 'latency_ns': (a[ok] - s_got[ok]).tolist(), 'unreflected': int((~has).sum()),
            'sink_missed': int((has & ~ok).sum())}


def stages(samples: Sequence[int], rx_trace, tx, arrival) -> Dict[str, Dict[str, float]]:
    """Split the chain of event-driven commands: stamp -> node callback -> publish -> sink.

    Only commands published inside the callback of the sample they carry (publish time
    between that callback's entry and exit) are split; their count is reported as n.
    """
    cb = {int(row[0]): (int(row[1]), int(row[2])) for row in rx_trace}
    wanted = set(int(x) for x in samples)
    hop1, work, hop2 = [], [], []
    for row, a in zip(tx, arrival):
        st, pub = int(row[0]), int(row[1])
        if a < 0 or st not in wanted or st not in cb:
            continue
        t_in, t_out = cb[st]
        if t_in <= pub <= t_out:
            hop1.append(t_in - st)
            work.append(pub - t_in)
            hop2.append(int(a) - pub)
    return {'sample_to_callback': summary_ms(hop1), 'callback_to_publish': summary_ms(work),
            'publish_to_sink': summary_ms(hop2)}


def callback_cost(rx_trace) -> Dict[str, float]:
    return summary_ms([int(r[2]) - int(r[1]) for r in rx_trace])


def in_window(stamps: Sequence[int], t0: int, t1: int) -> List[int]:
    return [int(x) for x in stamps if t0 <= x < t1]


# --------------------------------------------------------------------------- CPU
CLK_TCK = 100


def parse_stat(text: str):
    """(pid, ppid, pgrp, utime + stime in ticks) from one /proc/<pid>/stat line."""
    head, rest = text.rsplit(')', 1)
    pid = int(head.split('(', 1)[0])
    f = rest.split()
    # fields after the command: state ppid pgrp session ... utime(14) stime(15) in stat(5) numbering
    return pid, int(f[1]), int(f[2]), int(f[11]) + int(f[12])


def group_ticks(pgrp: int, proc: str = '/proc') -> int:
    """CPU ticks (user + system) of every live process in a process group."""
    import os
    total = 0
    for name in os.listdir(proc):
        if not name.isdigit():
            continue
        try:
            with open(f'{proc}/{name}/stat') as f:
                _, _, g, ticks = parse_stat(f.read())
        except (OSError, ValueError, IndexError):
            continue
        if g == pgrp:
            total += ticks
    return total


def machine_busy_ticks(path: str = '/proc/stat') -> int:
    """CPU ticks all cores spent busy (not idle, not waiting for I/O) since boot."""
    with open(path) as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return sum(v) - v[3] - (v[4] if len(v) > 4 else 0)


def cpu_percent(ticks0: int, ticks1: int, wall_s: float, clk_tck: int = CLK_TCK) -> float:
    """Share of one core used between two tick readings, %."""
    return 100.0 * (ticks1 - ticks0) / clk_tck / wall_s
