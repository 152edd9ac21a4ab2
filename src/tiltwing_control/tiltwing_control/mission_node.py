"""mission: flies the paper's exemplary mission through the graph, as a person would from the CLI.

A client only: it calls ``mode_manager/set_mode``, publishes ``control/wrench_command`` and
``glide/dihedral_command``, sets the simulated wind through the sim node's ``wind_mps``
parameter (optional), and records ``flight_mode``, ``wing_sync/status``,
``wings/joint_states``, ``actuators/*``, ``sim/wing_wrench/*`` and ``sim/odom``. It prints a
progress line per phase and writes the report of ``tiltwing_control.mission`` (CSV, summary
table, PNG plots). Times are the graph's clock (``use_sim_time`` on the simulated plant).
``--mcap FILE`` also records every message it received and every command it sent into an
MCAP file (``tiltwing_common.mcap_record``; ``ros2 bag info FILE``, Foxglove).

    mission --out out/mission [--quick] [--glide-airspeed-mps 6] [--no-wind] [--timeout-s 600]
            [--mcap out/mission/mission.mcap]   (plus --ros-args ...)

Exit code 0 when every phase was accepted and reached its mode, 1 otherwise.
"""
from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from tiltwing_msgs.msg import FlightMode, WingSync
from tiltwing_msgs.srv import SetMode

from tiltwing_common import qos
from tiltwing_common.runtime import BackgroundSpinner, localhost_by_default

from . import mission as ms

COMMAND_PERIOD_S = 0.05     # wrench re-sent this often (wall): the mode manager's timeout is 0.3 s


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


class MissionClient(Node):
    def __init__(self, sim_node: str, recorder=None):
        super().__init__('mission')
        self.rec = ms.Record()
        self.bag = recorder
        self.lock = threading.Lock()
        self.mode = None
        self.demand = (0.0, 0.0, 0.0, 0.0)
        self.last_joint_wall = time.monotonic()
        for mtype, topic, cb, profile in (
                (FlightMode, 'flight_mode', self._on_mode, qos.STATUS),
                (WingSync, 'wing_sync/status', self._on_sync, qos.STATUS),
                (JointState, 'wings/joint_states', self._on_joints, qos.SENSOR),
                (Float64MultiArray, 'actuators/motor_command', self._on_motor, qos.COMMAND),
                (Float64MultiArray, 'actuators/tilt_command', self._on_tilt, qos.COMMAND),
                (WrenchStamped, 'sim/wing_wrench/left', lambda m: self._on_wrench(0, m), qos.SENSOR),
                (WrenchStamped, 'sim/wing_wrench/right', lambda m: self._on_wrench(1, m), qos.SENSOR),
                (Odometry, 'sim/odom', self._on_odom, qos.SENSOR)):
            self.create_subscription(mtype, topic, self._recorded(topic, cb), profile)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
        self.pub_dihedral = self.create_publisher(Float64MultiArray, 'glide/dihedral_command', qos.COMMAND)
        self.set_mode = self.create_client(SetMode, 'mode_manager/set_mode')
        self.sim_params = self.create_client(SetParameters, f'{sim_node}/set_parameters')
        self._wrench_half = [None, None]

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _bag(self, topic: str, msg) -> None:
        if self.bag is not None:
            self.bag.write(self.resolve_topic_name(topic), msg, self.get_clock().now().nanoseconds)

    def _recorded(self, topic: str, cb):
        if self.bag is None:
            return cb

        def recorded(msg):
            self._bag(topic, msg)
            cb(msg)
        return recorded

    # ------------------------------------------------------------------ recording
    def _on_mode(self, m: FlightMode):
        with self.lock:
            self.mode = (int(m.mode), int(m.target_mode))
            self.rec.mode_t.append(self.now_s())
            self.rec.mode.append(int(m.mode))
            self.rec.target.append(int(m.target_mode))

    def _on_sync(self, m: WingSync):
        with self.lock:
            self.rec.sync_t.append(_stamp(m) or self.now_s())
            self.rec.phase_error_rad.append(float(m.phase_error_rad))
            self.rec.locked.append(bool(m.locked))

    def _on_joints(self, m: JointState):
        self.last_joint_wall = time.monotonic()
        names = list(m.name)
        try:
            flap = (m.position[names.index('left_flap')], m.position[names.index('right_flap')])
            tilt = (m.position[names.index('left_tilt')], m.position[names.index('right_tilt')])
        except (ValueError, IndexError):
            return          # a per-wing driver's subset: the plots need both wings in one sample
        with self.lock:
            self.rec.joint_t.append(_stamp(m))
            self.rec.flap_rad.append(tuple(float(v) for v in flap))
            self.rec.tilt_rad.append(tuple(float(v) for v in tilt))

    def _on_motor(self, m: Float64MultiArray):
        if len(m.data) == 2:
            with self.lock:
                self.rec.motor_t.append(self.now_s())
                self.rec.motor.append((float(m.data[0]), float(m.data[1])))

    def _on_tilt(self, m: Float64MultiArray):
        if len(m.data) == 2:
            with self.lock:
                self.rec.tilt_cmd_t.append(self.now_s())
                self.rec.tilt_cmd_rad.append((float(m.data[0]), float(m.data[1])))

    def _on_wrench(self, side: int, m: WrenchStamped):
        f = m.wrench.force
        body = ms.unit_to_body((f.x, f.y, f.z), side)
        t = _stamp(m)
        with self.lock:
            self._wrench_half[side] = (t, body)
            other = self._wrench_half[1 - side]
            # The two units are published together each plant step: pair equal stamps.
            if other is not None and abs(other[0] - t) < 1e-9:
                left, right = (body, other[1]) if side == 0 else (other[1], body)
                self.rec.wrench_t.append(t)
                self.rec.force_body_n.append(tuple(float(v) for v in (*left, *right)))
                self._wrench_half = [None, None]

    def _on_odom(self, m: Odometry):
        p, q = m.pose.pose.position, m.pose.pose.orientation
        # body z axis in odom: third column of R(q); tilt = angle from the vertical
        zz = 1.0 - 2.0 * (q.x * q.x + q.y * q.y)
        with self.lock:
            self.rec.odom_t.append(_stamp(m))
            self.rec.position_m.append((float(p.x), float(p.y), float(p.z)))
            self.rec.tilt_from_level_rad.append(math.acos(max(-1.0, min(1.0, zz))))

    # ------------------------------------------------------------------ commands
    def send_wrench(self, w):
        msg = WrenchStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'base_link'
        msg.wrench.force.z, msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in w)
        self.pub_wrench.publish(msg)
        self._bag('control/wrench_command', msg)
        with self.lock:
            self.rec.demand_t.append(self.now_s())
            self.rec.demand.append(tuple(float(v) for v in w))

    def send_dihedral(self, d):
        msg = Float64MultiArray(data=[float(d[0]), float(d[1])])
        self.pub_dihedral.publish(msg)
        self._bag('glide/dihedral_command', msg)

    def request_mode(self, mode: int, timeout_s: float = 10.0):
        if not self.set_mode.wait_for_service(timeout_sec=timeout_s):
            return False, 'mode_manager/set_mode not available'
        fut = self.set_mode.call_async(SetMode.Request(mode=int(mode)))
        end = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        if not fut.done():
            return False, 'set_mode: no response'
        r = fut.result()
        return bool(r.accepted), str(r.reason)

    def set_wind(self, wind, timeout_s: float = 5.0) -> str:
        """Set the simulated free stream; returns '' or why it did not happen."""
        if not self.sim_params.wait_for_service(timeout_sec=timeout_s):
            return f'{self.sim_params.srv_name} not available (no simulated plant?)'
        req = SetParameters.Request(parameters=[ParameterMsg(
            name='wind_mps', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                  double_array_value=[float(v) for v in wind]))])
        fut = self.sim_params.call_async(req)
        end = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        if not fut.done():
            return 'set_parameters: no response'
        res = fut.result().results[0]
        return '' if res.successful else res.reason


