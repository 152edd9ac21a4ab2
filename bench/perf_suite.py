#!/usr/bin/env python3
"""Performance suite: the middleware floor, the control chain's latency, CPU, startup, the sim.

    source scripts/setup.sh && python bench/perf_suite.py [--quick] [--only floor,core,chain,graph,sim]

One command runs every benchmark in a private loopback-only ROS domain, prints one table
and writes the figures to out/bench/perf.json (docs/performance.md says what each one
measures and how). Figures only: nothing here is asserted.

* floor  bare rclpy between two processes: ping-pong round trip for JointState and
         Float64MultiArray with sensor-data and reliable QoS; a one-hop JointState stream
         at 317 Hz and 1 kHz (one-way latency); the one-subscriber rate limit.
* chain  wing_sync and mode_manager (their launch actions from flight.launch.xml, plant
         hal = wall clock, the HAL replaced by a synthetic wing-angle source) in HOVER,
         PLL locked: wings/joint_states stamp -> actuators/motor_command at the sink, per
         sample, at 317 Hz, 1 kHz and above; control/wrench_command -> actuators/tilt_command.
* core   the control cores' cost per call without ROS (bench/perf/core_costs.py).
* graph  flight.launch.xml with the simulated plant at real time: time to the first
         actuator command, to HOVER and to PLL lock; CPU per node in steady hover.
* sim    bench_sim_core.py (pure core RTF, cost vs elements and step) and bench_sim_node.py.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from perf import analysis as A  # noqa: E402

WORKER = os.path.join(HERE, 'perf', 'worker.py')
TRACED = os.path.join(HERE, 'perf', 'traced_node.py')
CLK_TCK = os.sysconf('SC_CLK_TCK')
NICE = [0]     # --nice: niceness of every process the suite starts
FIFO = [0]     # --fifo: SCHED_FIFO priority of every process the suite starts (0: normal scheduling)


def cmd(argv, realtime: bool = True):
    """argv, under `nice -n N` (--nice) or `chrt -f P` (--fifo: real-time priority, as a flight
    computer would run its sensor-to-actuator chain) when asked; `realtime` False keeps a
    process out of --fifo (the mode manager: not on the sample -> motor command path)."""
    argv = list(argv)
    if FIFO[0] and realtime:
        argv = ['chrt', '-f', str(FIFO[0])] + argv
    if NICE[0]:
        argv = ['nice', '-n', str(NICE[0])] + argv
    return argv


def loadavg() -> str:
    with open('/proc/loadavg') as f:
        return ' '.join(f.read().split()[:3])


def load_json(path):
    with open(path) as f:
        return json.load(f)


def wait_ready(proc, timeout_s=20.0):
    """Until a worker printed 'ready' to its log (subscriptions created)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if 'ready' in proc.output():
            return True
        if proc.returncode is not None:
            raise RuntimeError(f'{proc.label} exited early:\n{proc.output()}')
        time.sleep(0.05)
    raise RuntimeError(f'{proc.label} not ready after {timeout_s} s:\n{proc.output()}')


def wait_exit(proc, timeout_s):
    deadline = time.monotonic() + timeout_s
    while proc.returncode is None and time.monotonic() < deadline:
        time.sleep(0.05)
    if proc.returncode is None:
        raise RuntimeError(f'{proc.label} still running after {timeout_s} s')
    if proc.returncode != 0:
        raise RuntimeError(f'{proc.label} failed ({proc.returncode}):\n{proc.output()}')


class CpuSampler:
    """CPU ticks of each process group (a started process and its children) every period."""

    def __init__(self, procs, period_s=0.25):
        self.procs = procs
        self.period_s = period_s
        self.samples = []        # (time_ns, {label: ticks})
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        while True:
            ticks = {p.label: A.group_ticks(p.proc.pid) for p in self.procs}
            ticks['machine'] = A.machine_busy_ticks()   # every process on the machine, ours and others'
            self.samples.append((time.time_ns(), ticks))
            if self._stop.wait(self.period_s):
                return

    def __enter__(self):
        self._th.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._th.join()
        return False

    def between(self, t0_ns, t1_ns):
        """{label: % of one core} between the readings that bracket [t0, t1]."""
        before = [s for s in self.samples if s[0] <= t0_ns]
        after = [s for s in self.samples if s[0] >= t1_ns]
        first = before[-1] if before else (self.samples[0] if self.samples else None)
        last = after[0] if after else (self.samples[-1] if self.samples else None)
        if first is None or last is None or last[0] <= first[0]:
            return {}
        (ta, a), (tb, b) = first, last
        wall = (tb - ta) * 1e-9
        return {k: A.cpu_percent(a[k], b[k], wall, CLK_TCK) for k in a if k in b}


