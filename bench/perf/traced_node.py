#!/usr/bin/env python3
"""Run a real control node (wing_sync or mode_manager) with a latency trace.

The commands on actuators/* are std_msgs/Float64MultiArray (fixed by the graph contract):
they carry no stamp, so which sample a command was computed from can only be known inside
the node. This runs the node's own class (same callbacks, executor, parameters, launch
arguments) with two recording hooks: the stamp of the newest input a callback saw, and,
per published command, that stamp with the publish time and the data. The bench's sink
process records the same commands on arrival; perf_suite aligns the two by order and
content. The overhead is a time_ns() and a list append per message.

    traced_node.py wing_sync|mode_manager --trace OUT.json [--profile OUT.prof] [--timer-design]
                   [--executor single|events] --ros-args ...

--timer-design (with --executor single, the design before this suite) turns wing_sync's PUBLISH_ON_SAMPLE and mode_manager's MIX_ON_WRENCH off
(commands from their timers only: the design before the event-driven publishing), for the
before/after rows.

Records (all CLOCK_REALTIME ns) written on shutdown:
  rx:  [stamp, callback entry, callback exit] per wings/joint_states (wing_sync) or
       control/wrench_command (mode_manager) message
  tx:  [newest input stamp, publish time, data...] per actuators/motor_command (wing_sync)
       or actuators/tilt_command (mode_manager)
  js:  (mode_manager) [stamp, entry, exit] per wings/joint_states message
"""
import argparse
import json
import os
import sys
import time


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _wrap_publish(pub, tx, newest):
    orig = pub.publish

    def publish(msg):
        tx.append((newest(), time.time_ns(), *msg.data))
        orig(msg)
    pub.publish = publish


class _Dump:
    def close(self):
        path = os.environ['TILTWING_BENCH_TRACE']
        with open(path + '.tmp', 'w') as f:
            json.dump({k: getattr(self, '_' + k) for k in ('rx', 'tx', 'js')}, f)
        os.replace(path + '.tmp', path)


def traced_wing_sync():
    from tiltwing_control.wing_sync_node import WingSyncNode

    class TracedWingSync(_Dump, WingSyncNode):
        def __init__(self):
            self._rx, self._tx, self._js = [], [], []
            self._newest = 0
            super().__init__()
            _wrap_publish(self.pub_motor, self._tx, lambda: self._newest)

        def _on_joints(self, msg):
            t0 = time.time_ns()
            self._newest = _stamp(msg)
            try:
                return super()._on_joints(msg)
            finally:
                self._rx.append((self._newest, t0, time.time_ns()))
    return TracedWingSync


def traced_mode_manager():
    from tiltwing_control.mode_manager_node import ModeManagerNode

    class TracedModeManager(_Dump, ModeManagerNode):
        def __init__(self):
            self._rx, self._tx, self._js = [], [], []
            self._newest = 0
            super().__init__()
            _wrap_publish(self.pub_tilt, self._tx, lambda: self._newest)

        def _on_wrench(self, msg):
            t0 = time.time_ns()
            self._newest = _stamp(msg)
            try:
                return super()._on_wrench(msg)
            finally:
                self._rx.append((self._newest, t0, time.time_ns()))

        def _on_joints(self, msg):
            t0 = time.time_ns()
            try:
                return super()._on_joints(msg)
            finally:
                self._js.append((_stamp(msg), t0, time.time_ns()))
    return TracedModeManager


FACTORIES = {'wing_sync': traced_wing_sync, 'mode_manager': traced_mode_manager}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('node', choices=sorted(FACTORIES))
    ap.add_argument('--trace', required=True)
    ap.add_argument('--profile', default='', help='also write a cProfile of the whole process here')
    ap.add_argument('--timer-design', action='store_true', help='commands from the node timers only')
    ap.add_argument('--executor', choices=('single', 'events'), default=None,
                    help="run_node's executor (default: as run_node picks it, $TILTWING_EXECUTOR or events); "
                         "'single' is the SingleThreadedExecutor, for the before rows")
    a, rest = ap.parse_known_args()
    os.environ['TILTWING_BENCH_TRACE'] = a.trace
    from tiltwing_common.runtime import run_node
    cls = FACTORIES[a.node]()
    if a.timer_design:      # both nodes: the design before the event-driven publishing
        cls.PUBLISH_ON_SAMPLE = cls.MIX_ON_WRENCH = False
    if not a.profile:
        return run_node(cls, [sys.argv[0]] + rest, executor=a.executor)
    import cProfile
    prof = cProfile.Profile()
    prof.enable()
    try:
        return run_node(cls, [sys.argv[0]] + rest, executor=a.executor)
    finally:
        prof.disable()
        prof.dump_stats(a.profile)


if __name__ == '__main__':
    sys.exit(main())
