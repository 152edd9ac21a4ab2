"""Shared fixtures: private ROS domains and node processes that are always ended.

Every test that runs ROS processes gets its own ROS_DOMAIN_ID (allocated with a lock
file, so concurrent test runs on one machine never share one) and loopback-only
discovery. Processes are started from the packages' launch files through
tiltwing_common.launch_xml, i.e. from the same files `ros2 launch` uses.
"""
import os

import pytest

from rostest_util import RosGraph
from tiltwing_common.processes import private_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)



@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID no other test (in this or another run) holds; released afterwards."""
    with private_domain() as domain:
        yield domain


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
        domain_cm = private_domain()
        domain = domain_cm.__enter__()
        log_dir = tmp_path / f'graph{counter[0]}'
        log_dir.mkdir()
        graph = RosGraph(domain, log_dir)
        try:
            yield graph
        finally:
            graph.close()
            domain_cm.__exit__(None, None, None)
    return make