def set_mode(env, mode=1, timeout_s=15.0):
    """Request a mode as a user does (tiltwing_common.cli call); retry while it is refused.

    Returns (time_ns of the accepting answer, attempts, last output)."""
    deadline = time.monotonic() + timeout_s
    attempts, out = 0, ''
    while time.monotonic() < deadline:
        attempts += 1
        r = subprocess.run([sys.executable, '-m', 'tiltwing_common.cli', 'call', 'mode_manager/set_mode',
                            'tiltwing_msgs/srv/SetMode', f'{{mode: {mode}}}'],
                           env=env, capture_output=True, text=True, timeout=30)
        out = r.stdout + r.stderr
        if 'accepted: true' in out:
            return time.time_ns(), attempts, out
        time.sleep(0.3)
    return None, attempts, out


# ============================================================================ floor
def bench_floor(a, group_factory, tmp):
    res = {}
    pong_out, ping_out = os.path.join(tmp, 'pong.json'), os.path.join(tmp, 'ping.json')
    with group_factory('floor_pp') as g:
        pong = g.start('pong', cmd([sys.executable, WORKER, 'pong', '--out', pong_out]))
        wait_ready(pong)
        ping = g.start('ping', cmd([sys.executable, WORKER, 'ping', '--count', str(a.pings), '--out', ping_out]))
        wait_exit(ping, 120)
    pp, ow = load_json(ping_out), load_json(pong_out)['one_way_ns']
    res['pingpong'] = {k: {'rtt': A.summary_ms(v['rtt_ns']), 'lost': v['lost'],
                           'one_way': A.summary_ms(ow[k][-len(v['rtt_ns']):] if v['rtt_ns'] else [])}
                       for k, v in pp.items()}

    sink_out, src_out = os.path.join(tmp, 'floor_sink.json'), os.path.join(tmp, 'floor_src.json')
    w = a.window_s
    rates = [317, 1000] + a.flood_rates
    sched = ','.join([f'warmup@500:0.5', f'317:{w}', f'1000:{w}'] + [f'{r}:{a.flood_s}' for r in a.flood_rates])
    with group_factory('floor_stream') as g:
        sink = g.start('sink', cmd([sys.executable, WORKER, 'sink', 'bench/stream=js', '--out', sink_out]))
        wait_ready(sink)
        src = g.start('source', cmd([sys.executable, WORKER, 'source', '--topic', 'bench/stream', '--schedule', sched,
                                 '--pause-s', '0.3', '--out', src_out]))
        with CpuSampler([sink, src]) as cpu:
            wait_exit(src, 120)
        time.sleep(0.3)
    recs = load_json(sink_out)['topics']['bench/stream']
    by_stamp = {r[1]: r[0] for r in recs}
    stream = {}
    for seg in load_json(src_out)['segments'][1:]:
        st = seg['stamps_ns']
        lat = [by_stamp[s] - s for s in st if s in by_stamp]
        stream[seg['label']] = {'offered_hz': seg['rate_hz'], 'achieved_hz': seg['achieved_hz'],
                                **A.loss(st, list(by_stamp)), 'one_way': A.summary_ms(lat),
                                'cpu_pct': cpu.between(st[0], st[-1]) if st else {}}
    res['stream'] = stream
    ok = [v['achieved_hz'] for k, v in stream.items() if v['lost'] == 0]
    res['rate_limit_hz'] = max(ok) if ok else 0.0
    res['rates'] = rates
    return res


