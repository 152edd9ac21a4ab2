"""run_node's executor choice: both executors run a node's timers and subscriptions, and
end on SIGINT and SIGTERM with exit code 0; an unknown choice is refused by name."""
import os
import signal
import subprocess
import sys

import pytest

from tiltwing_common.runtime import EXECUTORS, executor_kind

NODE = '''
import sys
from std_msgs.msg import Int32
from rclpy.node import Node
from tiltwing_common import runtime

class Echo(Node):
    def __init__(self):
        super().__init__('echo')
        self.n = 0
        self.pub = self.create_publisher(Int32, 'echo_out', 10)
        self.create_subscription(Int32, 'echo_out', self.on_msg, 10)
        self.create_timer(0.02, self.tick)
    def tick(self):
        self.n += 1
        self.pub.publish(Int32(data=self.n))
    def on_msg(self, msg):
        if msg.data == 5:
            print('GOT5', flush=True)

sys.exit(runtime.run_node(Echo, args=sys.argv))
'''


def test_the_kind_comes_from_the_argument_then_the_environment(monkeypatch):
    monkeypatch.delenv('TILTWING_EXECUTOR', raising=False)
    assert executor_kind() == 'events'
    monkeypatch.setenv('TILTWING_EXECUTOR', 'single')
    assert executor_kind() == 'single'
    assert executor_kind('events') == 'events'
    monkeypatch.setenv('TILTWING_EXECUTOR', 'multi')
    with pytest.raises(ValueError, match="TILTWING_EXECUTOR='multi': must be one of events, single"):
        executor_kind()


def _start(kind, ros_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), TILTWING_EXECUTOR=kind)
    return subprocess.Popen([sys.executable, '-c', NODE], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.mark.ros
@pytest.mark.parametrize('kind', EXECUTORS)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_each_executor_runs_callbacks_and_ends_cleanly_on_a_signal(kind, sig, ros_domain):
    p = _start(kind, ros_domain)
    try:
        line = p.stdout.readline()          # the timer published and the subscription took it
        assert line.strip() == 'GOT5', line + p.stdout.read()
        p.send_signal(sig)
        out, _ = p.communicate(timeout=30)
        assert p.returncode == 0, out
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_an_unknown_executor_is_refused_before_rclpy_starts(ros_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain), TILTWING_EXECUTOR='multi')
    r = subprocess.run([sys.executable, '-c', NODE], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "TILTWING_EXECUTOR='multi': must be one of events, single" in r.stderr
