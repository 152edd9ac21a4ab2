#!/usr/bin/env python3
"""Soak run: the whole simulated flight graph under random valid commands, then a summary.

    source scripts/setup.sh && python bench/soak.py [--minutes 10] [--seed 0] [--rtf 1.0] [--json out.json]
    python bench/soak.py --smoke          # a few simulated seconds (the smoke test)

flight.launch.xml with the simulated rig (every node on the sim clock) in a private
loopback-only ROS domain. A seeded client drives it only through the public interface:
mode changes through `mode_manager/set_mode` (a random mode other than the reported one),
wrench demands on `control/wrench_command` at 20 Hz (a new random target within the
paper's measured ranges every 0.5-2 s) and, in GLIDE, dihedral commands. The schedule runs
on simulated time (/clock), so a seed gives the same schedule at any real-time factor.

The summary: commands sent per kind; every set_mode refusal by reason (a refusal must
name a documented reason: a transition not allowed from the current mode, a guard not
met, a transition in progress); valid commands lost = wrench commands sent minus those
the mode manager counted as accepted or rejected (its /diagnostics), plus every rejection
any node logged or counted (each command sent here is valid, so any is a loss); the worst
latency from a wrench command to the next actuators/tilt_command at a probe subscriber
(wall clock, this process); each node's resident memory (VmRSS) at the start, half-way
and at the end. Exit code 1 if a valid command was lost, a refusal had an undocumented
reason, a request went unanswered or a node died.
"""
import argparse
import json
import os
import random
import re
import sys
import tempfile
import threading
import time
from collections import Counter, deque

MODES = {0: 'IDLE', 1: 'HOVER', 2: 'DIRECTIONAL', 3: 'GLIDE'}
# The refusals modes.py documents for a valid mode constant (ModeMachine.request).
DOCUMENTED_REFUSALS = (
    ('transition not allowed from here', re.compile(r'^transition not allowed from here')),
    ('guard not met', re.compile(r'^guard not met')),
)
# Valid demands: the paper's measured moment ranges (+-11.3 roll, +-10.1 pitch, +-39 yaw mN m),
# kept to the mission's steps, and thrust around the weight (0.294 N).
THRUST_N = (0.20, 0.40)
MOMENT_NM = (0.003, 0.003, 0.010)
DIHEDRAL_RAD = 0.15          # within the reach the glide incidence allows (dihedral_servo)
WRENCH_PERIOD_S = 0.05
DIHEDRAL_PERIOD_S = 0.5
MODE_INTERVAL_S = (3.0, 8.0)
NODES = ('sim', 'wing_sync', 'mode_manager', 'dihedral_servo')
REJECTION_LINE = re.compile(r'(\S+): (rejected|limited|estimator reset|servo reset|synchroniser reset|'
                            r'allocation refused)')


def loadavg():
    with open('/proc/loadavg') as f:
        return ' '.join(f.read().split()[:3])


def rss_kib(pid):
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def classify(reason):
    for name, rx in DOCUMENTED_REFUSALS:
        if rx.search(reason):
            return name
    return None


