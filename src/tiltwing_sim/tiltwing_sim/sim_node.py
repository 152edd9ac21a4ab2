"""sim_node: the simulated plant on the plant boundary of the graph contract.

ROS plumbing only; the physics is `tiltwing_sim.plant`. Subscribes the actuator
commands, steps the plant with a fixed integration step at the chosen real-time factor
(0 = as fast as possible), and publishes joint states, IMU, per-unit wrenches,
odometry and /clock, each stamped with the simulated time of the measurement.
Faults are injected through `fault_command` / `fault_schedule` (`tiltwing_sim.faults`,
docs/safety.md) and reported, as ground truth, on the sim-only diagnostics status
'sim: injected faults'.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray

from tiltwing_common import qos
from tiltwing_common.checks import InputError, RejectionThrottle, check_vector
from tiltwing_common.params import ParameterError, ParamSpec, declare, origin
from tiltwing_common.runtime import run_node

from . import faults as faults_mod
from .lockstep import CommandGate, GateConfig
from .params import SimParams, _walk
from .plant import Plant

SIDES = ('left', 'right')
TICK_BUDGET_S = 0.005   # wall time stepped per timer tick before the executor runs again
MAX_LAG_S = 0.05        # wall time the plant may fall behind the requested pace
# Physical parameters that may change while the plant runs; the rest are read at start-up.
RUNTIME_PHYSICAL = ('wind_mps',)
HALF_PI = 1.5707963267948966

# Parameters of the node itself; the physical parameters (`wing.*`, `motor.*`, ...) are
# declared from SimParams so there is one table of names, defaults and ranges.
NODE_PARAMS = [
    ParamSpec('real_time_factor', 1.0, 'simulated seconds per wall-clock second; 0 = as fast as possible',
              0.0, 100.0),
    ParamSpec('joint_state_rate_hz', 500.0, 'publish rate of wings/joint_states (simulated time), Hz',
              1.0, 10000.0, dynamic=False),
    ParamSpec('imu_rate_hz', 250.0, 'publish rate of imu/data, Hz', 1.0, 10000.0, dynamic=False),
    ParamSpec('wrench_rate_hz', 250.0, 'publish rate of sim/wing_wrench/{left,right}, Hz',
              1.0, 10000.0, dynamic=False),
    ParamSpec('odom_rate_hz', 100.0, 'publish rate of sim/odom, Hz', 1.0, 10000.0, dynamic=False),
    ParamSpec('clock_rate_hz', 250.0, 'publish rate of /clock, Hz (bounds the timer resolution of '
              'nodes on use_sim_time; each of them pays for every message)', 1.0, 10000.0, dynamic=False),
    ParamSpec('command_timeout_s', 0.5, 'stop the motors when no motor command arrived for this long '
              '(simulated time), s', 0.01, 60.0),
    ParamSpec('initial_height_m', 0.0, 'free flight: start with the body this high above the odom origin '
              '(0: the plant default, at the origin or resting on the landing gear), m', 0.0, 100.0,
              dynamic=False),
    ParamSpec('lockstep.enabled', False, 'hold the plant when a live actuator command stream falls behind '
              '(tiltwing_sim.lockstep): it waits for a late motor or tilt command instead of flying on', dynamic=False),
    ParamSpec('lockstep.max_lag_s', 0.006, 'lock-step: simulated time the plant may run past a command stream\'s '
              'due message (at least one /clock period), s', 0.0, 1.0, dynamic=False),
    ParamSpec('lockstep.stream_timeout_s', 1.0, 'lock-step: a command stream silent for this long (wall time) '
              'no longer holds the plant, s', 0.001, 3600.0, dynamic=False),
    ParamSpec('odom_frame', 'odom', 'frame of sim/odom', dynamic=False),
    ParamSpec('base_frame', 'base_link', 'body frame (REP-103)', dynamic=False),
]


# Fault injection (tiltwing_sim.faults; docs/safety.md). A separate table: simulation-only
# test hooks, documented in docs/safety.md beside the faults they inject.
FAULT_PARAMS = [
    ParamSpec('fault_command', '', 'inject or clear a fault now: kind:side[:value][/duration_s] or '
              'clear[:kind[:side]] (kinds: ' + ', '.join(faults_mod.KINDS) + '); refused with the reason '
              'if malformed; the value stays set (set it again to repeat)'),
    ParamSpec('fault_schedule', '', 'faults at simulated times from start: kind:side[:value][/duration_s]@start_s;'
              ' ... (same syntax)', dynamic=False),
]


def physical_param_specs():
    """ROS parameter specs mirroring SimParams' flat table (names, defaults, ranges, units)."""
    specs = []
    for key, val, unit, lo, hi, choices, doc in _walk(SimParams(), ''):
        default = list(val) if isinstance(val, tuple) else val
        specs.append(ParamSpec(key, default, f'{doc} [{unit}]', lo, hi,
                               choices=choices, dynamic=key in RUNTIME_PHYSICAL))
    return specs


