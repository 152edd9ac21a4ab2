"""dihedral_servo: glide-mode position servo of the two wings (ROS plumbing only: `dihedral`).

Subscribes ``wings/joint_states`` (sensor-data QoS: ``left_flap``/``right_flap`` feedback and
``left_tilt``/``right_tilt`` for the dihedral geometry), ``glide/dihedral_command``
([left, right] dihedral setpoints, rad, tip up positive), ``glide/servo_enable`` (the mode
manager hands the motors over in GLIDE) and ``wing_sync/status`` (the phases at hand-over
give each wing's crank half, i.e. the sign of d(phi)/d(command)); publishes
``glide/servo_motor_command`` [left, right] at every feedback sample while enabled.

A dihedral is turned into a flapping-angle setpoint with the measured tilt
(``Gamma = asin(-sin(phi) sin(beta))``); a setpoint beyond what the tilt allows is limited
to the reachable dihedral with a throttled warning.
"""

from __future__ import annotations

import math

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from tiltwing_msgs.msg import WingSync

from tiltwing_common import qos
from tiltwing_common.checks import InputError, check_vector
from tiltwing_common.params import ParameterError, ParamSpec, declare
from tiltwing_common.runtime import run_node

from .config import DIHEDRAL_SERVO, dihedral_servo_config
from .dihedral import DihedralServo, branch_from_phase, flap_angle_for_dihedral
from .ros_util import Rejections, joint_samples, param_specs, stamp_s

PI = math.pi
NODE_PARAMS = [
    ParamSpec('enabled_without_mode_manager', False,
              'drive the motors without glide/servo_enable (rig tests of the servo alone)'),
    ParamSpec('initial_dihedral_rad', [0.0, 0.0], 'dihedral setpoints [left, right] until a command arrives, rad',
              -PI / 2, PI / 2),
    ParamSpec('default_tilt_rad', 0.6981, 'tilt used for the geometry until a tilt joint is received, rad',
              -PI / 2, PI / 2),
    ParamSpec('initial_branch', [1, 1], 'crank half [left, right] (+1: phi rises with the command) without a '
              'wing_sync phase at hand-over', -1, 1),
]
FLAPS = ('left_flap', 'right_flap')
TILTS = ('left_tilt', 'right_tilt')



def all_params():
    """Every parameter this node declares (docs/interfaces.md is generated from this)."""
    return NODE_PARAMS + param_specs(DIHEDRAL_SERVO)

class DihedralServoNode(Node):
    def __init__(self):
        super().__init__('dihedral_servo')
        self.p = declare(self, all_params(), on_change=self._on_change)
        try:
            cfg = dihedral_servo_config(self.p)
        except ValueError as exc:
            raise ParameterError(f'{self.get_name()}: {exc}') from None
        br = [1 if b >= 0 else -1 for b in self.p['initial_branch']]
        self.servo = [DihedralServo(cfg, br[0]), DihedralServo(cfg, br[1])]
        self.reject = Rejections(self)
        self.dihedral = [float(v) for v in self.p['initial_dihedral_rad']]
        self.tilt = [self.p['default_tilt_rad']] * 2
        self.cmd = [0.0, 0.0]
        self.enabled = bool(self.p['enabled_without_mode_manager'])
        self.phases = None
        # The full-rate wing angles only while the servo drives the motors: taking every
        # sample of a 1 kHz stream costs an rclpy subscriber about a quarter of a core, which
        # a disabled servo has no use for (docs/performance.md).
        self.sub_joints = None
        self._tilt_known = [False, False]
        self._subscribe_joints(self.enabled)
        self.create_subscription(Float64MultiArray, 'glide/dihedral_command', self._on_command, qos.COMMAND)
        self.create_subscription(Bool, 'glide/servo_enable', self._on_enable, qos.COMMAND)
        self.create_subscription(WingSync, 'wing_sync/status', self._on_sync, qos.STATUS)
        self.pub = self.create_publisher(Float64MultiArray, 'glide/servo_motor_command', qos.COMMAND)
        self.get_logger().info(f'variant {cfg.variant}; enabled={self.enabled}')

    def _on_change(self, changed):
        try:
            cfg = dihedral_servo_config({**self.p, **changed})
        except ValueError as exc:
            return str(exc)
        for s in self.servo:
            s.config = cfg
        if 'enabled_without_mode_manager' in changed:
            self.enabled = bool(changed['enabled_without_mode_manager'])
            self._subscribe_joints(self.enabled)
        return None

    def _on_command(self, msg: Float64MultiArray):
        try:
            d = check_vector(msg.data, 'data', 2, -PI / 2, PI / 2, names=('left', 'right'))
        except InputError as exc:
            return self.reject('glide/dihedral_command', exc)
        self.dihedral = [float(d[0]), float(d[1])]

    def _on_sync(self, msg: WingSync):
        self.phases = (msg.left_phase_rad, msg.right_phase_rad)

    def _subscribe_joints(self, on: bool):
        if on and self.sub_joints is None:
            self._tilt_known = [False, False]
            self.sub_joints = self.create_subscription(JointState, 'wings/joint_states', self._on_joints, qos.SENSOR)
        elif not on and self.sub_joints is not None:
            self.destroy_subscription(self.sub_joints)
            self.sub_joints = None

    def _on_enable(self, msg: Bool):
        on = bool(msg.data) or bool(self.p['enabled_without_mode_manager'])
        if on and not self.enabled:
            # Hand-over: the crank half each wing stopped in, from the last PLL phases.
            for k, s in enumerate(self.servo):
                s.reset()
                if self.phases is not None:
                    s.set_branch(branch_from_phase(self.phases[k]))
            self.get_logger().info(f'servo enabled; crank halves {[s.branch for s in self.servo]}')
        if not on and self.enabled:
            self.pub.publish(Float64MultiArray(data=[0.0, 0.0]))
        self.enabled = on
        self._subscribe_joints(on)

    def _setpoint(self, k):
        beta = self.tilt[k]
        reach = math.asin(abs(math.sin(beta)))
        gam = self.dihedral[k]
        if abs(gam) > reach:
            self.reject('glide/dihedral_command',
                        ValueError(f'dihedral_rad[{k}] = {gam:.4g} beyond the {reach:.4g} rad the tilt {beta:.4g} rad '
                                   'allows'), 'limited')
            gam = math.copysign(reach, gam)
        phi = flap_angle_for_dihedral(gam, beta)
        return self.servo[k].clamp_setpoint(phi)

    def _on_joints(self, msg: JointState):
        try:
            samples = joint_samples(msg, FLAPS + TILTS)
        except InputError as exc:
            return self.reject('wings/joint_states', exc)
        for k, name in enumerate(TILTS):
            if name in samples:
                self.tilt[k] = max(-PI / 2, min(PI / 2, samples[name][0]))
                self._tilt_known[k] = True
        if not self.enabled:
            return
        t = stamp_s(msg.header, self)
        updated = False
        for k, name in enumerate(FLAPS):
            # the setpoint depends on the tilt: no command before this subscription has seen it
            if name not in samples or not self._tilt_known[k]:
                continue
            phi, vel = samples[name]
            try:
                out = self.servo[k].update(t, phi, self._setpoint(k))
            except ValueError as exc:
                self.reject('wings/joint_states', exc, 'servo reset')
                self.servo[k].reset()
                continue
            self.cmd[k] = out.command
            updated = True
        if updated:
            self.pub.publish(Float64MultiArray(data=list(self.cmd)))


def main(args=None):
    return run_node(DihedralServoNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