def fly(node: MissionClient, plan, wind: bool, deadline: float, log=print):
    """Run the phases in order; returns (phase logs, notes)."""
    phases, notes = [], []
    for i, ph in enumerate(plan, 1):
        t0 = node.now_s()
        if ph.wind_mps is not None and wind:
            why = node.set_wind(ph.wind_mps)
            if why:
                notes.append(f'{ph.name}: wind not set: {why}')
        accepted, reason = node.request_mode(ph.mode)
        # A guard that is not met yet (e.g. no wing feedback right after start-up) is retried
        # within the phase timeout, as a person at the CLI would; other refusals end the mission.
        while not accepted and 'guard not met' in reason and node.now_s() - t0 < ph.timeout_s \
                and time.monotonic() < deadline:
            time.sleep(0.5)
            accepted, reason = node.request_mode(ph.mode)
        log(f'[{i}/{len(plan)}] {ph.name}: set_mode {ms.MODE_NAMES[ph.mode]} '
            f'{"accepted" if accepted else "refused"}: {reason}')
        reported = None
        last_send = 0.0
        while accepted and time.monotonic() < deadline:
            now = node.now_s()
            with node.lock:
                mode = node.mode
            if reported is None:
                if mode is not None and mode == (ph.mode, ph.mode):
                    reported = now
                    log(f'      {ms.MODE_NAMES[ph.mode]} reported after {now - t0:.2f} s; holding {ph.hold_s:.1f} s')
                elif now - t0 > ph.timeout_s:
                    break
            elif now - reported >= ph.hold_s:
                break
            if time.monotonic() - last_send >= COMMAND_PERIOD_S:
                w = ph.wrench_at(0.0 if reported is None else now - reported)
                node.send_wrench(w)
                if ph.dihedral_rad is not None:
                    node.send_dihedral(ph.dihedral_rad)
                last_send = time.monotonic()
            time.sleep(0.005)
        t1 = node.now_s()
        phases.append(ms.PhaseLog(ph.name, ph.mode, t0, reported, t1, accepted, reason))
        if not accepted or reported is None:
            why = reason if not accepted else (f'{ms.MODE_NAMES[ph.mode]} not reported within {ph.timeout_s:g} s'
                                               if time.monotonic() < deadline else 'out of wall time')
            notes.append(f'{ph.name}: stopped: {why}')
            log(f'      stopped: {why}')
            break
    return phases, notes


