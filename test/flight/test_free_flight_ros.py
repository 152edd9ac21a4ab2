"""Closed-loop free flight through the whole graph over real DDS: free_flight.launch.xml (the
simulated body 1 m up in its launch cradle, attitude_controller, mode_manager, wing_sync,
dihedral_servo), HOVER requested through mode_manager/set_mode and then a 90 deg heading on
control/attitude_setpoint (once, as `ros2 topic pub --once` would), as a person would. The plant
runs at a quarter of real time (the launch file's default) with every node on its clock, so
the graph's command latency is small in simulated time on a loaded 2-core machine.

What it holds the graph to is what the graph achieves today (docs/flight_control.md,
"Through the DDS graph"): airborne off the cradle, altitude within 5 cm, upright (the
cycle-averaged tilt bounded), the PLL locked; not yet the issue's +-5 deg.
"""
import math

import numpy as np
import pytest

from robustness.robust_util import Recorder, request_hover, stamp_s
from rostest_util import wait_for

pytestmark = pytest.mark.ros

HOVER_S = 12.0          # simulated seconds recorded after the HOVER request
SETTLE_S = 3.0          # take-off and release from the cradle
TURN_S = 12.0           # simulated seconds after the heading command (the yaw loop is slow: ~0.2 rad/s)
GRAPH = ['attitude_controller', 'dihedral_servo', 'mode_manager', 'sim', 'wing_sync']


def cycle_mean_tilt_deg(t, quats, period_s=0.1):
    """Tilt of the body z axis averaged over one flapping period (the flapping swings the
    body by tens of degrees within each stroke), deg."""
    q = np.asarray(quats)
    x, y, z, w = q.T
    bz = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    win = max(1, int(round(period_s / np.median(np.diff(t)))))
    kern = np.ones(win) / win
    mean = np.stack([np.convolve(bz[:, i], kern, mode='valid') for i in range(3)], axis=1)
    tilt = np.degrees(np.arccos(np.clip(mean[:, 2] / np.linalg.norm(mean, axis=1), -1.0, 1.0)))
    return np.asarray(t)[win // 2: win // 2 + len(tilt)], tilt


def heading_deg(q):
    x, y, z, w = q
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def test_free_flight_hover_and_turn_through_the_graph(ros_graph):
    from geometry_msgs.msg import QuaternionStamped
    from nav_msgs.msg import Odometry
    from tiltwing_common import qos
    from tiltwing_msgs.msg import FlightMode, WingSync
    from tiltwing_msgs.srv import SetMode
    procs = ros_graph.launch('tiltwing_control', 'free_flight.launch.xml')
    assert sorted(p.label for p in procs) == GRAPH
    node = ros_graph.node('free_flight_probe')
    odom, mode, sync = Recorder(), Recorder(), Recorder()
    node.create_subscription(Odometry, 'sim/odom', odom, qos.SENSOR)
    node.create_subscription(FlightMode, 'flight_mode', mode, qos.STATUS)
    node.create_subscription(WingSync, 'wing_sync/status', sync, qos.STATUS)
    set_mode = node.create_client(SetMode, 'mode_manager/set_mode')
    ros_graph.spin()
    wait_for(lambda: odom.snapshot(), 60, what='sim/odom')
    request_hover(set_mode)
    t_req = stamp_s(odom.snapshot()[-1].header)
    wait_for(lambda: stamp_s(odom.snapshot()[-1].header) >= t_req + HOVER_S, 60 + 8 * HOVER_S,
             what=f'{HOVER_S:g} s of simulated flight')
    msgs = odom.snapshot()
    t = np.array([stamp_s(m.header) for m in msgs])
    z = np.array([m.pose.pose.position.z for m in msgs])
    quats = [(m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
              m.pose.pose.orientation.w) for m in msgs]
    tc, tilt = cycle_mean_tilt_deg(t, quats)
    flying = tc > t_req + SETTLE_S
    alt = z[t > t_req + SETTLE_S]
    print(f'\nfree flight over DDS: {len(msgs)} odometry samples, after {SETTLE_S:g} s: altitude '
          f'{alt.min():.3f}..{alt.max():.3f} m, cycle-mean tilt max {tilt[flying].max():.1f} deg, '
          f'median {np.median(tilt[flying]):.1f} deg')
    assert any(m.mode == FlightMode.HOVER and m.target_mode == FlightMode.HOVER for m in mode.snapshot())
    # off the cradle and flying: the body moved (the cradle holds it exactly still)
    assert np.ptp(z[t > t_req + SETTLE_S]) > 1e-4
    assert np.all(np.abs(alt - 1.0) < 0.05), (alt.min(), alt.max())
    assert np.all(tilt[flying] < 20.0), tilt[flying].max()
    locked = [m.locked for m in sync.snapshot() if stamp_s(m.header) > t_req + SETTLE_S]
    assert locked and np.mean(locked) > 0.9
    # a 90 deg heading, sent once: the robot turns while it keeps its altitude, upright
    turn = node.create_publisher(QuaternionStamped, 'control/attitude_setpoint', qos.COMMAND)
    sp = QuaternionStamped()
    sp.header.frame_id = 'odom'
    sp.quaternion.z, sp.quaternion.w = math.sin(math.pi / 4), math.cos(math.pi / 4)
    turn.publish(sp)
    t_turn = stamp_s(odom.snapshot()[-1].header)
    wait_for(lambda: stamp_s(odom.snapshot()[-1].header) >= t_turn + TURN_S, 60 + 8 * TURN_S,
             what=f'{TURN_S:g} s of the turn')
    msgs = [m for m in odom.snapshot() if stamp_s(m.header) >= t_turn]
    tt = np.array([stamp_s(m.header) for m in msgs])
    qs = [(m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
           m.pose.pose.orientation.w) for m in msgs]
    heading = np.array([heading_deg(q) for q in qs])
    _, tilt_turn = cycle_mean_tilt_deg(tt, qs)
    zt = np.array([m.pose.pose.position.z for m in msgs])
    print(f'turn: heading {heading[0]:.1f} -> {heading[-1]:.1f} deg in {TURN_S:g} s, cycle-mean tilt max '
          f'{tilt_turn.max():.1f} deg, altitude {zt.min():.3f}..{zt.max():.3f} m')
    assert heading[-1] > 60.0 and np.all(heading < 110.0), (heading[0], heading[-1], heading.max())
    assert np.all(np.abs(zt - 1.0) < 0.05) and np.all(tilt_turn < 20.0)
    codes = ros_graph.stop_processes()
    for label in GRAPH:
        assert codes[label] == 0, (label, codes[label], ros_graph.output(label)[-2000:])
