"""Closed-loop free flight through the whole graph over real DDS: free_flight.launch.xml (the
simulated body 1 m up in its launch cradle, attitude_controller, mode_manager, wing_sync,
dihedral_servo), HOVER requested through mode_manager/set_mode and then a 90 deg heading on
control/attitude_setpoint (once, as `ros2 topic pub --once` would), as a person would. (The
forward dash is flown in the harness, test_hover_manoeuvres: through the graph it crashed in
one of six runs, docs/flight_control.md.) The plant runs at a
quarter of real time (the launch file's default) with every node on its clock, and locked to
its actuator commands (config/sim_free_flight.yaml, lockstep.*): it waits for a late motor or
tilt command instead of flying on. (With another CPU-bound job on the machine the flight still
degrades: docs/flight_control.md, "Through the DDS graph".)

What it holds the graph to (docs/flight_control.md, "Through the DDS graph"): airborne off the
cradle, altitude within 5 cm, the cycle-averaged tilt and heading within 10 deg in hover
(measured 3.8 deg tilt; the must-show's 5 deg is held, deterministically, in the harness), the
PLL locked; the turn past 60 deg without overshooting 110 deg; clean exits.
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


def cycle_mean_attitude_deg(t, quats, period_s):
    """Tilt (of the body z axis from the vertical) and heading (of the body x axis) of the
    body axes averaged over one flapping period ``period_s`` (the flapping swings the body by
    tens of degrees within each stroke), deg. The odometry (100 Hz) is interpolated onto a 1 ms
    grid so that the mean spans exactly one period: a box of whole samples leaves part of the
    swing in the mean (with 0.1 s at the hover's 8 Hz, up to 8 deg of tilt that was not there)."""
    t = np.asarray(t, dtype=float)
    x, y, z, w = np.asarray(quats).T
    axes = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z),                          # body x
                     2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)  # body z
    grid = np.arange(t[0], t[-1], 1e-3)
    win = max(1, int(round(period_s / 1e-3)))
    kern = np.ones(win) / win
    mean = np.stack([np.convolve(np.interp(grid, t, axes[:, i]), kern, mode='valid') for i in range(5)], axis=1)
    bz = mean[:, 2:]
    tilt = np.degrees(np.arccos(np.clip(bz[:, 2] / np.linalg.norm(bz, axis=1), -1.0, 1.0)))
    heading = np.degrees(np.arctan2(mean[:, 1], mean[:, 0]))
    return grid[win // 2: win // 2 + len(tilt)], tilt, heading


def flapping_period_s(sync_msgs, t0, t1):
    """One flapping period from wing_sync's measured frequencies over [t0, t1], s."""
    f = [0.5 * (m.left_frequency_hz + m.right_frequency_hz) for m in sync_msgs if t0 <= stamp_s(m.header) <= t1]
    return 1.0 / float(np.median(f))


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
    period = flapping_period_s(sync.snapshot(), t_req + SETTLE_S, t[-1])
    tc, tilt, hdg = cycle_mean_attitude_deg(t, quats, period)
    flying = tc > t_req + SETTLE_S
    alt = z[t > t_req + SETTLE_S]
    print(f'\nfree flight over DDS: {len(msgs)} odometry samples, flapping period {1e3 * period:.1f} ms, '
          f'after {SETTLE_S:g} s: altitude '
          f'{alt.min():.3f}..{alt.max():.3f} m, cycle-mean tilt max {tilt[flying].max():.1f} deg, '
          f'median {np.median(tilt[flying]):.1f} deg, heading within {np.abs(hdg[flying]).max():.1f} deg')
    assert any(m.mode == FlightMode.HOVER and m.target_mode == FlightMode.HOVER for m in mode.snapshot())
    # off the cradle and flying: the body moved (the cradle holds it exactly still)
    assert np.ptp(z[t > t_req + SETTLE_S]) > 1e-4
    assert np.all(np.abs(alt - 1.0) < 0.05), (alt.min(), alt.max())
    # upright and on its heading (the must-show's 5 deg is held in the harness, test_hover_free_flight;
    # here a margin for the graph's run-to-run timing)
    assert np.all(tilt[flying] < 10.0), tilt[flying].max()
    assert np.all(np.abs(hdg[flying]) < 10.0), np.abs(hdg[flying]).max()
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
    _, tilt_turn, _ = cycle_mean_attitude_deg(tt, qs, period)
    zt = np.array([m.pose.pose.position.z for m in msgs])
    print(f'turn: heading {heading[0]:.1f} -> {heading[-1]:.1f} deg in {TURN_S:g} s, cycle-mean tilt max '
          f'{tilt_turn.max():.1f} deg, altitude {zt.min():.3f}..{zt.max():.3f} m')
    assert heading[-1] > 60.0 and np.all(heading < 110.0), (heading[0], heading[-1], heading.max())
    assert np.all(np.abs(zt - 1.0) < 0.05) and np.all(tilt_turn < 20.0)
    codes = ros_graph.stop_processes()
    for label in GRAPH:
        assert codes[label] == 0, (label, codes[label], ros_graph.output(label)[-2000:])