class SimNode(Node):
    def __init__(self):
        super().__init__('sim')
        phys_specs = physical_param_specs()
        self._phys_names = [s.name for s in phys_specs]
        self.faults = None
        self.p = declare(self, NODE_PARAMS + FAULT_PARAMS + phys_specs, on_change=self._on_change)
        self.plant = Plant(SimParams.from_flat({k: self.p[k] for k in self._phys_names}))
        self.dt_s = self.plant.params.dt_s
        if self.p['initial_height_m'] > 0.0:
            # in the air, e.g. held by the launch cradle (the free-flight harness starts 1 m up)
            self.plant.reset(position_m=(0.0, 0.0, float(self.p['initial_height_m'])))
        try:
            self._fault_schedule = faults_mod.parse_schedule(self.p['fault_schedule'])
        except ValueError as exc:
            raise ParameterError(f"sim: parameter 'fault_schedule' (from {origin(self, 'fault_schedule')}): "
                                 f"{exc}") from None
        self.faults = faults_mod.FaultInjector(seed=int(self.p.get('seed', 0)))
        self._faults_reported = ()
        if self.p['fault_command']:
            reason = self._on_change({'fault_command': self.p['fault_command']})
            if reason:
                raise ParameterError(f"sim: parameter 'fault_command' (from {origin(self, 'fault_command')}): "
                                 f"{reason}")

        self.motor_cmd = [0.0, 0.0]
        self.tilt_cmd_rad = [0.0, 0.0]
        self.last_motor_cmd_s = None
        self.timed_out = False
        self.rejections = RejectionThrottle(period_s=1.0)

        self.create_subscription(Float64MultiArray, 'actuators/motor_command', self._on_motor, qos.COMMAND)
        self.create_subscription(Float64MultiArray, 'actuators/tilt_command', self._on_tilt, qos.COMMAND)
        self.pub_js = self.create_publisher(JointState, 'wings/joint_states', qos.SENSOR)
        self.pub_imu = self.create_publisher(Imu, 'imu/data', qos.SENSOR)
        self.pub_wrench = [self.create_publisher(WrenchStamped, f'sim/wing_wrench/{s}', qos.SENSOR)
                           for s in SIDES]
        self.pub_odom = self.create_publisher(Odometry, 'sim/odom', qos.SENSOR)
        self.pub_clock = self.create_publisher(ClockMsg, '/clock', 10)
        # Absolute, as diagnostic_updater does: the aggregator listens on /diagnostics.
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)

        # Each stream publishes every `n` integration steps; a rate the step cannot give is
        # refused rather than silently changed.
        self._every = {}
        for k in ('joint_state_rate_hz', 'imu_rate_hz', 'wrench_rate_hz', 'odom_rate_hz', 'clock_rate_hz'):
            n = 1.0 / (self.p[k] * self.dt_s)
            if n < 1.0 - 1e-9 or abs(n - round(n)) > 1e-6:
                raise ParameterError(
                    f"sim: parameter '{k}' = {self.p[k]:g} Hz is not 1/(N dt_s) for a whole N >= 1 "
                    f"(dt_s = {self.dt_s:g} s): allowed e.g. {1 / self.dt_s:g}, {0.5 / self.dt_s:g}, "
                    f"{0.25 / self.dt_s:g}, {0.2 / self.dt_s:g} Hz (from {origin(self, k)})")
            self._every[k] = round(n)
        self.gate = None
        if self.p['lockstep.enabled']:
            clock_period = 1.0 / self.p['clock_rate_hz']
            if self.p['lockstep.max_lag_s'] < clock_period:
                raise ParameterError(
                    f"sim: parameter 'lockstep.max_lag_s' = {self.p['lockstep.max_lag_s']:g} s is shorter than one "
                    f"/clock period ({clock_period:g} s): the nodes' timers could never reach a due command; allowed "
                    f"[{clock_period:g}, 1.0] (from {origin(self, 'lockstep.max_lag_s')})")
            self.gate = CommandGate(('motor', 'tilt'), GateConfig(
                max_lag_s=self.p['lockstep.max_lag_s'], stream_timeout_s=self.p['lockstep.stream_timeout_s']))
        self.held_wall_s = 0.0                 # wall time the lock-step held the plant
        self._held_since = None
        self._step_count = 0
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self._stats_wall = time.monotonic()
        self._stats_sim = 0.0
        self.achieved_rtf = 0.0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        # The stepping timer runs on wall time: this node is the source of /clock.
        self.create_timer(0.002, self._tick, clock=steady)
        self.create_timer(1.0, self._diagnostics, clock=steady)
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true, but this node is the source of /clock: '
                                      'its pacing runs on wall time regardless')
        self.get_logger().info(
            f"plant_mode={self.plant.params.plant_mode} motor_model={self.plant.params.motor_model} "
            f"dt={self.dt_s * 1e3:.3g} ms real_time_factor={self.p['real_time_factor']}")

    # -- parameters -------------------------------------------------------------------
    def _on_change(self, changed):
        if 'fault_command' in changed and changed['fault_command'] and self.faults is not None:
            try:
                what = self.faults.command(changed['fault_command'], self.plant.time_s)
            except ValueError as exc:
                return str(exc)
            self.get_logger().warning(f"fault_command '{changed['fault_command']}': {what}")
        if 'real_time_factor' in changed:
            self._wall0, self._sim0 = time.monotonic(), self.plant.time_s
        if 'wind_mps' in changed:
            try:
                self.plant.wind_mps = changed['wind_mps']
            except ValueError as exc:
                return str(exc)
        return None

    # -- commands ---------------------------------------------------------------------
    def _reject(self, exc: InputError, topic: str):
        if self.rejections.should_log(topic, exc.field):
            self.get_logger().warning(f'{topic}: rejected ({exc}); keeping the previous command')

    def _on_motor(self, msg: Float64MultiArray):
        if self.gate is not None:               # a refused command still shows the node keeps up
            self.gate.arrived('motor', self.plant.time_s, time.monotonic())
        try:
            cmd = check_vector(msg.data, 'data', 2, -1.0, 1.0, names=SIDES)
        except InputError as exc:
            return self._reject(exc, 'actuators/motor_command')
        self.motor_cmd = [float(cmd[0]), float(cmd[1])]
        self.last_motor_cmd_s = self.plant.time_s
        if self.timed_out:
            self.get_logger().info('motor commands resumed')
            self.timed_out = False

    def _on_tilt(self, msg: Float64MultiArray):
        if self.gate is not None:
            self.gate.arrived('tilt', self.plant.time_s, time.monotonic())
        try:
            cmd = check_vector(msg.data, 'data', 2, -HALF_PI, HALF_PI, names=SIDES)
        except InputError as exc:
            return self._reject(exc, 'actuators/tilt_command')
        self.tilt_cmd_rad = [float(cmd[0]), float(cmd[1])]

    # -- stepping ---------------------------------------------------------------------
    def _tick(self):
        # Step for at most TICK_BUDGET_S of wall time, then return to the executor so that
        # commands are taken in promptly whatever real-time factor is asked for.
        rtf = self.p['real_time_factor']
        now = time.monotonic()
        deadline = now + TICK_BUDGET_S
        if rtf > 0.0:
            target = self._sim0 + rtf * (now - self._wall0)
            if target - self.plant.time_s > rtf * MAX_LAG_S:
                # Cannot keep up: re-anchor instead of spiralling (achieved RTF in diagnostics).
                self._sim0, self._wall0 = self.plant.time_s, now
                target = self.plant.time_s + self.dt_s
        else:
            target = float('inf')  # as fast as possible
        while self.plant.time_s + 0.5 * self.dt_s < target and time.monotonic() < deadline:
            if self.gate is not None and self.gate.holding(self.plant.time_s + self.dt_s, time.monotonic()):
                # wait for the graph; then go on at the requested pace, not in a catch-up burst
                wall = time.monotonic()
                if self._held_since is None:
                    self._held_since = wall
                self._sim0, self._wall0 = self.plant.time_s, wall
                return
            if self._held_since is not None:
                self.held_wall_s += time.monotonic() - self._held_since
                self._held_since = None
            self._step()

    def _step(self):
        timeout = self.p['command_timeout_s']
        if self.last_motor_cmd_s is not None and not self.timed_out \
                and self.plant.time_s - self.last_motor_cmd_s > timeout:
            self.timed_out = True
            self.motor_cmd = [0.0, 0.0]
            self.get_logger().warning(f'no motor command for {timeout} s: motors stopped')
        t = self.plant.time_s
        motor, tilt = self.motor_cmd, self.tilt_cmd_rad
        while self._fault_schedule and self._fault_schedule[0].start_s <= t:
            f = self._fault_schedule.pop(0)
            self.faults.add([f])
            self.get_logger().warning(f'scheduled fault: {f.describe()}')
        if self.faults.faults:
            motor = self.faults.apply_motor(motor, t)
            true_tilt = self.plant.output(detail=False).tilt_rad if self.faults.needs_true_tilt(t) else None
            tilt = self.faults.apply_tilt(tilt, t, self.dt_s, true_tilt)
        self.plant.step(motor, tilt)
        self._step_count += 1
        n = self._step_count
        e = self._every
        due = [k for k in ('joint_state_rate_hz', 'wrench_rate_hz', 'imu_rate_hz', 'odom_rate_hz')
               if n % e[k] == 0]
        clock_due = n % e['clock_rate_hz'] == 0
        if not due and not clock_due:
            return
        stamp = Time(seconds=self.plant.time_s).to_msg()
        if clock_due:
            self.pub_clock.publish(ClockMsg(clock=stamp))
        if not due:
            return
        out = self.plant.output(detail=False)  # only what the streams carry; built when one is due
        if 'joint_state_rate_hz' in due:
            self._publish_joint_states(out, stamp)
        if 'wrench_rate_hz' in due:
            self._publish_wrenches(out, stamp)
        if 'imu_rate_hz' in due:
            self._publish_imu(out, stamp)
        if 'odom_rate_hz' in due:
            self._publish_odom(out, stamp)

    def _publish_joint_states(self, out, stamp):
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = self.p['base_frame']
        fm, tm = out.flap_measured_rad, out.tilt_measured_rad
        fr, tr = out.flap_rate_rad_s, out.tilt_rate_rad_s
        if not self.faults.faults:
            js.name = ['left_flap', 'right_flap', 'left_tilt', 'right_tilt']
            js.position = [float(fm[0]), float(fm[1]), float(tm[0]), float(tm[1])]
            js.velocity = [float(v) for v in (fr[0], fr[1], tr[0], tr[1])]
        else:
            # A faulty wing-angle sensor: its joint is left out (a subset is allowed) or altered.
            t = self.plant.time_s
            names, pos, vel = [], [], []
            for k, side in enumerate(SIDES):
                m = self.faults.apply_flap(k, float(fm[k]), float(fr[k]), t)
                if m is not None:
                    names.append(f'{side}_flap')
                    pos.append(float(m[0]))
                    vel.append(float(m[1]))
            js.name = names + ['left_tilt', 'right_tilt']
            js.position = pos + [float(tm[0]), float(tm[1])]
            js.velocity = vel + [float(tr[0]), float(tr[1])]
        self.pub_js.publish(js)
        sig = (self.faults.version, tuple(self.faults.active(self.plant.time_s))) if self.faults.faults else ()
        if sig != self._faults_reported:
            # at once (not only at 1 Hz), so observers can correlate onset and end with what they see
            self._faults_reported = sig
            self._publish_diagnostics()

    def _publish_wrenches(self, out, stamp):
        for i, side in enumerate(SIDES):
            w = WrenchStamped()
            w.header.stamp = stamp
            w.header.frame_id = f'{side}_unit'
            f, t = out.aero_force_unit_n[i], out.aero_torque_unit_nm[i]
            w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = float(f[0]), float(f[1]), float(f[2])
            w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = float(t[0]), float(t[1]), float(t[2])
            self.pub_wrench[i].publish(w)

    def _publish_imu(self, out, stamp):
        m = Imu()
        m.header.stamp = stamp
        m.header.frame_id = self.p['base_frame']
        qx, qy, qz, qw = (float(v) for v in out.orientation_xyzw)
        m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z = qw, qx, qy, qz
        wx, wy, wz = (float(v) for v in out.imu_angular_velocity_rad_s)
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = wx, wy, wz
        ax, ay, az = (float(v) for v in out.imu_specific_force_mps2)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = ax, ay, az
        self.pub_imu.publish(m)

    def _publish_odom(self, out, stamp):
        m = Odometry()
        m.header.stamp = stamp
        m.header.frame_id = self.p['odom_frame']
        m.child_frame_id = self.p['base_frame']
        px, py, pz = (float(v) for v in out.position_m)
        m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = px, py, pz
        qx, qy, qz, qw = (float(v) for v in out.orientation_xyzw)
        o = m.pose.pose.orientation
        o.w, o.x, o.y, o.z = qw, qx, qy, qz
        # nav_msgs: the twist is expressed in child_frame_id (base_link).
        vx, vy, vz = (float(v) for v in out.velocity_body_mps)
        m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = vx, vy, vz
        wx, wy, wz = (float(v) for v in out.angular_velocity_body_rad_s)
        m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z = wx, wy, wz
        self.pub_odom.publish(m)

    def _fault_status(self):
        """Sim-only: the faults the simulator injects (ground truth, not a detection)."""
        t = self.plant.time_s
        active = self.faults.active(t)
        st = DiagnosticStatus(name='sim: injected faults', hardware_id='tiltwing_sim')
        st.level = DiagnosticStatus.WARN if active else DiagnosticStatus.OK
        st.message = '; '.join(f.describe() for f in active) if active else 'none'
        st.values = [KeyValue(key='active', value=str(len(active)))]
        st.values += [KeyValue(key=f'{f.kind}.{f.side}', value=f.describe()) for f in active]
        pending = len(self._fault_schedule) + len(self.faults.faults) - len(active)
        st.values.append(KeyValue(key='pending_or_ended', value=str(pending)))
        return st

    def _publish_diagnostics(self):
        arr = DiagnosticArray()
        arr.header.stamp = Time(seconds=self.plant.time_s).to_msg()
        arr.status = [self._plant_status(), self._fault_status()]
        self.pub_diag.publish(arr)

    def _diagnostics(self):
        now = time.monotonic()
        wall = now - self._stats_wall
        if wall > 0:
            self.achieved_rtf = (self.plant.time_s - self._stats_sim) / wall
        self._stats_wall, self._stats_sim = now, self.plant.time_s
        self._publish_diagnostics()

    def _plant_status(self):
        st = DiagnosticStatus(name='sim: plant', hardware_id='tiltwing_sim')
        st.level = DiagnosticStatus.WARN if self.timed_out else DiagnosticStatus.OK
        st.message = 'motor command timeout: motors stopped' if self.timed_out else 'running'
        st.values = [KeyValue(key='sim_time_s', value=f'{self.plant.time_s:.3f}'),
                     KeyValue(key='achieved_real_time_factor', value=f'{self.achieved_rtf:.2f}'),
                     KeyValue(key='requested_real_time_factor', value=f"{self.p['real_time_factor']}"),
                     KeyValue(key='rejected_commands', value=str(self.rejections.total)),
                     KeyValue(key='lockstep_held_wall_s',
                              value=f'{self.held_wall_s:.3f}' if self.gate is not None else 'off')]
        return st


def main(args=None):
    raise SystemExit(run_node(SimNode, args))


if __name__ == '__main__':
    main()