class Client:
    """The driver's view of the graph: sim time, mode, tilt arrivals, diagnostics."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64MultiArray
        from tiltwing_msgs.msg import FlightMode
        from tiltwing_msgs.srv import SetMode
        from tiltwing_common import qos
        self.lock = threading.Lock()
        self.t = None
        self.mode = None
        self.modes_seen = Counter()
        self.pending = deque()          # wall times of wrench commands not yet followed by a tilt command
        self.latency_s = []
        self.mm_diag = None
        self.mm_levels = []             # (sim stamp, degraded reason or '') on every change
        self.sim_rejected = None
        node.create_subscription(Clock, '/clock', self._on_clock, 10)
        node.create_subscription(FlightMode, 'flight_mode', self._on_mode, qos.STATUS)
        node.create_subscription(Float64MultiArray, 'actuators/tilt_command', self._on_tilt, qos.COMMAND)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.wrench = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
        self.dihedral = node.create_publisher(Float64MultiArray, 'glide/dihedral_command', qos.COMMAND)
        self.set_mode = node.create_client(SetMode, 'mode_manager/set_mode')
        self.WrenchStamped, self.Float64MultiArray, self.SetMode = WrenchStamped, Float64MultiArray, SetMode

    def _on_clock(self, m):
        self.t = m.clock.sec + 1e-9 * m.clock.nanosec

    def _on_mode(self, m):
        with self.lock:
            if (m.mode, m.target_mode) != self.mode:
                self.modes_seen[MODES.get(m.mode, str(m.mode)) if m.mode == m.target_mode else 'transition'] += 1
            self.mode = (m.mode, m.target_mode)

    def _on_tilt(self, _m):
        now = time.monotonic()
        with self.lock:
            while self.pending and self.pending[0] <= now:
                self.latency_s.append(now - self.pending.popleft())

    def _on_diag(self, arr):
        for s in arr.status:
            vals = {kv.key: kv.value for kv in s.values}
            if s.name == 'mode_manager':
                self.mm_diag = vals
                why = '' if vals.get('degraded', 'no') == 'no' else vals['degraded']
                if not self.mm_levels or self.mm_levels[-1][1] != why:
                    self.mm_levels.append((arr.header.stamp.sec + 1e-9 * arr.header.stamp.nanosec, why))
            elif s.name == 'sim: plant':
                self.sim_rejected = int(vals.get('rejected_commands', 0))

    def send_wrench(self, v):
        w = self.WrenchStamped()
        w.header.frame_id = 'base_link'
        w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = v
        with self.lock:
            self.pending.append(time.monotonic())
        self.wrench.publish(w)


def random_wrench(rng, moments=MOMENT_NM):
    return (rng.uniform(*THRUST_N),) + tuple(rng.uniform(-m, m) if m > 0 else 0.0 for m in moments)


def drive(cl, rng, duration_s, moments=MOMENT_NM, status_every_s=30.0):
    """Send the random schedule for `duration_s` of simulated time; returns the counts."""
    sent = Counter()
    requests = []                        # (target, mode at the request, accepted, reason)
    unanswered = 0
    t0 = cl.t
    next_wrench, next_target, next_mode, next_dihedral = t0, t0, t0 + 1.0, t0
    target = random_wrench(rng, moments)
    fut = None
    last_status = time.monotonic()
    while cl.t < t0 + duration_s:
        t = cl.t
        if t >= next_target:
            target = random_wrench(rng, moments)
            next_target = t + rng.uniform(0.5, 2.0)
        if t >= next_wrench:
            cl.send_wrench(target)
            sent['wrench_command'] += 1
            next_wrench = max(next_wrench + WRENCH_PERIOD_S, t)   # no bursts to catch up
        with cl.lock:
            mode = cl.mode
        if mode == (3, 3) and t >= next_dihedral:
            d = rng.uniform(-DIHEDRAL_RAD, DIHEDRAL_RAD)
            cl.dihedral.publish(cl.Float64MultiArray(data=[d, d + rng.uniform(-0.02, 0.02)]))
            sent['dihedral_command'] += 1
            next_dihedral = t + DIHEDRAL_PERIOD_S
        if fut is not None and fut.done():
            r = fut.result()
            requests.append((req_target, req_mode, bool(r.accepted), r.reason))
            fut = None
        if fut is not None and time.monotonic() - fut_wall > 30.0:
            unanswered += 1
            fut = None
        if fut is None and t >= next_mode and mode is not None:
            # the first request takes off, as an operator would; then any mode but the reported one
            req_target = 1 if not requests and not unanswered else rng.choice([m for m in MODES if m != mode[0]])
            req_mode = mode
            fut = cl.set_mode.call_async(cl.SetMode.Request(mode=req_target))
            fut_wall = time.monotonic()
            sent[f'set_mode {MODES[req_target]}'] += 1
            next_mode = t + rng.uniform(*MODE_INTERVAL_S)
        if time.monotonic() - last_status > status_every_s:
            last_status = time.monotonic()
            print(f'[soak] t={t - t0:.0f}/{duration_s:.0f} s simulated, mode {mode}, '
                  f'load {loadavg()}', flush=True)
        time.sleep(0.002)
    if fut is not None:
        deadline = time.monotonic() + 30.0
        while not fut.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if fut.done():
            r = fut.result()
            requests.append((req_target, req_mode, bool(r.accepted), r.reason))
        else:
            unanswered += 1
    return sent, requests, unanswered, cl.t - t0


def degraded_episodes(levels, t_end):
    """{reason: [durations, s]} of the mode manager's degraded spells (its diagnostics are
    published at once on every change, stamped with its clock)."""
    out = {}
    for (t, why), nxt in zip(levels, levels[1:] + [(t_end, '')]):
        if why:
            out.setdefault(why, []).append(nxt[0] - t)
    return out


def logged_rejections(text):
    """{(topic, what): count} of the rejection lines a node logged (throttled: the '[n so far]' count)."""
    out = Counter()
    for line in text.splitlines():
        m = REJECTION_LINE.search(line)
        if not m:
            continue
        n = re.search(r'\[(\d+) so far\]', line)
        key = (m.group(1), m.group(2))
        out[key] = max(out[key], int(n.group(1)) if n else 1)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=10.0, help='simulated minutes (default 10)')
    ap.add_argument('--seconds', type=float, default=None, help='simulated seconds (overrides --minutes)')
    ap.add_argument('--smoke', action='store_true', help='a short run: 12 simulated seconds')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--rtf', type=float, default=1.0, help="the sim's real_time_factor (default 1)")
    ap.add_argument('--roll-nm', type=float, default=MOMENT_NM[0],
                    help='roll demands within +-this, N m (default %(default)s; 0: none, to tell roll priority '
                         'from other causes of a late PLL lock)')
    ap.add_argument('--json', default=None, help='also write the summary to this file')
    ap.add_argument('--keep-logs', default=None, help='copy the node logs to this folder')
    a = ap.parse_args(argv)
    duration_s = 12.0 if a.smoke else (a.seconds if a.seconds is not None else 60.0 * a.minutes)

    import rclpy
    from tiltwing_common import launch_xml
    from tiltwing_common.processes import ProcessGroup, private_domain
    from tiltwing_common.runtime import BackgroundSpinner

    rng = random.Random(a.seed)
    R = {'seed': a.seed, 'requested_sim_s': duration_s, 'roll_nm': a.roll_nm, 'real_time_factor': a.rtf, 'cores': os.cpu_count(),
         'load_start': loadavg()}
    with private_domain() as domain, tempfile.TemporaryDirectory(prefix='soak_') as tmp:
        env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        group = ProcessGroup(env=env, log_dir=tmp)
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        spinner = None
        try:
            acts = launch_xml.load(launch_xml.resolve('tiltwing_control', 'flight.launch.xml'),
                                   {'plant': 'sim', 'real_time_factor': str(a.rtf)})
            procs = {x.label: group.start(x.label, x.command(sys.executable)) for x in acts}
            from rclpy.node import Node
            node = Node('soak_client', context=ctx)
            cl = Client(node)
            spinner = BackgroundSpinner(node, context=ctx).start()
            deadline = time.monotonic() + 60.0
            # Up: the service answers, the mode manager hears our demands, the clock runs.
            while not (cl.set_mode.service_is_ready() and cl.wrench.get_subscription_count() > 0
                       and cl.dihedral.get_subscription_count() > 0 and cl.t is not None and cl.mode is not None):
                if time.monotonic() > deadline or any(p.returncode is not None for p in procs.values()):
                    raise SystemExit('soak: the graph did not come up')
                time.sleep(0.05)
            rss = {k: [rss_kib(p.proc.pid)] for k, p in procs.items()}
            wall0, sim0 = time.monotonic(), cl.t
            stop_watch = threading.Event()

            def watch():       # the half-way sample, on simulated time
                while not stop_watch.is_set():
                    if cl.t >= sim0 + duration_s / 2:
                        for k, p in procs.items():
                            rss[k].append(rss_kib(p.proc.pid))
                        return
                    time.sleep(0.05)
            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
            sent, requests, unanswered, sim_s = drive(cl, rng, duration_s, (a.roll_nm,) + MOMENT_NM[1:])
            stop_watch.set()
            watcher.join(timeout=1.0)
            wall_s = time.monotonic() - wall0
            for k, p in procs.items():
                rss[k].append(rss_kib(p.proc.pid))
            # The mode manager's own count after the last command: its 1 Hz diagnostics.
            before = cl.mm_diag
            deadline = time.monotonic() + 5.0
            while cl.mm_diag is before and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(1.2)
            diag = dict(cl.mm_diag or {})
            alive = {k: p.returncode is None for k, p in procs.items()}
            R['load_end'] = loadavg()
        finally:
            if spinner:
                spinner.stop()
            rclpy.try_shutdown(context=ctx)
            codes = group.stop_all()
        logs = {k: p.output() for k, p in procs.items()}
        if a.keep_logs:
            os.makedirs(a.keep_logs, exist_ok=True)
            for k, text in logs.items():
                with open(os.path.join(a.keep_logs, f'{k}.log'), 'w') as f:
                    f.write(text)

    accepted = int(diag.get('wrench_commands_accepted', -1))
    mm_rejected = int(diag.get('rejected_inputs', -1))
    refusals, by_kind = Counter(), Counter()
    undocumented = []
    for target, mode, ok, reason in requests:
        if ok:
            continue
        kind = classify(reason)
        if kind is None:
            undocumented.append((MODES[target], mode, reason))
        by_kind[kind or 'UNDOCUMENTED'] += 1
        refusals[reason] += 1
    rejections = {k: {f'{t} ({w})': n for (t, w), n in logged_rejections(v).items()} for k, v in logs.items()}
    lat = sorted(cl.latency_s)
    R.update({
        'simulated_s': round(sim_s, 1), 'wall_s': round(wall_s, 1), 'achieved_rtf': round(sim_s / wall_s, 2),
        'sent': dict(sent),
        'set_mode': {'requests': len(requests) + unanswered, 'accepted': sum(1 for r in requests if r[2]),
                     'refused': sum(1 for r in requests if not r[2]), 'unanswered': unanswered,
                     'refused_by_kind': dict(by_kind), 'refusals': dict(refusals.most_common())},
        'modes_reached': dict(cl.modes_seen),
        'wrench_accepted_by_mode_manager': accepted,
        'wrench_lost': sent['wrench_command'] - accepted - max(mm_rejected, 0) if accepted >= 0 else None,
        'rejections': {'mode_manager (diagnostics)': mm_rejected, 'sim (diagnostics)': cl.sim_rejected,
                       'logged': {k: v for k, v in rejections.items() if v}},
        'latency_ms': {'n': len(lat), 'max': round(1e3 * lat[-1], 2) if lat else None,
                       'p99': round(1e3 * lat[int(0.99 * (len(lat) - 1))], 2) if lat else None,
                       'median': round(1e3 * lat[len(lat) // 2], 2) if lat else None},
        'rss_kib': {k: {'start': v[0], 'half': v[1] if len(v) > 2 else None, 'end': v[-1],
                        'growth': (v[-1] - v[0]) if None not in (v[0], v[-1]) else None,
                        'growth_second_half': (v[-1] - v[1]) if len(v) > 2 and None not in (v[1], v[-1]) else None}
                    for k, v in rss.items()},
        'degraded': {why: {'episodes': len(d), 'total_s': round(sum(d), 3), 'longest_s': round(max(d), 3)}
                     for why, d in degraded_episodes(cl.mm_levels, cl.t).items()},
        'alive_at_end': alive, 'exit_codes': codes,
        'mode_manager_events': {w: len(re.findall(w, logs.get('mode_manager', ''))) for w in ('aborted', 'degraded:')},
    })
    problems = []
    if R['wrench_lost'] != 0:
        problems.append(f"valid wrench commands lost: {R['wrench_lost']}")
    if mm_rejected != 0 or (cl.sim_rejected or 0) != 0 or R['rejections']['logged']:
        problems.append('a valid command was rejected')
    if undocumented:
        problems.append(f'set_mode refused for an undocumented reason: {undocumented[:3]}')
    if unanswered:
        problems.append(f'{unanswered} set_mode request(s) unanswered')
    if not all(alive.values()):
        problems.append(f'a node died: {alive}')
    R['problems'] = problems
    print_summary(R)
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(R, f, indent=1)
    return 1 if problems else 0


def print_summary(R):
    p = print
    p('\n=== soak summary ===')
    p(f"seed {R['seed']}: {R['simulated_s']} s simulated in {R['wall_s']} s wall (RTF requested "
      f"{R['real_time_factor']}, achieved {R['achieved_rtf']}); {R['cores']} cores, load average "
      f"{R['load_start']} at the start, {R['load_end']} at the end; roll demands within +-{R['roll_nm']:g} N m")
    p('commands sent: ' + ', '.join(f'{k} {v}' for k, v in sorted(R['sent'].items())))
    s = R['set_mode']
    p(f"set_mode: {s['requests']} requests, {s['accepted']} accepted, {s['refused']} refused, "
      f"{s['unanswered']} unanswered; refused by kind: {s['refused_by_kind']}")
    for reason, n in s['refusals'].items():
        p(f'  {n:4d} x {reason}')
    p('modes reached (reports): ' + ', '.join(f'{k} {v}' for k, v in sorted(R['modes_reached'].items())))
    p(f"mode manager events (log): {R['mode_manager_events']}")
    for why, d in R['degraded'].items():
        p(f"  degraded ({why}): {d['episodes']} episodes, {d['total_s']} s in all, longest {d['longest_s']} s (simulated)")
    p(f"wrench commands: sent {R['sent'].get('wrench_command', 0)}, accepted by the mode manager "
      f"{R['wrench_accepted_by_mode_manager']}, lost {R['wrench_lost']}")
    p(f"rejections: {R['rejections']}")
    L = R['latency_ms']
    p(f"wrench command -> next tilt command (probe, wall clock): n={L['n']} median {L['median']} ms, "
      f"p99 {L['p99']} ms, worst {L['max']} ms")
    p('memory (VmRSS, KiB): start / half-way / end, growth (second half):')
    for k, v in R['rss_kib'].items():
        p(f"  {k:15s} {v['start']} / {v['half']} / {v['end']}, {v['growth']:+d} ({v['growth_second_half']:+d})"
          if v['growth'] is not None and v['growth_second_half'] is not None else f'  {k:15s} {v}')
    p(f"alive at the end: {R['alive_at_end']}; exit codes {R['exit_codes']}")
    p('problems: ' + ('; '.join(R['problems']) if R['problems'] else 'none'))


if __name__ == '__main__':
    raise SystemExit(main())