# ============================================================================ chain
def control_actions(launch_xml):
    """wing_sync and mode_manager as flight.launch.xml starts them on a wall-clock plant (hal)."""
    acts = launch_xml.load(launch_xml.resolve('tiltwing_control', 'flight.launch.xml'), {'plant': 'hal'})
    return {act.label: act for act in acts if act.label in ('wing_sync', 'mode_manager')}


def bench_chain(a, group_factory, tmp, label, extra, profile=False):
    from tiltwing_common import launch_xml
    acts = control_actions(launch_xml)
    paths = {k: os.path.join(tmp, f'{label}_{k}.json') for k in ('sink', 'source', 'wing_sync', 'mode_manager')}
    w = a.window_s
    segs = [f'warmup@500:{a.warmup_s}', f'317:{w}', f'1000:{w}'] + [f'{r}:{a.flood_s * 2}' for r in a.chain_rates]
    with group_factory(f'chain_{label}') as g:
        sink = g.start('sink', cmd([sys.executable, WORKER, 'sink', 'actuators/motor_command=cmd',
                                'actuators/tilt_command=cmd', 'wing_sync/status=sync', 'flight_mode=mode',
                                '--out', paths['sink']]))
        wait_ready(sink)
        nodes = []
        for name in ('wing_sync', 'mode_manager'):
            act = acts[name]
            opts = ['--trace', paths[name]] + extra.get(name, [])
            if profile:
                opts += ['--profile', os.path.join(tmp, f'{label}_{name}.prof')]
            nodes.append(g.start(name, cmd([sys.executable, TRACED, name] + opts + act.args + act.ros_args(),
                                           realtime=name != 'mode_manager')))
        time.sleep(0.5)
        with CpuSampler(nodes + [sink]) as cpu:
            src = g.start('source', cmd([sys.executable, WORKER, 'source', '--schedule', ','.join(segs), '--wait-subs', '2',
                                     '--wrench-hz', '100', '--out', paths['source']]))
            t_req, attempts, out = set_mode(g.env)
            wait_exit(src, 300)
        time.sleep(0.3)
    src, sink = load_json(paths['source']), load_json(paths['sink'])['topics']
    ws, mm = load_json(paths['wing_sync']), load_json(paths['mode_manager'])
    res = {'hover_request_ok': t_req is not None, 'set_mode_attempts': attempts, 'segments': {}}
    rx_stamps = [r[0] for r in ws['rx']]
    mm_js = [r[0] for r in mm['js']]
    arr = A.align(ws['tx'], sink['actuators/motor_command'])
    res['motor_aligned'] = arr is not None
    status = sink.get('wing_sync/status', [])
    modes = sink.get('flight_mode', [])
    for seg in src['segments'][1:]:
        st = seg['stamps_ns']
        t0, t1 = st[0], st[-1]
        lat = A.sample_latencies(st, rx_stamps, ws['tx'], sink['actuators/motor_command'])
        locked = [s[1] for s in status if t0 <= s[0] <= t1]
        hover = [m for m in modes if m[0] <= t1]
        row = {'offered_hz': seg['rate_hz'], 'achieved_hz': seg['achieved_hz'],
               'wing_sync': A.loss(st, rx_stamps), 'mode_manager': A.loss(st, mm_js),
               'latency': A.summary_ms(lat['latency_ns']), 'aligned': lat['aligned'],
               'locked_fraction': (sum(locked) / len(locked)) if locked else 0.0,
               'mode': hover[-1][1] if hover else None,
               'cpu_pct': cpu.between(t0, t1),
               'callback': A.callback_cost([r for r in ws['rx'] if t0 <= r[0] <= t1])}
        if arr is not None:
            row['stages'] = A.stages(st, ws['rx'], ws['tx'], arr)
        res['segments'][seg['label']] = row
    # control/wrench_command -> actuators/tilt_command (mode_manager's mixer), over all segments
    tilt = A.sample_latencies(src['wrench_stamps_ns'][50:], [r[0] for r in mm['rx']], mm['tx'],
                              sink['actuators/tilt_command'])
    res['wrench_to_tilt'] = {'latency': A.summary_ms(tilt['latency_ns']), 'aligned': tilt['aligned']}
    return res


