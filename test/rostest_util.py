"""Helpers for tests that run ROS node processes (imported by conftest and tests)."""
import threading
import time
from pathlib import Path

import pytest


def wait_for(predicate, timeout_s: float, poll_s: float = 0.05, what: str = 'condition'):
    """Poll `predicate` until it is truthy; fail the test with `what` after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll_s)
    pytest.fail(f'timed out after {timeout_s:.0f} s waiting for {what}')


class WrenchStream:
    """Keep publishing one control/wrench_command demand (force_z N, torque N m) every period_s,
    as a flight controller would, so the mode manager's wrench timeout never fires."""

    def __init__(self, publisher, force_z_n: float = 0.30, torque_nm=(0.0, 0.0, 0.0), period_s: float = 0.02):
        self.pub, self.force_z_n, self.torque_nm, self.period_s = publisher, force_z_n, torque_nm, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        from geometry_msgs.msg import WrenchStamped
        while not self._stop.is_set():
            w = WrenchStamped()
            w.header.frame_id = 'base_link'
            w.wrench.force.z = self.force_z_n
            w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = self.torque_nm
            self.pub.publish(w)
            time.sleep(self.period_s)

    def start(self) -> 'WrenchStream':
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=2.0)


class RosGraph:
    """Node processes in a private domain, plus rclpy client nodes in this process."""

    def __init__(self, domain: int, log_dir: Path):
        import rclpy
        from tiltwing_common.processes import ProcessGroup
        self.domain = domain
        self.log_dir = log_dir
        self.group = ProcessGroup(env={'ROS_DOMAIN_ID': str(domain),
                                       'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
                                  log_dir=str(log_dir))
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self._nodes = []
        self._spinner = None

    def launch(self, package: str, launch_file: str, **args):
        """Start every node of `package`'s launch file with the given launch arguments."""
        import sys
        from tiltwing_common import launch_xml
        actions = launch_xml.load(launch_xml.resolve(package, launch_file),
                                  {k: str(v) for k, v in args.items()})
        return [self.group.start(a.label, a.command(sys.executable)) for a in actions]

    def run(self, label: str, argv):
        return self.group.start(label, argv)

    def node(self, name: str):
        """A client node in this test process; spun in the background once `spin()` is called."""
        from rclpy.node import Node
        n = Node(name, context=self.context)
        self._nodes.append(n)
        return n

    def spin(self):
        from tiltwing_common.runtime import BackgroundSpinner
        self._spinner = BackgroundSpinner(*self._nodes, context=self.context).start()

    def output(self, label: str) -> str:
        for p in self.group.procs:
            if p.label == label:
                return p.output()
        raise KeyError(label)

    def stop_processes(self):
        """End every process; returns {label: exit code}."""
        return self.group.stop_all()

    def close(self):
        import rclpy
        if self._spinner:
            self._spinner.stop()
        for n in self._nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.group.stop_all()
