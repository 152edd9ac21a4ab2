"""run_node's executor choice: both executors run a node's timers and subscriptions, and
end on SIGINT and SIGTERM with exit code 0; an unknown choice is refused by name; the
default one takes every reliable command even when the node has more work than CPU."""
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


def test_the_kind_comes_from_the_argument_then_the_environment_then_the_node(monkeypatch):
    monkeypatch.delenv('TILTWING_EXECUTOR', raising=False)
    assert executor_kind() == 'single'
    assert executor_kind(default='events') == 'events'
    monkeypatch.setenv('TILTWING_EXECUTOR', 'single')
    assert executor_kind(default='events') == 'single'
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


BUSY = '''
import sys, time
from sensor_msgs.msg import JointState
from std_msgs.msg import Int64
from rclpy.node import Node
from tiltwing_common import qos, runtime

class Busy(Node):
    """A 500 Hz sensor stream whose callback costs 3 ms (150 % of a core) beside a reliable
    command stream: more work than the node can do."""
    def __init__(self):
        super().__init__('busy')
        self.got = []
        self.create_subscription(Int64, 'busy_cmd', lambda m: self.got.append(m.data), qos.COMMAND)
        self.create_subscription(JointState, 'busy_js', self.on_js, qos.SENSOR)
    def on_js(self, msg):
        t = time.perf_counter()
        while time.perf_counter() - t < 0.003:
            pass
    def close(self):
        print('GOT ' + ' '.join(str(v) for v in self.got), flush=True)

sys.exit(runtime.run_node(Busy, args=sys.argv))
'''


@pytest.mark.ros
def test_the_default_executor_takes_every_reliable_command_of_an_overloaded_node(ros_domain):
    import time
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Int64
    from tiltwing_common import qos
    env = {k: v for k, v in os.environ.items() if k != 'TILTWING_EXECUTOR'}
    env['ROS_DOMAIN_ID'] = str(ros_domain)
    p = subprocess.Popen([sys.executable, '-c', BUSY], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    node = Node('busy_driver', context=ctx)
    try:
        cmd = node.create_publisher(Int64, 'busy_cmd', qos.COMMAND)
        js = node.create_publisher(JointState, 'busy_js', qos.SENSOR)
        t_end = time.monotonic() + 60
        while cmd.get_subscription_count() == 0 and time.monotonic() < t_end:
            time.sleep(0.05)
        assert cmd.get_subscription_count() == 1, 'busy node not up'
        time.sleep(0.5)
        sent, j, t0 = 0, 0, time.monotonic()
        while time.monotonic() - t0 < 6.0:
            now = time.monotonic() - t0
            while j < now * 500:
                js.publish(JointState(name=['a'], position=[0.1]))
                j += 1
            if sent < now * 20:
                sent += 1
                cmd.publish(Int64(data=sent))
            time.sleep(0.0005)
        time.sleep(2.0)           # the busy node works off what it has queued
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    got = [int(v) for v in out.split('GOT')[1].split()] if 'GOT' in out else None
    assert got == list(range(1, sent + 1)), out[-2000:]