# ============================================================================ graph
def bench_graph(a, group_factory, tmp):
    from tiltwing_common import launch_xml
    acts = launch_xml.load(launch_xml.resolve('tiltwing_control', 'flight.launch.xml'), {'plant': 'sim'})
    sink_out = os.path.join(tmp, 'graph_sink.json')
    res = {}
    with group_factory('graph') as g:
        sink = g.start('sink', cmd([sys.executable, WORKER, 'sink', 'actuators/motor_command=cmd',
                                'actuators/tilt_command=cmd', 'wing_sync/status=sync', 'flight_mode=mode',
                                '--out', sink_out]))
        wait_ready(sink)
        t_launch = time.time_ns()
        nodes = [g.start(act.label, cmd(act.command(sys.executable))) for act in acts]
        with CpuSampler(nodes) as cpu:
            t_req, attempts, _ = set_mode(g.env)
            # steady hover: wait for the lock, then the CPU window
            time.sleep(max(0.0, a.graph_settle_s))
            t_w0 = time.time_ns()
            time.sleep(a.graph_window_s)
            t_w1 = time.time_ns()
        res['cpu_pct'] = cpu.between(t_w0, t_w1)
        res['cpu_window_s'] = (t_w1 - t_w0) * 1e-9
        for p in nodes:
            if p.returncode is not None:
                res.setdefault('exited', {})[p.label] = p.returncode
    sink = load_json(sink_out)['topics']

    def first(topic, pred=lambda r: True):
        for r in sink.get(topic, []):
            if pred(r):
                return (r[0] - t_launch) * 1e-9
        return None
    res['first_motor_command_s'] = first('actuators/motor_command')
    res['first_tilt_command_s'] = first('actuators/tilt_command')
    res['hover_accepted_s'] = (t_req - t_launch) * 1e-9 if t_req else None
    res['set_mode_attempts'] = attempts
    res['hover_reached_s'] = first('flight_mode', lambda r: r[1] == 1 and r[2] == 1)
    res['first_locked_s'] = first('wing_sync/status', lambda r: r[1])
    if res['first_locked_s'] is not None and res['hover_accepted_s'] is not None:
        res['lock_after_request_s'] = res['first_locked_s'] - res['hover_accepted_s']
    st = [r for r in sink.get('wing_sync/status', []) if t_w0 <= r[0] <= t_w1]
    res['locked_fraction_in_window'] = (sum(r[1] for r in st) / len(st)) if st else 0.0
    return res


# ============================================================================ sim
def bench_sim(a):
    res = {}
    core = subprocess.run(cmd([sys.executable, os.path.join(HERE, 'bench_sim_core.py')] + (['--quick'] if a.quick else [])),
                          capture_output=True, text=True, timeout=900)
    res['core_text'] = core.stdout
    m = re.search(r'default dt and n:\s+([\d.]+) us/step\s+real-time factor\s+([\d.]+)x', core.stdout)
    if m:
        res['core_us_per_step'], res['core_rtf'] = float(m.group(1)), float(m.group(2))
    node = subprocess.run(cmd([sys.executable, os.path.join(HERE, 'bench_sim_node.py'), '--seconds', str(a.sim_node_s)]),
                          capture_output=True, text=True, timeout=300)
    res['node_text'] = node.stdout
    m = re.search(r'real-time factor\s+([\d.]+)x', node.stdout)
    if m:
        res['node_rtf'] = float(m.group(1))
    return res


# ============================================================================ report
def fmt(x, spec='.3f'):
    return '—' if x is None or x != x else format(x, spec)


