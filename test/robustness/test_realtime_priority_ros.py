"""wing_sync's realtime_priority: every thread of the process, the middleware's included,
runs under SCHED_FIFO at the given priority; 0 leaves normal scheduling; out of range is
refused at start-up by name. (Granting needs root or CAP_SYS_NICE: without it the node
warns and runs on; the check below needs the privilege to mean anything.)"""
import os
import sys

import pytest

from rostest_util import wait_for

pytestmark = pytest.mark.ros


def _policies(pid):
    return {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(f'/proc/{pid}/task')}


def _start(ros_graph, *params):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    ctl = get_package_share_directory('tiltwing_control')
    exe = f"{get_package_prefix('tiltwing_control')}/lib/tiltwing_control/wing_sync"
    argv = [sys.executable, exe, '--ros-args', '--params-file', f'{ctl}/config/control.yaml']
    for p in params:
        argv += ['-p', p]
    return ros_graph.run('wing_sync', argv)


def test_every_thread_gets_the_priority(ros_graph):
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except PermissionError:
        pytest.skip('no SCHED_FIFO privilege here: the node can only warn')
    proc = _start(ros_graph, 'realtime_priority:=40')
    wait_for(lambda: 'SCHED_FIFO priority 40' in proc.output() or proc.returncode is not None, 60,
             what='wing_sync up')
    assert proc.returncode is None, proc.output()
    pols = _policies(proc.proc.pid)
    assert len(pols) > 1 and set(pols.values()) == {os.SCHED_FIFO}, pols
    assert {os.sched_getparam(t).sched_priority for t in pols} == {40}


def test_zero_leaves_normal_scheduling_and_out_of_range_is_refused(ros_graph):
    proc = _start(ros_graph, 'realtime_priority:=0')
    wait_for(lambda: 'phase loop' in proc.output() or proc.returncode is not None, 60, what='wing_sync up')
    assert proc.returncode is None, proc.output()
    assert set(_policies(proc.proc.pid).values()) == {os.SCHED_OTHER}
    bad = _start(ros_graph, 'realtime_priority:=100')
    wait_for(lambda: bad.returncode is not None, 60, what='the refusal')
    assert bad.returncode == 2 and 'realtime_priority' in bad.output() and '99' in bad.output(), bad.output()
