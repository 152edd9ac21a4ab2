"""mode_manager: flight modes and the per-mode mixers (ROS plumbing only: `modes`, `mixers`).

* service ``mode_manager/set_mode`` (tiltwing_msgs/SetMode): accepted or refused with the
  reason (unknown mode, not allowed from here, guard not met);
* ``flight_mode`` (tiltwing_msgs/FlightMode, transient-local): mode and target mode;
* ``control/wrench_command`` (WrenchStamped: force.z N, torque N m, REP-103) -> the active
  (blended) mixer -> ``actuators/tilt_command`` [left, right] rad and the motor demand
  ``control/motor_demand`` [left, right] that ``wing_sync`` trims into
  ``actuators/motor_command``; ``control/sync_enable`` tells it whether to trim;
* ``control/unallocated_wrench`` (WrenchStamped): the part of the demand the actuators could
  not produce (saturation, rate limits, priorities);
* in GLIDE the motors belong to the dihedral servo: ``glide/servo_enable`` (Bool) hands them
  over and its ``glide/servo_motor_command`` is forwarded as the motor demand.

Guards read ``wings/joint_states`` (fresh feedback of both wings, wings stopped) and
``wing_sync/status`` (PLL lock). With stale inputs in flight the core's safe behaviour
applies (``modes.py``: thrust only at the trim in HOVER, back to HOVER from DIRECTIONAL,
motors off in GLIDE); the reason is published on ``/diagnostics`` (name ``mode_manager``,
WARN while degraded) at 1 Hz and whenever it changes.

The tilt-servo monitor (``servo_monitor.py``) compares ``left_tilt``/``right_tilt`` of
``wings/joint_states`` with the published tilt commands; a stuck or slow servo is logged
once, reported on ``/diagnostics`` (``tilt_servo_left: stuck``, ERROR; ``slow``: WARN) and
pinned at its measured angle in the mixer (``Mixer.allocate(pinned=...)``) until a probe
shows it follows again.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from tiltwing_msgs.msg import FlightMode, WingSync
from tiltwing_msgs.srv import SetMode

from tiltwing_common import qos
from tiltwing_common.checks import InputError, check_scalar, check_vector
from tiltwing_common.params import ParameterError, ParamSpec, declare
from tiltwing_common.runtime import run_node

from .config import MODE_MANAGER, mode_manager_configs, servo_monitor_config
from .mixers import Mixer
from .modes import DIRECTIONAL, MODE_NAMES, ModeInputs, ModeMachine, mode_name
from .servo_monitor import OK, SIDES, STUCK, TiltServoMonitor, TimeWentBack
from .ros_util import Rejections, joint_samples, now_s, param_specs, stamp_s

NODE_PARAMS = [
    ParamSpec('control_rate_hz', 100.0, 'fill-in mixer rate without wrench demands (each demand is mixed at once), Hz', 1.0, 2000.0, dynamic=False),
    ParamSpec('wrench_timeout_s', 0.3, 'a wrench demand older than this is replaced by the default demand, s',
              0.001, 60.0),
    ParamSpec('default_thrust_n', 0.294, 'thrust demand (N) without a fresh wrench command (moments 0); '
              'default: the weight of the 30 g robot', 0.0, 5.0),
    ParamSpec('feedback_timeout_s', 0.1, 'wing angles older than this: no feedback (guards), s', 0.001, 10.0),
    ParamSpec('wing_stopped_rate_rad_s', 0.5, 'a wing slower than this counts as stopped, rad/s', 0.0, 100.0),
    ParamSpec('sync_status_timeout_s', 0.5, 'a wing_sync status older than this counts as not locked, s',
              0.001, 60.0),
    ParamSpec('servo_command_timeout_s', 0.2, 'servo motor commands older than this are replaced by zero, s',
              0.001, 60.0),
    ParamSpec('frame_id', 'base_link', 'frame of the wrench topics', dynamic=False),
]
JOINTS = ('left_flap', 'right_flap')
TILT_JOINTS = ('left_tilt', 'right_tilt')
WRENCH_FIELDS = ('force.z', 'torque.x', 'torque.y', 'torque.z')



def all_params():
    """Every parameter this node declares (docs/interfaces.md is generated from this)."""
    return NODE_PARAMS + param_specs(MODE_MANAGER)

class ModeManagerNode(Node):
    # Mix each wrench demand when it arrives: a timer would add its phase (up to one period)
    # to the wrench-to-actuator latency (docs/performance.md). The timer then only runs the
    # mode machine and mixer when no demand came in since its last tick. False restores the
    # timer-only design (the performance suite measures both).
    MIX_ON_WRENCH = True

    def __init__(self):
        super().__init__('mode_manager')
        self.p = declare(self, all_params(), on_change=self._on_change)
        try:
            mixer_cfg, mode_cfg = mode_manager_configs(self.p)
            monitor_cfg = servo_monitor_config(self.p)
        except ValueError as exc:
            raise ParameterError(f'{self.get_name()}: {exc}') from None
        self.mixer = Mixer(mixer_cfg)
        self.monitor = TiltServoMonitor(monitor_cfg)
        self.tilt_t = [None, None]        # receipt time of the last tilt sample per side
        self.tilt_toward = (0.0, 0.0)     # the mixer's trim tilts: where a probe moves a pin
        self.published_servo_states = None
        t0 = now_s(self)
        self.machine = ModeMachine(mode_cfg, t_s=max(t0, 0.0))
        self.mixer.reset([0.0, 0.0, 0.0, 0.0], max(t0, 0.0))
        self.reject = Rejections(self)
        self.wrench = None
        self.wrench_t = None
        self.wrench_accepted = 0          # counted so a client can tell a lost command from a refused one
        self._wrench_fallback = True      # no stream yet: the default demand, nothing to announce
        self.feedback_t = [None, None]
        self.phi = [None, None]          # (t, phi) of the last sample per wing
        self.speed = [math.inf, math.inf]
        self.sync_locked = False
        self.sync_t = None
        self.servo_cmd = [0.0, 0.0]
        self.servo_t = None
        self.published_mode = None
        self.published_degraded = None
        self.last_state = None
        self._wrench_controlled = False

        self.create_subscription(WrenchStamped, 'control/wrench_command', self._on_wrench, qos.COMMAND)
        self.create_subscription(JointState, 'wings/joint_states', self._on_joints, qos.SENSOR)
        self.create_subscription(WingSync, 'wing_sync/status', self._on_sync, qos.STATUS)
        self.create_subscription(Float64MultiArray, 'glide/servo_motor_command', self._on_servo, qos.COMMAND)
        self.pub_mode = self.create_publisher(FlightMode, 'flight_mode', qos.STATUS)
        self.pub_tilt = self.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
        self.pub_demand = self.create_publisher(Float64MultiArray, 'control/motor_demand', qos.COMMAND)
        self.pub_sync = self.create_publisher(Bool, 'control/sync_enable', qos.COMMAND)
        self.pub_servo = self.create_publisher(Bool, 'glide/servo_enable', qos.COMMAND)
        self.pub_unalloc = self.create_publisher(WrenchStamped, 'control/unallocated_wrench', qos.COMMAND)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)  # absolute, as diagnostic_updater
        self.create_timer(1.0, self._diagnostics)
        self.create_service(SetMode, 'mode_manager/set_mode', self._on_set_mode)
        self.create_timer(1.0 / self.p['control_rate_hz'], self._on_timer)
        self._publish_mode(self.machine.update(max(t0, 0.0), self._inputs(t0)), force=True)

    def _on_change(self, changed):
        try:
            mixer_cfg, mode_cfg = mode_manager_configs({**self.p, **changed})
            monitor_cfg = servo_monitor_config({**self.p, **changed})
        except ValueError as exc:
            return str(exc)
        if 'mixer.directional_approach' in changed and DIRECTIONAL in (self.machine.mode, self.machine.target_mode):
            return 'mixer.directional_approach can only change outside DIRECTIONAL flight'
        self.mixer.config = mixer_cfg
        self.machine.config = mode_cfg
        self.monitor.reconfigure(monitor_cfg)
        return None

    # ------------------------------------------------------------------ inputs
    def _on_wrench(self, msg: WrenchStamped):
        c = self.mixer.config
        try:
            check_scalar(msg.wrench.force.z, 'wrench.force.z', -c.max_force_demand_n, c.max_force_demand_n)
            check_vector([msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z], 'wrench.torque', 3,
                         -c.max_moment_demand_nm, c.max_moment_demand_nm, names=('x', 'y', 'z'))
        except InputError as exc:
            return self.reject('control/wrench_command', exc)
        self.wrench = [msg.wrench.force.z, msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z]
        self.wrench_t = now_s(self)
        self.wrench_accepted += 1
        if self.MIX_ON_WRENCH:
            self._control()
            self._wrench_controlled = True

    def _on_joints(self, msg: JointState):
        try:
            samples = joint_samples(msg, JOINTS)
        except InputError as exc:
            return self.reject('wings/joint_states', exc)
        t = stamp_s(msg.header, self)
        for k, name in enumerate(JOINTS):
            if name not in samples:
                continue
            pos, vel = samples[name]
            prev = self.phi[k]
            if vel is None and prev is not None and t > prev[0]:
                vel = (pos - prev[1]) / (t - prev[0])
            if vel is not None:
                self.speed[k] = abs(vel)
            self.phi[k] = (t, pos)
            self.feedback_t[k] = now_s(self)
        self._on_tilts(msg)

    def _on_tilts(self, msg: JointState):
        """Measured tilts -> the servo monitor (absent joints: no sample of that side).

        Timed at receipt on the node clock, like the commands: the monitor's lag allowance
        is then the whole round trip in one clock (on a loaded machine this node's /clock
        lagged the samples' stamps by 78 ms, which stamps would have counted as servo lag)."""
        try:
            samples = joint_samples(msg, TILT_JOINTS)
        except InputError as exc:
            return self.reject('wings/joint_states', exc)
        if not samples:
            return
        meas = [samples[n][0] if n in samples else None for n in TILT_JOINTS]
        now = now_s(self)
        try:
            events = self.monitor.measure(now, meas)
        except TimeWentBack:
            self.monitor.reset()          # the clock restarted (simulation restart)
            return
        except ValueError as exc:
            return self.reject('wings/joint_states', exc)
        for k, m in enumerate(meas):
            if m is not None:
                self.tilt_t[k] = now
        self._servo_events(events)

    def _servo_events(self, events):
        for e in events:
            if ' follows again ' in e:
                self.get_logger().info(e)
            else:
                self.get_logger().error(e)
        if events and self.monitor.states != self.published_servo_states:
            self._diagnostics()

    def _on_sync(self, msg: WingSync):
        self.sync_locked = bool(msg.locked)
        self.sync_t = now_s(self)

    def _on_servo(self, msg: Float64MultiArray):
        try:
            d = check_vector(msg.data, 'data', 2, -1.0, 1.0, names=('left', 'right'))
        except InputError as exc:
            return self.reject('glide/servo_motor_command', exc)
        self.servo_cmd = [float(d[0]), float(d[1])]
        self.servo_t = now_s(self)
        # The glide servo is a position loop through this node and wing_sync: forward its
        # command at once (waiting for the 100 Hz tick adds up to 10 ms, and 20 ms of chain
        # latency makes the servo hunt: bench/servo_latency.py).
        st = self.last_state
        if st is not None and st.motor_owner == 'servo':
            self.pub_demand.publish(Float64MultiArray(data=list(self.servo_cmd)))

    def _inputs(self, t) -> ModeInputs:
        fb = all(ft is not None and t - ft <= self.p['feedback_timeout_s'] for ft in self.feedback_t)
        locked = self.sync_locked and self.sync_t is not None and t - self.sync_t <= self.p['sync_status_timeout_s']
        stopped = fb and all(s <= self.p['wing_stopped_rate_rad_s'] for s in self.speed)
        fresh = self.sync_t is not None and t - self.sync_t <= self.p['sync_status_timeout_s']
        return ModeInputs(feedback_ok=fb, pll_locked=locked, wings_stopped=stopped, sync_fresh=fresh)

    # ------------------------------------------------------------------ service
    def _on_set_mode(self, request, response):
        t = now_s(self)
        try:
            ok, reason = self.machine.request(int(request.mode), t, self._inputs(t))
        except ValueError as exc:          # time went backwards: restart the machine's clock
            ok, reason = False, f'refused: {exc}'
        response.accepted = bool(ok)
        response.reason = reason
        if ok:
            self.get_logger().info(f'set_mode {mode_name(int(request.mode))}: accepted: {reason}')
        else:
            self.get_logger().warning(f'set_mode {mode_name(int(request.mode))}: refused: {reason}')
        return response

    # ------------------------------------------------------------------ loop
    def _publish_mode(self, st, force=False):
        key = (st.mode, st.target_mode)
        if force or key != self.published_mode:
            msg = FlightMode()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.mode, msg.target_mode = st.mode, st.target_mode
            self.pub_mode.publish(msg)
            self.published_mode = key
            self.get_logger().info(f'flight mode {MODE_NAMES[st.mode]}'
                                   + (f' -> {MODE_NAMES[st.target_mode]}' if st.mode != st.target_mode else ''))

    def _on_timer(self):
        if self._wrench_controlled:    # the demands are driving the mixer
            self._wrench_controlled = False
            return
        self._control()

    def _control(self):
        t = now_s(self)
        try:
            st = self.machine.update(t, self._inputs(t))
        except ValueError as exc:
            # The clock went backwards (a simulation restart): start over from IDLE.
            self.get_logger().warning(f'clock went backwards ({exc}); mode manager restarts in IDLE')
            self.machine = ModeMachine(self.machine.config, t_s=max(t, 0.0))
            self.mixer.reset([0.0, 0.0, 0.0, 0.0], max(t, 0.0))
            self.monitor.reset()
            return
        for e in st.events:
            self.get_logger().info(e)
        self._publish_mode(st)
        self.last_state = st
        if st.degraded != self.published_degraded:
            self._diagnostics()
        fresh = self.wrench_t is not None and t - self.wrench_t <= self.p['wrench_timeout_s']
        demand = self.wrench if fresh else [self.p['default_thrust_n'], 0.0, 0.0, 0.0]
        if not fresh and not self._wrench_fallback:    # a stream that stopped: say so, once
            self.get_logger().warning(
                f"no control/wrench_command for {self.p['wrench_timeout_s']:g} s: default demand "
                f"(thrust {self.p['default_thrust_n']:g} N, moments 0) until the stream returns")
        self._wrench_fallback = not fresh
        # Degraded (stale inputs): thrust only, so the tilts stay at the trim and the throttle
        # symmetric; the moments are reported unallocated below.
        alloc_demand = list(demand) if st.allocate_moments else [demand[0], 0.0, 0.0, 0.0]
        # A faulty tilt servo is held at its measured angle: the other actuators allocate
        # around it in the mode's priority order.
        try:
            pins = self.monitor.pins(max(t, 0.0), self.tilt_toward)
        except ValueError as exc:
            self.reject('tilt_monitor', exc, 'no pins this cycle')
            pins = {}
        try:
            alloc = self.mixer.allocate(alloc_demand, t, st.mix_from, st.mix_to, st.sigma, pinned=pins)
        except ValueError as exc:
            self.reject('mixer', exc, 'allocation refused; mixer reset')
            self.mixer.reset()
            return
        if st.motor_owner == 'mixer':
            motor = list(alloc.motor)
        elif st.motor_owner == 'servo':
            servo_fresh = self.servo_t is not None and t - self.servo_t <= self.p['servo_command_timeout_s']
            motor = list(self.servo_cmd) if servo_fresh else [0.0, 0.0]
        else:
            motor = [0.0, 0.0]
        tilts = list(alloc.tilt_rad)
        for k, target in self.monitor.probe_targets().items():
            tilts[k] = target             # a probe of a pinned servo: does it follow again?
        self.pub_tilt.publish(Float64MultiArray(data=tilts))
        self.tilt_toward = alloc.trim[2:4]
        try:
            self.monitor.command(t, tilts)
        except TimeWentBack:
            self.monitor.reset()
        self.pub_demand.publish(Float64MultiArray(data=motor))
        self.pub_sync.publish(Bool(data=bool(st.sync_enabled)))
        self.pub_servo.publish(Bool(data=bool(st.servo_enabled)))
        un = WrenchStamped()
        un.header.stamp = self.get_clock().now().to_msg()
        un.header.frame_id = self.p['frame_id']
        unalloc = list(alloc.unallocated)
        if not st.allocate_moments:
            unalloc[1:] = [d - a for d, a in zip(demand[1:], alloc.achieved[1:])]
        un.wrench.force.z = unalloc[0]
        un.wrench.torque.x, un.wrench.torque.y, un.wrench.torque.z = unalloc[1:]
        self.pub_unalloc.publish(un)

    def _diagnostics(self):
        st = self.last_state
        if st is None:
            return
        t = now_s(self)
        inp = self._inputs(t)
        d = DiagnosticStatus(name='mode_manager', hardware_id='tiltwing_control')
        if st.degraded:
            d.level = DiagnosticStatus.WARN
            d.message = f'{MODE_NAMES[st.mode]} degraded: {st.degraded}'
        else:
            d.level = DiagnosticStatus.OK
            d.message = MODE_NAMES[st.mode] + (f' -> {MODE_NAMES[st.target_mode]}' if st.in_transition else '')
        servo = [self.monitor.status(k) for k in (0, 1)]
        for side, sv in zip(SIDES, servo):
            if sv.state != OK:
                d.level = max(d.level, DiagnosticStatus.ERROR if sv.state == STUCK else DiagnosticStatus.WARN)
                d.message += f'; tilt servo {side} {sv.state} (held at {sv.pinned_rad:.3f} rad)'
        tilt_fresh = all(ft is not None and t - ft <= self.p['feedback_timeout_s'] for ft in self.tilt_t)
        pinned = ', '.join(f'tilt_{side}={sv.pinned_rad:.4f}' for side, sv in zip(SIDES, servo)
                           if sv.pinned_rad is not None)
        vals = {'mode': MODE_NAMES[st.mode], 'target_mode': MODE_NAMES[st.target_mode], 'phase': st.phase,
                'degraded': st.degraded or 'no', 'moments_allocated': str(st.allocate_moments),
                'feedback_fresh': str(inp.feedback_ok), 'sync_status_fresh': str(inp.sync_fresh),
                'pll_locked': str(inp.pll_locked),
                'wrench_command_fresh': str(self.wrench_t is not None and t - self.wrench_t <= self.p['wrench_timeout_s']),
                'wrench_commands_accepted': str(self.wrench_accepted), 'rejected_inputs': str(self.reject.total),
                'tilt_monitor': 'on' if self.monitor.config.enabled else 'off',
                'tilt_feedback_fresh': str(tilt_fresh)}
        for side, sv in zip(SIDES, servo):
            vals[f'tilt_servo_{side}'] = sv.state
            vals[f'tilt_servo_{side}_error_rad'] = 'n/a' if sv.error_rad is None else f'{sv.error_rad:.4f}'
            vals[f'tilt_servo_{side}_since_s'] = 'n/a' if sv.since_s is None else f'{sv.since_s:.3f}'
        vals['pinned_actuators'] = pinned or 'none'
        vals['tilt_servo_faults'] = str(sum(sv.faults for sv in servo))
        vals['tilt_servo_recoveries'] = str(sum(sv.recoveries for sv in servo))
        d.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [d]
        self.pub_diag.publish(arr)
        self.published_degraded = st.degraded
        self.published_servo_states = self.monitor.states


def main(args=None):
    return run_node(ModeManagerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