def main(argv=None):
    argv = sys.argv if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='out/mission', help='report folder')
    ap.add_argument('--quick', action='store_true', help='every hold shortened (the launch test)')
    ap.add_argument('--glide-airspeed-mps', type=float, default=6.0,
                    help="free stream of the glide (the paper's 6 m/s fan), set on the sim's wind_mps toward -x")
    ap.add_argument('--no-wind', action='store_true', help='do not touch the simulated wind (e.g. on hardware)')
    ap.add_argument('--sim-node', default='sim', help='name of the simulated plant node (its wind_mps parameter)')
    ap.add_argument('--timeout-s', type=float, default=600.0, help='give up after this much wall time')
    ap.add_argument('--plant-timeout-s', type=float, default=30.0,
                    help='give up if the plant sends no joint state for this long (wall time)')
    ap.add_argument('--mcap', default='none',
                    help="also record every message received and sent into this MCAP file ('none': no recording)")
    a = ap.parse_args(remove_ros_args(argv)[1:])
    if not (math.isfinite(a.glide_airspeed_mps) and 0.0 <= a.glide_airspeed_mps <= 30.0):
        ap.error(f'--glide-airspeed-mps = {a.glide_airspeed_mps} outside the allowed range [0, 30]')
    for name in ('timeout_s', 'plant_timeout_s'):
        v = getattr(a, name)
        if not (math.isfinite(v) and 0.0 < v <= 1e5):
            ap.error(f'--{name.replace("_", "-")} = {v} outside the allowed range (0, 100000]')
    plan = ms.paper_mission(quick=a.quick, glide_wind_mps=(-a.glide_airspeed_mps, 0.0, 0.0))
    out = Path(a.out)
    localhost_by_default()
    rclpy.init(args=argv)
    recorder = None
    if a.mcap and a.mcap != 'none':
        from tiltwing_common.mcap_record import McapRecorder
        recorder = McapRecorder(a.mcap)
    node = MissionClient(a.sim_node, recorder)
    phases, notes, error = [], [], None
    try:
        with BackgroundSpinner(node):
            # Wait for the graph: a latched flight mode and the plant's wing samples.
            end = time.monotonic() + a.plant_timeout_s
            while time.monotonic() < end and (node.mode is None or not node.rec.joint_t):
                time.sleep(0.05)
            if node.mode is None or not node.rec.joint_t:
                error = (f'no flight_mode / wings/joint_states within {a.plant_timeout_s:g} s: is the graph running '
                         '(ros2 launch tiltwing_control flight.launch.xml)?')
            else:
                phases, notes = fly(node, plan, not a.no_wind, time.monotonic() + a.timeout_s)
            node.send_wrench((0.0, 0.0, 0.0, 0.0))
            node.request_mode(ms.IDLE, timeout_s=2.0)
            if not a.no_wind and any(p.wind_mps for p in plan):
                node.set_wind((0.0, 0.0, 0.0), timeout_s=1.0)
            time.sleep(0.2)
    except KeyboardInterrupt:
        error = 'interrupted'
    finally:
        with node.lock:
            rec = node.rec.snapshot()
        node.destroy_node()
        rclpy.try_shutdown()
        if recorder is not None:
            recorder.close()
            print(f'recorded {recorder.count} messages to {recorder.path}')
    code = 0
    if error:
        print(f'mission: {error}', file=sys.stderr)
        code = 1
    if phases:
        for ph, log in zip(plan, phases):
            err = ms.dihedral_reached(rec, log, ph.dihedral_rad) if ph.dihedral_rad is not None else None
            if err is not None:
                notes.append(f'{ph.name}: dihedral {math.degrees(ph.dihedral_rad[0]):.1f} deg commanded, mean '
                             f'dihedral error {math.degrees(err[0]):.2f} / {math.degrees(err[1]):.2f} deg (left / right)')
        pos = np.asarray(rec.position_m, dtype=float)
        if pos.size and float(np.ptp(pos, axis=0).max()) < 1e-9:
            notes.append('the body did not move (plant_mode rig: the load cell holds it); attitude and '
                         'trajectory are those of the stand, the forces those of the load cell')
        files = ms.write_report(rec, phases, out, notes)
        print(ms.summary_markdown(ms.phase_summary(rec, phases), notes))
        print('wrote ' + ', '.join(str(p) for p in files))
        complete = len(phases) == len(plan) and all(p.accepted and p.reported_s is not None for p in phases)
        if not complete:
            code = 1
    return code


if __name__ == '__main__':
    sys.exit(main())
