"""Process entry points that always stop the executor and join threads before exit.

The PyPI rclpy build aborts a process that exits while an executor or a spin thread is
still alive, so every node's `main()` and every client goes through these helpers.
"""
import os
import signal
import sys
import threading
import time
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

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


def run_node(factory: Callable[[], Node], args: Optional[list] = None) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM, shut down cleanly.

    Returns the process exit code: 0 on a clean shutdown, 2 on a parameter error (the
    message names the key and the allowed range) or an unreadable parameter file (the
    message names the file and, for a YAML syntax error, the line).
    """
    localhost_by_default()
    reason = check_params_files(sys.argv if args is None else args)
    if reason:
        print(f'error: {reason}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: BLE001 - rcl's parser errors arrive as RCLError
        print(f'error: ROS arguments refused: {exc}', file=sys.stderr)
        return 2
    executor = SingleThreadedExecutor()
    node = None
    code = 0
    try:
        node = factory()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 2
    except Exception:
        # A callback that was publishing or taking a message when Ctrl-C shut the context
        # down fails (RCLError, RuntimeError from take_message): that is the shutdown, not a
        # fault. The signal handler may still be shutting the context down when the error
        # arrives, so give it a moment before deciding. Anything else is re-raised.
        if node is None:
            raise
        deadline = time.monotonic() + 0.5
        while executor.context.ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        if executor.context.ok():
            raise
    finally:
        # A second Ctrl-C while tearing down must not abort the shutdown half-way.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        executor.shutdown()
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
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
