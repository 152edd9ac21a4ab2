#!/usr/bin/env python3
"""Benchmark worker processes (ping, pong, source, sink), started by bench/perf_suite.py.

Every role stamps with CLOCK_REALTIME (`time.time_ns()`, the clock ROS wall time uses), so
one-way latencies between processes on this machine are differences of one clock. Each
role writes its raw records as JSON to --out and exits cleanly (executor stopped first):

* ping   publishes on bench/ping/<combo>, waits for the echo on bench/pong/<combo>; records
         round trips, for each (type, QoS) combo in turn; exits by itself.
* pong   echoes every bench/ping/<combo> message back at once; records one-way latency
         (arrival - stamp); runs until SIGINT.
* source publishes JointState samples (two flapping wings in phase, header stamp = the
         publish time) on a schedule of rates, optionally WrenchStamped demands too;
         records every stamp per segment; exits by itself.
* sink   subscribes to the given topics and records (arrival, content) of every message;
         runs until SIGINT.
"""
import argparse
import json
import math
import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from tiltwing_common import qos
from tiltwing_msgs.msg import FlightMode, WingSync

QOS = {'sensor': qos.SENSOR, 'reliable': qos.COMMAND}
TYPES = {'js': JointState, 'fma': Float64MultiArray}
COMBOS = [(t, q) for t in ('js', 'fma') for q in ('sensor', 'reliable')]
FLAP_HZ = 10.0
FLAP_AMPLITUDE_RAD = 1.55     # ~89 deg half stroke, inside the sensor's +-pi


def stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def set_stamp(header, ns: int):
    header.stamp.sec, header.stamp.nanosec = divmod(ns, 1_000_000_000)


def make_msg(kind: str, ns: int, seq: int):
    """A message of the graph's shape carrying its send time (JointState: header; array: data)."""
    if kind == 'js':
        m = JointState()
        set_stamp(m.header, ns)
        m.name = ['left_flap', 'right_flap', 'left_tilt', 'right_tilt']
        m.position = [0.1, 0.1, 0.0, float(seq)]
        m.velocity = [0.0, 0.0, 0.0, 0.0]
        return m
    sec, nsec = divmod(ns, 1_000_000_000)
    return Float64MultiArray(data=[float(sec), float(nsec), float(seq)])


def msg_ns(kind: str, m) -> int:
    if kind == 'js':
        return stamp_ns(m.header)
    return int(m.data[0]) * 1_000_000_000 + int(m.data[1])


def wait_matched(pub, n_subs: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while pub.get_subscription_count() < n_subs and time.monotonic() < deadline:
        time.sleep(0.02)
    return pub.get_subscription_count() >= n_subs


class Spinner:
    """The node spun in a thread; stop() shuts the executor and joins (clean exit)."""

    def __init__(self, node):
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(node)
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        try:
            self.ex.spin()
        except ExternalShutdownException:
            pass

    def stop(self):
        self.ex.shutdown()
        self.th.join(timeout=5.0)


def dump(path, obj):
    tmp = path + '.tmp'
    with open(tmp, 'w') as f:
        json.dump(obj, f)
    os.replace(tmp, path)


# ---------------------------------------------------------------------------- ping / pong
def run_ping(a):
    node = Node('bench_ping')
    got = threading.Event()
    box = {}
    pubs, subs = {}, {}
    for kind, q in COMBOS:
        name = f'{kind}_{q}'
        pubs[name] = node.create_publisher(TYPES[kind], f'bench/ping/{name}', QOS[q])

        def cb(m, kind=kind):
            box['ns'] = time.time_ns()
            box['seq'] = int(m.position[3]) if kind == 'js' else int(m.data[2])
            got.set()
        subs[name] = node.create_subscription(TYPES[kind], f'bench/pong/{name}', cb, QOS[q])
    sp = Spinner(node)
    out = {}
    try:
        for kind, q in COMBOS:
            name = f'{kind}_{q}'
            pub = pubs[name]
            ok = wait_matched(pub, 1, 10.0)
            deadline = time.monotonic() + 10.0
            while subs[name].get_publisher_count() < 1 and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.2)        # let both directions finish matching
            rtt, lost = [], 0
            for seq in range(a.warmup + a.count):
                got.clear()
                t0 = time.time_ns()
                pub.publish(make_msg(kind, t0, seq))
                if not got.wait(0.2) or box.get('seq') != seq:
                    lost += 1
                    continue
                if seq >= a.warmup:
                    rtt.append(box['ns'] - t0)
                time.sleep(a.gap_s)   # the pong's next reply must not queue behind this one
            out[name] = {'matched': ok, 'rtt_ns': rtt, 'lost': lost}
    finally:
        sp.stop()
        node.destroy_node()
    dump(a.out, out)


