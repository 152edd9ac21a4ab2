"""/clock jumping backwards and stalling, hand-published, against the sim-independent nodes.

wing_sync, mode_manager, dihedral_servo, attitude_controller and actuator_output run with
use_sim_time; this test is the only source of /clock and of their inputs (flapping wing
angles in phase, IMU, odometry; the wrench demand is the attitude controller's), stamped with the simulated time it
publishes. The clock runs, jumps back 3 s, runs, stalls, runs again. Every number any of
the nodes publishes must stay finite, every process must stay alive, and each node must
still be publishing after the clock resumes.
"""
import math
import threading
import time

import pytest

from robustness.robust_util import Recorder, exe, share
from rostest_util import wait_for

pytestmark = pytest.mark.ros

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from tiltwing_msgs.msg import FlightMode, WingSync  # noqa: E402
from tiltwing_msgs.srv import SetMode  # noqa: E402
from tiltwing_common import qos  # noqa: E402

STEP_S = 0.004            # simulated time per /clock message
SPEEDUP = 2.0             # simulated seconds per wall second (about)
FLAP_HZ = 9.0
AMP = math.radians(90.0)


def tmsg(t):
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nsec)


def numbers(msg):
    """Every float field of a message, recursively (sequences included)."""
    if isinstance(msg, float):
        yield msg
    elif hasattr(msg, 'get_fields_and_field_types'):
        for f in msg.get_fields_and_field_types():
            yield from numbers(getattr(msg, f))
    elif isinstance(msg, (list, tuple)) or hasattr(msg, 'tolist'):
        for v in list(msg):
            yield from numbers(v)


class Feeder:
    """Publishes /clock and the nodes' inputs at the simulated time `t` (wall-paced)."""

    def __init__(self, node):
        self.clock = node.create_publisher(Clock, '/clock', 10)
        self.js = node.create_publisher(JointState, 'wings/joint_states', qos.SENSOR)
        self.imu = node.create_publisher(Imu, 'imu/data', qos.SENSOR)
        self.odom = node.create_publisher(Odometry, 'sim/odom', qos.SENSOR)
        self.t = 1.0
        self.n = 0

    def tick(self, inputs=True):
        self.clock.publish(Clock(clock=tmsg(self.t)))
        self.n += 1
        if not inputs:
            return
        stamp = tmsg(self.t)
        phi = AMP * math.sin(2 * math.pi * FLAP_HZ * self.t)
        vel = AMP * 2 * math.pi * FLAP_HZ * math.cos(2 * math.pi * FLAP_HZ * self.t)
        js = JointState(name=['left_flap', 'right_flap', 'left_tilt', 'right_tilt'],
                        position=[phi, phi, 0.0, 0.0], velocity=[vel, vel, 0.0, 0.0])
        js.header.stamp = stamp
        self.js.publish(js)
        if self.n % 4 == 0:
            imu = Imu()
            imu.header.stamp, imu.header.frame_id = stamp, 'base_link'
            imu.orientation.w = 1.0
            imu.linear_acceleration.z = 9.81
            self.imu.publish(imu)
            od = Odometry()
            od.header.stamp, od.header.frame_id, od.child_frame_id = stamp, 'odom', 'base_link'
            od.pose.pose.orientation.w = 1.0
            od.pose.pose.position.z = 0.5
            self.odom.publish(od)

    def run(self, sim_s, inputs=True):
        """Advance the clock by sim_s at (about) real time."""
        end = self.t + sim_s
        while self.t < end - 1e-9:
            self.t += STEP_S
            self.tick(inputs)
            time.sleep(STEP_S / SPEEDUP)

    def stall(self, wall_s):
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            self.tick(inputs=False)     # the same /clock, again and again
            time.sleep(STEP_S / SPEEDUP)


@pytest.fixture(scope='module')
def scenario(tmp_path_factory):
    """Run the clock scenario once; the tests below read what it recorded."""
    from rostest_util import RosGraph
    from tiltwing_common.processes import private_domain
    with private_domain() as domain:
        g = RosGraph(domain, tmp_path_factory.mktemp('clock'))
        try:
            yield _run(g)
        finally:
            g.close()


