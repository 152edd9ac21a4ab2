"""Shared fixtures: private ROS domains and node processes that are always ended.

Every test that runs ROS processes gets its own ROS_DOMAIN_ID (allocated with a lock
file, so concurrent test runs on one machine never share one) and loopback-only
discovery. Processes are started from the packages' launch files through
tiltwing_common.launch_xml, i.e. from the same files `ros2 launch` uses.
"""
import fcntl
import os
from pathlib import Path

import pytest

from rostest_util import RosGraph

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

_LOCK_DIR = Path('/tmp/tiltwing-ros-domains')


def _domain_lock():
    """Generator: yields a free domain id while holding its lock; closing it releases it."""
    _LOCK_DIR.mkdir(exist_ok=True)
    for domain in range(1, 102):
        f = open(_LOCK_DIR / f'{domain}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    pytest.fail('no free ROS domain id (1..101) on this machine')


@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID no other test (in this or another run) holds; released afterwards."""
    yield from _domain_lock()


@pytest.fixture
def ros_graph(ros_domain, tmp_path):
    graph = RosGraph(ros_domain, tmp_path)
    try:
        yield graph
    finally:
        graph.close()


@pytest.fixture
def ros_graph_factory(tmp_path):
    """Several graphs one after the other in one test, each in its own private domain."""
    import contextlib
    counter = [0]

    @contextlib.contextmanager
    def make():
        counter[0] += 1
        domain_cm = _domain_lock()
        domain = next(domain_cm)
        log_dir = tmp_path / f'graph{counter[0]}'
        log_dir.mkdir()
        graph = RosGraph(domain, log_dir)
        try:
            yield graph
        finally:
            graph.close()
            domain_cm.close()
    return make