def run_pong(a):
    node = Node('bench_pong')
    one_way = {f'{k}_{q}': [] for k, q in COMBOS}
    for kind, q in COMBOS:
        name = f'{kind}_{q}'
        pub = node.create_publisher(TYPES[kind], f'bench/pong/{name}', QOS[q])

        def cb(m, kind=kind, pub=pub, rec=one_way[name]):
            rec.append(time.time_ns() - msg_ns(kind, m))
            pub.publish(m)
        node.create_subscription(TYPES[kind], f'bench/ping/{name}', cb, QOS[q])
    serve(node, a, lambda: {'one_way_ns': one_way})


# ---------------------------------------------------------------------------- source
def parse_schedule(text: str):
    """'warmup@500:6,317:3,1000:3' -> [(label, rate_hz, seconds)]."""
    out = []
    for part in text.split(','):
        label = None
        if '@' in part:
            label, part = part.split('@')
        rate, secs = part.split(':')
        out.append((label or rate, float(rate), float(secs)))
    return out


PHASE_WOBBLE_RAD = 0.04      # right wing's slowly varying phase lag: inside the PLL's lock band,
PHASE_WOBBLE_HZ = 0.7        # and it makes every motor command differ (the suite aligns by content)


def flap_sample(ns: int, seq: int):
    t = (ns % 1_000_000_000_000) * 1e-9
    w = 2.0 * math.pi * FLAP_HZ
    lag = PHASE_WOBBLE_RAD * math.sin(2.0 * math.pi * PHASE_WOBBLE_HZ * t)
    m = JointState()
    set_stamp(m.header, ns)
    m.header.frame_id = 'base_link'
    m.name = ['left_flap', 'right_flap', 'left_tilt', 'right_tilt']
    m.position = [FLAP_AMPLITUDE_RAD * math.sin(w * t), FLAP_AMPLITUDE_RAD * math.sin(w * t - lag), 0.0, 0.0]
    m.velocity = [FLAP_AMPLITUDE_RAD * w * math.cos(w * t), FLAP_AMPLITUDE_RAD * w * math.cos(w * t - lag), 0.0, 0.0]
    return m


def wrench_demand(ns: int, force_n: float):
    """Hover thrust with a small varying yaw moment (every tilt command differs)."""
    t = (ns % 1_000_000_000_000) * 1e-9
    w = WrenchStamped()
    set_stamp(w.header, ns)
    w.header.frame_id = 'base_link'
    w.wrench.force.z = force_n * (1.0 + 0.02 * math.sin(2.0 * math.pi * 0.5 * t))
    w.wrench.torque.z = 2e-4 * math.sin(2.0 * math.pi * 0.3 * t)
    return w