def _run(g):
    ctl = share('tiltwing_control')
    for name in ('wing_sync', 'mode_manager', 'dihedral_servo'):
        g.run(name, exe('tiltwing_control', name) + [
            '--ros-args', '--params-file', f'{ctl}/config/control.yaml',
            '--params-file', f'{ctl}/config/control_sim.yaml'])
    g.run('attitude_controller', exe('tiltwing_control', 'attitude_controller') + [
        '--ros-args', '--params-file', f'{ctl}/config/control_attitude.yaml',
        '--params-file', f'{ctl}/config/control_sim.yaml'])
    g.run('actuator_output', exe('tiltwing_hal', 'actuator_output') + [
        '--ros-args', '--params-file', f"{share('tiltwing_hal')}/config/hal_actuator_output.yaml",
        '-p', 'bus:=emulated', '-p', 'use_sim_time:=true', '-p', 'arm_time_s:=0.2'])
    node = g.node('clock_feeder')
    topics = {
        'actuators/motor_command': (Float64MultiArray, qos.COMMAND),
        'actuators/tilt_command': (Float64MultiArray, qos.COMMAND),
        'control/motor_demand': (Float64MultiArray, qos.COMMAND),
        'glide/servo_motor_command': (Float64MultiArray, qos.COMMAND),
        'control/unallocated_wrench': (WrenchStamped, qos.COMMAND),
        'wing_sync/status': (WingSync, qos.STATUS),
        'flight_mode': (FlightMode, qos.STATUS),
        '/diagnostics': (DiagnosticArray, 50),
    }
    rec = {k: Recorder() for k in topics}
    for k, (typ, q) in topics.items():
        node.create_subscription(typ, k, rec[k], q)
    att_out = Recorder()   # the attitude controller's wrench demand
    node.create_subscription(WrenchStamped, 'control/wrench_command', att_out, qos.COMMAND)
    set_mode = node.create_client(SetMode, 'mode_manager/set_mode')
    feed = Feeder(node)
    g.spin()
    assert set_mode.wait_for_service(timeout_sec=60.0)
    wait_for(lambda: all(p.returncode is None for p in g.group.procs) and feed.clock.get_subscription_count() >= 5,
             60, what='all five nodes subscribed to /clock')
    feed.run(1.0)
    fut = set_mode.call_async(SetMode.Request(mode=FlightMode.HOVER))
    feed.run(2.0)                          # spin-up, PLL lock, HOVER; t = 4.0
    hover = fut.done() and fut.result().accepted
    before = att_out.snapshot()
    for r in list(rec.values()) + [att_out]:
        r.clear()
    feed.t -= 3.0                          # backwards: t = 1.0
    feed.run(1.0)
    feed.stall(1.0)                        # stalled at t = 2.0
    t_resume = feed.t
    feed.run(0.5)                          # and running again
    fut = set_mode.call_async(SetMode.Request(mode=FlightMode.HOVER))   # the operator re-engages
    feed.run(2.0)
    rehover = fut.done() and fut.result().accepted
    rehover_reason = fut.result().reason if fut.done() else 'no answer within 2 s'
    wait_for(lambda: rec['wing_sync/status'].snapshot(), 10, what='wing_sync/status after the jumps')
    res = dict(g=g, rec=rec, att_out=att_out, before=before, hover=hover, t_resume=t_resume,
               rehover=rehover, rehover_reason=rehover_reason,
               logs={p.label: p.output() for p in g.group.procs},
               dead=[(p.label, p.returncode, p.output()[-2500:]) for p in g.group.procs if p.returncode is not None])
    return res


def peak(msgs):
    return max((max(abs(m.wrench.force.z), 100 * abs(m.wrench.torque.x), 100 * abs(m.wrench.torque.y),
                    100 * abs(m.wrench.torque.z)) for m in msgs), default=0.0)


def test_clock_jumping_back_and_stalling_gives_no_nan_and_no_crash(scenario):
    rec, att_out, t_resume, hover = scenario['rec'], scenario['att_out'], scenario['t_resume'], scenario['hover']
    # nobody died
    assert not scenario['dead'], scenario['dead']
    # nothing non-finite anywhere
    for topic, r in list(rec.items()) + [('control/wrench_command', att_out)]:
        for m in r.snapshot():
            if topic == '/diagnostics':
                for st in m.status:
                    for kv in st.values:
                        try:
                            v = float(kv.value)
                        except ValueError:
                            continue
                        # only actuator_output runs here; its keys are all finite numbers
                        assert math.isfinite(v), (st.name, kv.key, kv.value)
            else:
                bad = [v for v in numbers(m) if not math.isfinite(v)]
                assert not bad, (topic, m)
    # still working after the clock resumed: stamped status past the resume point
    after = [m for m in rec['wing_sync/status'].snapshot()
             if m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec > t_resume]
    assert after, 'wing_sync stopped publishing after the clock resumed'
    assert any('actuator_output' in st.name for m in rec['/diagnostics'].snapshot() for st in m.status)
    print(f'\npeak wrench before {peak(scenario["before"]):.4g}, after the jumps {peak(att_out.snapshot()):.4g}')
    print(f'HOVER accepted before the jump: {hover}; messages after the jump: '
          + ', '.join(f'{k}={len(r.snapshot())}' for k, r in rec.items())
          + f', control/wrench_command={len(att_out.snapshot())}; flight_mode after: '
          + str([(m.mode, m.target_mode) for m in rec['flight_mode'].snapshot()]))


def test_the_defined_response_a_restart_in_idle_then_hover_again(scenario):
    """A backwards jump is treated as a simulation restart: the mode manager restarts in IDLE
    (so no stale hover thrust is held), the attitude controller resets, both say why, and
    HOVER can be entered again once the clock runs."""
    assert scenario['hover'], 'HOVER was not reached before the jump'
    assert peak(scenario['before']) > 0.1                          # hover thrust before the jump
    modes = [(m.mode, m.target_mode) for m in scenario['rec']['flight_mode'].snapshot()]
    assert modes and modes[0] == (FlightMode.IDLE, FlightMode.IDLE), modes
    logs = scenario['logs']
    assert 'clock went backwards' in logs['mode_manager'] and 'restarts in IDLE' in logs['mode_manager']
    assert 'clock went backwards' in logs['attitude_controller']
    assert scenario['rehover'], f"HOVER refused after the clock resumed: {scenario['rehover_reason']}"
    assert modes[-1][0] == FlightMode.HOVER, modes
    assert peak(scenario['att_out'].snapshot()[-50:]) > 0.1, 'no thrust demand in HOVER after the restart'