def report(R):
    lines = [f"machine: {R['cores']} cores, load average before {R['load_before']}, after {R['load_after']}; "
             f"benchmark processes at niceness {R['nice']}"
             + (f", SCHED_FIFO priority {R['fifo']}" if R.get('fifo') else ''),
             f"mode: {'quick' if R['quick'] else 'full'}; wall time of the suite {R['suite_s']:.0f} s", '']
    if 'floor' in R:
        F = R['floor']
        lines.append('FLOOR: bare rclpy, two processes (ms)')
        lines.append(f"  {'ping-pong':26s} {'rtt p50':>8s} {'rtt p99':>8s} {'rtt max':>8s} {'1-way p50':>9s} {'1-way p99':>9s} {'lost':>5s}")
        for k, v in F['pingpong'].items():
            r, o = v['rtt'], v['one_way']
            lines.append(f"  {k:26s} {fmt(r['p50_ms']):>8s} {fmt(r['p99_ms']):>8s} {fmt(r['max_ms']):>8s} "
                         f"{fmt(o['p50_ms']):>9s} {fmt(o['p99_ms']):>9s} {v['lost']:5d}")
        lines.append(f"  {'one-hop JointState stream':26s} {'offered':>8s} {'achieved':>8s} {'lost':>8s} {'p50':>9s} {'p99':>9s} "
                     f"{'max':>7s} {'sink%':>6s} {'machine%':>8s}")
        for k, v in F['stream'].items():
            o, c = v['one_way'], v.get('cpu_pct', {})
            lines.append(f"  {k + ' Hz':26s} {v['offered_hz']:8.0f} {v['achieved_hz']:8.0f} {v['lost']:8d} "
                         f"{fmt(o['p50_ms']):>9s} {fmt(o['p99_ms']):>9s} {fmt(o['max_ms']):>7s} "
                         f"{fmt(c.get('sink'), '.0f'):>6s} {fmt(c.get('machine'), '.0f'):>8s}")
        lines.append(f"  one-subscriber rate limit (highest achieved rate with no loss): {F['rate_limit_hz']:.0f} msg/s")
        lines.append('')
    if 'core' in R:
        ws, mm = R['core']['wing_sync_per_sample_us'], R['core']['mode_manager_per_tick_us']
        lines.append('CORES without ROS (us per call, p50/p99; load average %.2f)' % R['core']['load_average'])
        lines.append(f"  wing_sync per sample (2 estimator updates + synchroniser): {ws['p50']:.0f}/{ws['p99']:.0f}"
                     f"  = {ws['p50'] * 0.1:.0f} % of a core at 1 kHz")
        wb = R['core'].get('wing_sync_per_sample_python_bool_us')
        if wb:
            lines.append(f"    with the estimator's accept flag a Python bool (proposal):  {wb['p50']:.0f}/{wb['p99']:.0f}"
                         f"  = {wb['p50'] * 0.1:.0f} % of a core at 1 kHz")
        lines.append(f"  mode_manager per tick (mode machine + HOVER allocation):    {mm['p50']:.0f}/{mm['p99']:.0f}"
                     f"  = {mm['p50'] * 0.01:.0f} % of a core at 100 Hz")
        it = R['core'].get('mode_manager_per_tick_us_vs_newton_iterations', {})
        if it:
            lines.append('    p50 vs mixer.newton_iterations: ' + ', '.join(f'{k}: {v:.0f}' for k, v in it.items()))
        lines.append('')
    floor_p99 = {k: R['floor']['stream'][k]['one_way']['p99_ms'] for k in ('317', '1000')} if 'floor' in R else {}
    for label, C in R.get('chain', {}).items():
        lines.append(f'CHAIN [{label}]: wings/joint_states stamp -> actuators/motor_command at the sink (ms)')
        lines.append(f"  {'rate':>6s} {'achieved':>8s} {'lost ws':>7s} {'lost mm':>7s} {'p50':>6s} {'p99':>6s} {'max':>6s} "
                     f"{'p99/floor':>9s} {'locked':>6s} {'cpu ws%':>7s} {'cpu mm%':>7s} {'cb p50':>6s} {'machine%':>8s}")
        for k, v in C['segments'].items():
            L, cpu = v['latency'], v['cpu_pct']
            fl = floor_p99.get(k)
            ratio = L['p99_ms'] / fl if fl else None
            lines.append(f"  {k:>6s} {v['achieved_hz']:8.0f} {v['wing_sync']['lost']:7d} {v['mode_manager']['lost']:7d} "
                         f"{fmt(L['p50_ms']):>6s} {fmt(L['p99_ms']):>6s} {fmt(L['max_ms']):>6s} {fmt(ratio, '.2f'):>9s} "
                         f"{v['locked_fraction']:6.2f} {fmt(cpu.get('wing_sync'), '.0f'):>7s} "
                         f"{fmt(cpu.get('mode_manager'), '.0f'):>7s} {fmt(v['callback']['p50_ms']):>6s} "
                         f"{fmt(cpu.get('machine'), '.0f'):>8s}")
        for k in ('1000',):
            s = C['segments'].get(k, {}).get('stages')
            if s and s['sample_to_callback']['n']:
                lines.append(f"  stages at {k} Hz (p50/p99 ms, event-driven commands, n={s['sample_to_callback']['n']}): "
                             + ', '.join(f"{n} {fmt(v['p50_ms'])}/{fmt(v['p99_ms'])}" for n, v in s.items()))
        wt = C['wrench_to_tilt']['latency']
        lines.append(f"  control/wrench_command (100 Hz) -> actuators/tilt_command: p50 {fmt(wt['p50_ms'])} "
                     f"p99 {fmt(wt['p99_ms'])} max {fmt(wt['max_ms'])} ms (n={wt['n']})")
        ok = [float(k) for k, v in C['segments'].items() if v['wing_sync']['lost'] == 0 and v['mode_manager']['lost'] == 0]
        lines.append(f"  highest sensor rate without loss (wing_sync and mode_manager): {max(ok) if ok else 0:.0f} Hz")
        lines.append('')
    if 'graph' in R:
        G = R['graph']
        lines.append('GRAPH: flight.launch.xml plant:=sim, real time, HOVER requested with tiltwing_common.cli')
        lines.append(f"  first motor command {fmt(G['first_motor_command_s'], '.2f')} s, first tilt command "
                     f"{fmt(G['first_tilt_command_s'], '.2f')} s, HOVER accepted {fmt(G['hover_accepted_s'], '.2f')} s "
                     f"({G['set_mode_attempts']} call(s)), HOVER reached {fmt(G['hover_reached_s'], '.2f')} s, "
                     f"PLL locked {fmt(G['first_locked_s'], '.2f')} s after launch "
                     f"({fmt(G.get('lock_after_request_s'), '.2f')} s after the request)")
        ours = {k: v for k, v in G['cpu_pct'].items() if k != 'machine'}
        tot = sum(ours.values())
        lines.append(f"  CPU in steady hover over {G['cpu_window_s']:.1f} s (% of one core): "
                     + ', '.join(f'{k} {v:.0f}' for k, v in ours.items())
                     + f"; graph total {tot:.0f} % of {R['cores'] * 100} %; machine busy "
                       f"{fmt(G['cpu_pct'].get('machine'), '.0f')} % (other processes included); "
                       f"locked {G['locked_fraction_in_window']:.2f} of the window")
        lines.append('')
    if 'sim' in R:
        S = R['sim']
        lines.append(f"SIM: pure core {fmt(S.get('core_us_per_step'), '.1f')} us/step, RTF {fmt(S.get('core_rtf'), '.1f')}x; "
                     f"sim_node over ROS RTF {fmt(S.get('node_rtf'), '.2f')}x  (bench_sim_core.py's tables below)")
        lines += ['  ' + ln for ln in S.get('core_text', '').splitlines()]
        lines.append('')
    return '\n'.join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--quick', action='store_true', help='short windows (about 2 minutes in all)')
    ap.add_argument('--smoke', action='store_true',
                    help='tiny windows: only shows that every piece runs and writes its JSON (test/bench)')
    ap.add_argument('--only', default='floor,core,chain,graph,sim', help='comma list of floor, core, chain, graph, sim')
    ap.add_argument('--out', default='out/bench/perf.json')
    ap.add_argument('--profile', action='store_true', help='chain run under cProfile as well (.prof next to --out)')
    ap.add_argument('--nice', type=int, default=0,
                    help='niceness of the started processes (e.g. -10: ahead of the rest of a shared machine, as a '
                         'flight computer would run its graph; needs root)')
    ap.add_argument('--fifo', type=int, default=0,
                    help='SCHED_FIFO priority (1-99) of the started processes, floor included, except the mode manager '
                         '(off the sample -> motor command path; needs root); 0: normal scheduling')
    ap.add_argument('--raw-dir', default='', help='keep the raw records and logs here (default: a temporary folder)')
    ap.add_argument('--variants', default='auto',
                    help="chain variants: 'auto' (as built: wing_sync on the EventsExecutor, mode_manager on the "
                         "SingleThreadedExecutor; the timer-only design and as built, both on the "
                         "SingleThreadedExecutor) or 'default' (as built only)")
    a = ap.parse_args(argv)
    q = a.quick
    a.pings = 300 if q else 2000
    a.window_s = 2.0 if q else 8.0
    a.flood_s = 1.0
    a.flood_rates = [2000, 3000, 4000] if q else [2000, 2500, 3000, 4000, 5000, 6000]
    a.chain_rates = [2000] if q else [2000, 2500, 3000, 4000]
    a.warmup_s = 4.0 if q else 5.0
    a.graph_settle_s = 5.0 if q else 8.0
    a.graph_window_s = 4.0 if q else 15.0
    a.sim_node_s = 3.0 if q else 10.0
    if a.smoke:
        q = a.quick = True
        # windows long enough that a loaded CI machine still matches some commands in each
        a.pings, a.window_s, a.flood_rates, a.chain_rates = 50, 1.5, [2000], []
        a.warmup_s, a.graph_settle_s, a.graph_window_s, a.sim_node_s = 3.0, 2.0, 1.0, 2.0
    only = set(a.only.split(','))
    NICE[0] = a.nice
    FIFO[0] = a.fifo

    from tiltwing_common.processes import ProcessGroup, private_domain
    R = {'quick': q, 'nice': a.nice, 'fifo': a.fifo, 'cores': os.cpu_count(), 'load_before': loadavg(), 'started_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    t_start = time.monotonic()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with private_domain(160, 230) as domain, tempfile.TemporaryDirectory(prefix='perf_') as tmp:
        if a.raw_dir:
            tmp = os.path.abspath(a.raw_dir)
            os.makedirs(tmp, exist_ok=True)
        env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        os.environ.update(env)   # the cli calls inherit it

        def group_factory(name):
            d = os.path.join(tmp, name)
            os.makedirs(d, exist_ok=True)
            return ProcessGroup(env=env, log_dir=d)
        if 'floor' in only:
            R['floor'] = bench_floor(a, group_factory, tmp)
        if 'core' in only:
            r = subprocess.run(cmd([sys.executable, os.path.join(HERE, 'perf', 'core_costs.py'), '--json']
                                   + (['--quick'] if q else [])), capture_output=True, text=True, timeout=600)
            R['core'] = json.loads(r.stdout.strip().splitlines()[-1])
        if 'chain' in only:
            variants = [('default', {})]
            if a.variants == 'auto':
                from tiltwing_control.wing_sync_node import WingSyncNode
                if hasattr(WingSyncNode, 'PUBLISH_ON_SAMPLE'):
                    variants.append(('timer', {n: ['--timer-design', '--executor', 'single']
                                               for n in ('wing_sync', 'mode_manager')}))
                variants.append(('single-executor', {n: ['--executor', 'single'] for n in ('wing_sync', 'mode_manager')}))
            R['chain'] = {}
            for label, extra in variants:
                R['chain'][label] = bench_chain(a, group_factory, tmp, label, extra, profile=a.profile)
            if a.profile:
                import pstats, io, shutil
                for f in sorted(os.listdir(tmp)):
                    if f.endswith('.prof'):
                        dst = os.path.join(os.path.dirname(os.path.abspath(a.out)), f)
                        shutil.copy(os.path.join(tmp, f), dst)
                        s = io.StringIO()
                        pstats.Stats(dst, stream=s).sort_stats('tottime').print_stats(15)
                        R.setdefault('profiles', {})[f] = s.getvalue()
        if 'graph' in only:
            R['graph'] = bench_graph(a, group_factory, tmp)
        if 'sim' in only:
            R['sim'] = bench_sim(a)
    R['load_after'] = loadavg()
    R['suite_s'] = time.monotonic() - t_start
    text = report(R)
    print(text)
    for f, prof in R.get('profiles', {}).items():
        print(f'--- cProfile {f} (top by own time) ---\n{prof}')
    R['table'] = text
    with open(a.out, 'w') as f:
        json.dump(R, f, indent=1)
    print(f'figures written to {a.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