def run_source(a):
    node = Node('bench_source')
    pub = node.create_publisher(JointState, a.topic, qos.SENSOR)
    wpub = node.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND) if a.wrench_hz > 0 else None
    matched = wait_matched(pub, a.wait_subs, a.wait_s)
    if wpub is not None:
        wait_matched(wpub, 1, a.wait_s)
    segments = []
    wrench_stamps = []
    seq = 0
    next_w = time.monotonic()
    try:
        for label, rate, secs in parse_schedule(a.schedule):
            period = 1.0 / rate
            stamps = []
            t_start = time.monotonic()
            t_end = t_start + secs
            nxt = t_start
            while True:
                now = time.monotonic()
                if now >= t_end:
                    break
                if now < nxt:
                    time.sleep(nxt - now)
                ns = time.time_ns()
                pub.publish(flap_sample(ns, seq))
                stamps.append(ns)
                seq += 1
                nxt += period
                if time.monotonic() - nxt > 10 * period:   # fell behind: no catch-up burst
                    nxt = time.monotonic()
                if wpub is not None and time.monotonic() >= next_w:
                    next_w += 1.0 / a.wrench_hz
                    wns = time.time_ns()
                    wpub.publish(wrench_demand(wns, a.wrench_force_n))
                    wrench_stamps.append(wns)
            segments.append({'label': label, 'rate_hz': rate, 'seconds': secs,
                             'achieved_hz': len(stamps) / max(time.monotonic() - t_start, 1e-9),
                             'stamps_ns': stamps})
            if a.pause_s > 0:
                time.sleep(a.pause_s)
    finally:
        node.destroy_node()
    dump(a.out, {'matched': matched, 'segments': segments, 'wrench_stamps_ns': wrench_stamps})


# ---------------------------------------------------------------------------- sink
def run_sink(a):
    node = Node('bench_sink')
    rec = {}
    for spec in a.topics:
        topic, kind = spec.rsplit('=', 1)
        r = rec.setdefault(topic, [])
        if kind == 'js':      # (arrival, stamp)
            node.create_subscription(JointState, topic, lambda m, r=r: r.append((time.time_ns(), stamp_ns(m.header))),
                                     qos.SENSOR)
        elif kind == 'cmd':   # (arrival, data...)
            node.create_subscription(Float64MultiArray, topic, lambda m, r=r: r.append((time.time_ns(), *m.data)),
                                     qos.COMMAND)
        elif kind == 'sync':  # (arrival, locked, phase error)
            node.create_subscription(WingSync, topic,
                                     lambda m, r=r: r.append((time.time_ns(), bool(m.locked), m.phase_error_rad)),
                                     qos.STATUS)
        elif kind == 'mode':  # (arrival, mode, target)
            node.create_subscription(FlightMode, topic,
                                     lambda m, r=r: r.append((time.time_ns(), int(m.mode), int(m.target_mode))),
                                     qos.STATUS)
        else:
            raise SystemExit(f'unknown sink kind {kind!r}')
    serve(node, a, lambda: {'topics': rec})


def serve(node, a, result):
    """Spin until SIGINT/SIGTERM, then stop the executor, write the records and exit."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    sp = Spinner(node)
    print('ready', flush=True)
    try:
        while not stop.wait(0.1):
            pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sp.stop()
        dump(a.out, result())
        node.destroy_node()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='role', required=True)
    p = sub.add_parser('ping')
    p.add_argument('--count', type=int, default=1000)
    p.add_argument('--warmup', type=int, default=50)
    p.add_argument('--gap-s', type=float, default=0.0005)
    sub.add_parser('pong')
    s = sub.add_parser('source')
    s.add_argument('--topic', default='wings/joint_states')
    s.add_argument('--schedule', required=True, help="e.g. 'warmup@500:6,317:3,1000:3' (label@rate_hz:seconds)")
    s.add_argument('--wait-subs', type=int, default=1, help='subscribers to wait for before publishing')
    s.add_argument('--wait-s', type=float, default=15.0)
    s.add_argument('--pause-s', type=float, default=0.0, help='pause after each segment')
    s.add_argument('--wrench-hz', type=float, default=0.0, help='also publish control/wrench_command at this rate')
    s.add_argument('--wrench-force-n', type=float, default=0.294)
    k = sub.add_parser('sink')
    k.add_argument('topics', nargs='+', help='topic=kind, kind in js, cmd, sync, mode')
    for q in (p, s, k, sub.choices['pong']):
        q.add_argument('--out', required=True)
    a = ap.parse_args(argv)
    # Our own SIGINT handling (serve): the records are written after the executor stops.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        {'ping': run_ping, 'pong': run_pong, 'source': run_source, 'sink': run_sink}[a.role](a)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
