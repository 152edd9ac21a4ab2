"""Process entry points that always stop the executor and join threads before exit.

The PyPI rclpy build aborts a process that exits while an executor or a spin thread is
still alive, so every node's `main()` and every client goes through these helpers.
"""
import faulthandler
import gc
import os
import signal
import sys
import threading
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from .params import ParameterError, check_params_files


#: Discovery range a node of this stack uses when the environment does not choose one.
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'


def localhost_by_default(environ=None) -> str:
    """Keep the graph on this host unless the user asked otherwise; returns the range used.

    Jazzy's own default is SUBNET (every host on the LAN discovers the robot). An unset or
    empty ROS_AUTOMATIC_DISCOVERY_RANGE becomes LOCALHOST here, so `ros2 run`, `ros2
    launch` and the wheel-world launcher all give a host-only graph; a multi-machine setup
    sets ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or SYSTEM_DEFAULT, or OFF plus
    ROS_STATIC_PEERS) explicitly (docs/safety.md).
    """
    env = os.environ if environ is None else environ
    if not env.get('ROS_AUTOMATIC_DISCOVERY_RANGE'):
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = DEFAULT_DISCOVERY_RANGE
    return env['ROS_AUTOMATIC_DISCOVERY_RANGE']


def set_realtime_priority(priority: int) -> str:
    """Put every thread of this process (the executor's and the middleware's) under SCHED_FIFO
    at `priority` (1-99; 0: leave normal scheduling). Returns '' or why it was not granted
    (it needs root or CAP_SYS_NICE): the caller logs that and runs on."""
    if priority <= 0:
        return ''
    try:
        param = os.sched_param(int(priority))
        for tid in os.listdir('/proc/self/task'):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
    except (OSError, AttributeError, ValueError) as exc:
        return str(exc)
    return ''


#: Executors `run_node` can drive. A node class chooses with its `EXECUTOR` attribute
#: (default `single`); TILTWING_EXECUTOR overrides it for every node of the process.
EXECUTORS = ('events', 'single')


def executor_kind(kind: Optional[str] = None, default: str = 'single') -> str:
    """`kind`, else $TILTWING_EXECUTOR, else `default`; ValueError naming the allowed ones."""
    kind = kind or os.environ.get('TILTWING_EXECUTOR') or default
    if kind not in EXECUTORS:
        raise ValueError(f'TILTWING_EXECUTOR={kind!r}: must be one of {", ".join(EXECUTORS)}')
    return kind


def make_executor(kind: Optional[str] = None):
    """The executor a node process spins in.

    `single`: rclpy's SingleThreadedExecutor. It rebuilds its wait set in Python on every
    wake-up (about 0.27 ms per sample at 1 kHz), but it serves every ready entity in turn,
    so an overloaded node drops only what its QoS lets go (old sensor samples) and takes
    every reliable command.
    `events`: rclpy.experimental.EventsExecutor, whose ready queue lives in C++: a fraction
    of the overhead, but measured here, a node given more work than its CPU lost a third of
    a reliable 20 Hz command stream (docs/performance.md). Only `wing_sync`, whose inputs
    are streams that the next message supersedes, uses it by default.
    `kind` defaults to $TILTWING_EXECUTOR, then `single`."""
    kind = executor_kind(kind)
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


#: seconds after SIGINT/SIGTERM after which a node still shutting down dumps its stacks
STUCK_DUMP_S = 8.0


def run_node(factory: Callable[[], Node], args: Optional[list] = None,
             executor: Optional[str] = None) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down cleanly.

    `executor` is one of EXECUTORS (default $TILTWING_EXECUTOR, then the factory's
    `EXECUTOR` attribute, then `single`; `make_executor`). The loop is
    `spin_once` with a 0.1 s timeout under this module's own SIGINT/SIGTERM handlers: the
    EventsExecutor's `spin()` never returns to Python, so a node spinning in it would
    ignore both signals. A signal therefore ends the loop within 0.1 s and the context is
    shut down only after the executor has stopped, so no callback races the shutdown.

    Returns the process exit code: 0 on a clean shutdown, 2 on a parameter error (the
    message names the key and the allowed range), an unreadable parameter file (the
    message names the file and, for a YAML syntax error, the line) or an unknown executor.
    """
    localhost_by_default()
    reason = check_params_files(sys.argv if args is None else args)
    if reason:
        print(f'error: {reason}', file=sys.stderr)
        return 2
    try:
        kind = executor_kind(executor, getattr(factory, 'EXECUTOR', 'single'))
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's parser errors arrive as RCLError
        print(f'error: ROS arguments refused: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(*_):
        stop.set()
        # A shutdown that has not ended in STUCK_DUMP_S prints every thread's stack, so a
        # process a supervisor has to kill says where it hung (seen once in CI: 13 s).
        faulthandler.dump_traceback_later(STUCK_DUMP_S, exit=False, file=sys.stderr)
    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    ex = make_executor(kind)
    node = None
    code = 0
    try:
        node = factory()
        ex.add_node(node)
        # Everything built so far lives until exit: keep it out of the collector's scans,
        # which otherwise stall a 1 kHz callback for milliseconds (docs/performance.md).
        gc.collect()
        gc.freeze()
        while not stop.is_set() and ex.context.ok():
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        # Someone else shutting the context down under a running callback (a publish or a
        # take fails with RCLError/RuntimeError) is a shutdown, not a fault.
        if node is None or ex.context.ok():
            raise
    finally:
        # A second Ctrl-C while tearing down must not abort the shutdown half-way.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        ex.shutdown()
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGTERM, previous[signal.SIGTERM])
        faulthandler.cancel_dump_traceback_later()
    return code


class BackgroundSpinner:
    """Spin nodes in a daemon thread; `stop()` shuts the executor and joins the thread.

    Use as a context manager in clients (experiments, tests) that block in the main thread.
    """

    def __init__(self, *nodes: Node, context=None):
        self.executor = SingleThreadedExecutor(context=context)
        for n in nodes:
            self.executor.add_node(n)
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def _spin(self):
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except Exception:
            # Ctrl-C shuts the context down under a running wait: that is the shutdown.
            if self.executor.context.ok():
                raise

    def start(self) -> 'BackgroundSpinner':
        self._thread.start()
        return self

    def stop(self):
        self.executor.shutdown()
        self._thread.join(timeout=5.0)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
        return False
