"""wing_sync: the wing-synchronisation PLL node (ROS plumbing only; the logic is `pll`).

Subscribes ``wings/joint_states`` (sensor-data QoS; the flapping angles ``left_flap`` /
``right_flap``, any subset per message), ``control/motor_demand`` (the mode manager's motor
demand ``[left, right]``) and ``control/sync_enable`` (std_msgs/Bool: trim or pass through);
publishes ``actuators/motor_command`` (the demand trimmed to keep the wings in phase),
``wing_sync/status`` (tiltwing_msgs/WingSync, transient-local) and its health on
``/diagnostics`` (`sync_health`: a wing without an angle estimate, a lost lock, a weak
motor; at 1 Hz and at once on every change). With no fresh demand it commands nothing (the
plant's own command timeout stops the motors after one zero command).
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Bool, Float64MultiArray
from tiltwing_msgs.msg import WingSync

from tiltwing_common import qos
from tiltwing_common.checks import InputError, check_vector
from tiltwing_common.params import ParameterError, ParamSpec, declare
from tiltwing_common.runtime import run_node, set_realtime_priority

from .config import WING_SYNC, wing_sync_configs, wing_sync_health_config
from .pll import PhaseEstimator, WingSynchroniser
from .sync_health import SyncHealthMonitor
from .ros_util import Rejections, joint_samples, now_s, param_specs, stamp_s
from .validation import wrap_pi

NODE_PARAMS = [
    ParamSpec('left_joint', 'left_flap', 'joint name of the left flapping angle', dynamic=False),
    ParamSpec('right_joint', 'right_flap', 'joint name of the right flapping angle', dynamic=False),
    ParamSpec('control_rate_hz', 250.0, 'fill-in motor command rate without wing samples (each sample commands at once), Hz', 1.0, 5000.0, dynamic=False),
    ParamSpec('status_rate_hz', 50.0, 'wing_sync/status rate, Hz', 0.1, 1000.0, dynamic=False),
    ParamSpec('demand_timeout_s', 0.2, 'no motor demand for this long: one zero command, then silence, s',
              0.001, 60.0),
    ParamSpec('frame_id', 'base_link', 'header.frame_id of the status', dynamic=False),
    ParamSpec('realtime_priority', 0, 'SCHED_FIFO priority of every thread of the process, executor and DDS '
              '(0 = normal scheduling; needs root or CAP_SYS_NICE): the sample -> motor command chain ahead of '
              'the rest of the machine (docs/performance.md)', 0, 99, dynamic=False),
]



def all_params():
    """Every parameter this node declares (docs/interfaces.md is generated from this)."""
    return NODE_PARAMS + param_specs(WING_SYNC)

class WingSyncNode(Node):
    # A command per wing-angle sample, from its callback: a timer would add its phase (up to
    # one period) to the sensor-to-motor latency (docs/performance.md). The timer then only
    # keeps commands flowing without samples. False restores the timer-only design (the
    # performance suite measures both).
    PUBLISH_ON_SAMPLE = True
    # The C++ event queue: a fifth of the SingleThreadedExecutor's overhead per sample, which
    # the 1 kHz chain needs (docs/performance.md). Under overload it can drop reliable
    # messages; everything this node takes is a stream the next message supersedes (motor
    # demand and sync enable every mode-manager tick, wing angles best effort).
    EXECUTOR = 'events'

    def __init__(self):
        super().__init__('wing_sync')
        self.p = declare(self, all_params(), on_change=self._on_change)
        try:
            est_cfg, sync_cfg = wing_sync_configs(self.p)
            health_cfg = wing_sync_health_config(self.p)
        except ValueError as exc:
            raise ParameterError(f'{self.get_name()}: {exc}') from None
        self.joints = (self.p['left_joint'], self.p['right_joint'])
        self.est = [PhaseEstimator(est_cfg), PhaseEstimator(est_cfg)]
        self.sync = WingSynchroniser(sync_cfg)
        self.health = SyncHealthMonitor(health_cfg)
        self.last_health = None
        self._diag_key = None
        self._diag_t = None
        self.reject = Rejections(self)
        self.demand = None
        self.demand_t = None
        self.enabled = False
        self.timed_out = True
        self.last_status = None
        self._sample_commanded = False
        self.create_subscription(JointState, 'wings/joint_states', self._on_joints, qos.SENSOR_EVERY_SAMPLE)
        self.create_subscription(Float64MultiArray, 'control/motor_demand', self._on_demand, qos.COMMAND)
        self.create_subscription(Bool, 'control/sync_enable', self._on_enable, qos.COMMAND)
        self.pub_motor = self.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
        self.pub_status = self.create_publisher(WingSync, 'wing_sync/status', qos.STATUS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)  # absolute, as diagnostic_updater
        self.create_timer(1.0 / self.p['control_rate_hz'], self._on_timer)
        self.create_timer(1.0 / self.p['status_rate_hz'], self._status)
        prio = int(self.p['realtime_priority'])
        why = set_realtime_priority(prio)
        if prio and why:
            self.get_logger().warning(f'realtime_priority {prio} not granted ({why}): normal scheduling')
        elif prio:
            self.get_logger().info(f'SCHED_FIFO priority {prio} on every thread')
        kp, ki, kd = sync_cfg.gains()
        self.get_logger().info(f'phase loop: Kp={kp:.3g}/rad Ki={ki:.3g}/(rad s) Kd={kd:.3g}; '
                               f'lock < {sync_cfg.lock_threshold_rad:.3g} rad, unlock > {sync_cfg.unlock_threshold_rad:.3g} rad')

    def _on_change(self, changed):
        try:
            est_cfg, sync_cfg = wing_sync_configs({**self.p, **changed})
            health_cfg = wing_sync_health_config({**self.p, **changed})
        except ValueError as exc:
            return str(exc)
        for e in self.est:
            e.config = est_cfg
        self.sync.config = sync_cfg
        self.health.config = health_cfg
        return None

    # ------------------------------------------------------------------ inputs
    def _on_joints(self, msg: JointState):
        try:
            samples = joint_samples(msg, self.joints)
        except InputError as exc:
            return self.reject('wings/joint_states', exc)
        t = stamp_s(msg.header, self)
        for k, name in enumerate(self.joints):
            if name in samples:
                try:
                    self.est[k].update(t, samples[name][0])
                except ValueError as exc:     # time went backwards (e.g. a sim restart)
                    self.reject('wings/joint_states', exc, 'estimator reset')
                    self.est[k].reset()
        if self.PUBLISH_ON_SAMPLE and any(name in samples for name in self.joints):
            self._control()
            self._sample_commanded = True

    def _on_demand(self, msg: Float64MultiArray):
        try:
            d = check_vector(msg.data, 'data', 2, -1.0, 1.0, names=('left', 'right'))
        except InputError as exc:
            return self.reject('control/motor_demand', exc)
        self.demand = [float(d[0]), float(d[1])]
        self.demand_t = now_s(self)

    def _on_enable(self, msg: Bool):
        self.enabled = bool(msg.data)

    # ------------------------------------------------------------------ loops
    def _estimates(self, t):
        return [e.estimate(t) for e in self.est]

    def _on_timer(self):
        if self._sample_commanded:    # samples are driving the commands
            self._sample_commanded = False
            return
        self._control()

    def _control(self):
        t = now_s(self)
        fresh = self.demand_t is not None and t - self.demand_t <= self.p['demand_timeout_s']
        if not fresh:
            if not self.timed_out:
                self.pub_motor.publish(Float64MultiArray(data=[0.0, 0.0]))
                self.get_logger().warning('no motor demand: commanded zero, waiting for control/motor_demand')
                self.timed_out = True
            return
        self.timed_out = False
        el, er = self._estimates(t)
        try:
            st = self.sync.update(t, el, er, self.demand, enabled=self.enabled)
        except ValueError as exc:
            self.reject('wing_sync', exc, 'synchroniser reset')
            self.sync.reset()
            return
        self.last_status = st
        self.pub_motor.publish(Float64MultiArray(data=list(st.motor)))

    def _status(self):
        t = now_s(self)
        msg = WingSync()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.p['frame_id']
        el, er = self._estimates(t)
        msg.left_frequency_hz = el.frequency_hz
        msg.right_frequency_hz = er.frequency_hz
        msg.left_phase_rad = el.phase_rad
        msg.right_phase_rad = er.phase_rad
        msg.phase_error_rad = wrap_pi(el.phase_rad - er.phase_rad) if (el.valid and er.valid) else 0.0
        msg.locked = bool(self.sync.locked and self.enabled and not self.timed_out)
        self.pub_status.publish(msg)
        self._check_health(t, el.valid, er.valid, msg.locked)

    def _check_health(self, t, left_valid, right_valid, locked):
        st = self.last_status
        enabled = bool(self.enabled and not self.timed_out)
        try:
            h = self.health.update(t, enabled, left_valid, right_valid, locked,
                                   st.state if (st is not None and enabled) else 'inactive',
                                   st.trim if st is not None else 0.0,
                                   st.mismatch_trim if st is not None else 0.0,
                                   st.mean_demand if st is not None else 0.0)
        except ValueError as exc:        # the clock went backwards: a restart of the simulation
            self.get_logger().warning(f'health monitor reset: {exc}')
            self.health.reset()
            return
        for e in h.events:
            self.get_logger().warning(e)
        self.last_health = h
        key = (h.level, h.message)
        # at 1 Hz, and at once when the level or the message changes
        if key != self._diag_key or self._diag_t is None or t - self._diag_t >= 1.0 or t < self._diag_t:
            self._diag_key, self._diag_t = key, t
            d = DiagnosticStatus(name='wing_sync', hardware_id='tiltwing_control',
                                 level=bytes([h.level]), message=h.message)
            d.values = [KeyValue(key=k, value=v) for k, v in h.values.items()]
            arr = DiagnosticArray()
            arr.header.stamp = self.get_clock().now().to_msg()
            arr.status = [d]
            self.pub_diag.publish(arr)


def main(args=None):
    return run_node(WingSyncNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
