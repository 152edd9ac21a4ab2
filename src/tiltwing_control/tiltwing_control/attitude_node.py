"""attitude_controller: cascaded flight control (ROS plumbing only; the logic is `attitude`).

Subscribes
  * ``imu/data`` (sensor_msgs/Imu, sensor-data QoS): attitude (odom <- base_link) and body rates;
  * the odometry of the outer loops (parameter ``odom_topic``, default ``sim/odom``;
    nav_msgs/Odometry, sensor-data QoS: pose in odom, twist in the child frame base_link;
    on hardware a mocap / VIO odometry);
  * ``wing_sync/status`` (tiltwing_msgs/WingSync): the flapping frequency the filters follow;
  * ``flight_mode`` (tiltwing_msgs/FlightMode, transient-local): which loops run;
  * ``control/unallocated_wrench`` (geometry_msgs/WrenchStamped): the mixer's saturation, for
    anti-windup;
  * setpoints (COMMAND QoS): ``control/position_setpoint`` (geometry_msgs/PointStamped, odom),
    ``control/velocity_setpoint`` (geometry_msgs/TwistStamped: linear m/s in odom axes, or in
    the heading frame with ``header.frame_id`` = base_link; ``angular.z`` yaw rate),
    ``control/attitude_setpoint`` (geometry_msgs/QuaternionStamped, odom <- base_link; a pure
    heading only turns, a tilted one flies that attitude while it is repeated);
publishes
  * ``control/wrench_command`` (geometry_msgs/WrenchStamped, COMMAND QoS, base_link):
    ``force.z`` collective thrust N, ``torque`` N m (REP-103), at ``control_rate_hz``;
  * ``control/attitude_reference`` and ``control/attitude_filtered``
    (geometry_msgs/QuaternionStamped, odom): the attitude setpoint in force and the
    cycle-averaged attitude the loops act on (for plots and the mission report).

Bad input (NaN/inf, out of range, wrong frame) is refused with a throttled warning naming
the topic and the field; it never reaches the wrench demand.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PointStamped, QuaternionStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu
from tiltwing_msgs.msg import FlightMode, WingSync

from tiltwing_common import qos
from tiltwing_common.checks import InputError
from tiltwing_common.params import ParameterError, ParamSpec, declare
from tiltwing_common.runtime import run_node

from .attitude import (FlightController, attitude_controller_table, flight_control_config, quat_normalise,
                       quat_to_matrix)
from .config import Spec
from .ros_util import Rejections, now_s, param_specs, stamp_s

NODE_PARAMS = [
    ParamSpec('control_rate_hz', 100.0, 'wrench demand rate, Hz', 1.0, 2000.0, dynamic=False),
    ParamSpec('odom_topic', 'sim/odom', 'odometry of the outer loops (nav_msgs/Odometry; hardware: mocap/VIO)',
              dynamic=False),
    ParamSpec('frame_id', 'base_link', 'body frame: header.frame_id of the wrench; velocity setpoints in it are '
              'heading-frame', dynamic=False),
    ParamSpec('odom_frame', 'odom', 'world frame of the setpoints (an empty frame_id means this one)',
              dynamic=False),
]


def table_specs():
    return [Spec(name, sec, fld, desc, lo, hi, choices, default)
            for name, sec, fld, default, desc, lo, hi, choices in attitude_controller_table()]


def all_params():
    """Every parameter this node declares (docs/flight_control.md lists them)."""
    return NODE_PARAMS + param_specs(table_specs())


def _config_values(p):
    names = {s.name for s in table_specs()}
    return {k: v for k, v in p.items() if k in names}


class AttitudeControllerNode(Node):
    def __init__(self):
        super().__init__('attitude_controller')
        self.p = declare(self, all_params(), on_change=self._on_change)
        try:
            cfg = flight_control_config(_config_values(self.p))
        except ValueError as exc:
            raise ParameterError(f'{self.get_name()}: {exc}') from None
        self.ctrl = FlightController(cfg)
        self.reject = Rejections(self)
        self.body = self.p['frame_id']
        self.world = self.p['odom_frame']
        self._last_t = None
        self.create_subscription(Imu, 'imu/data', self._on_imu, qos.SENSOR)
        self.create_subscription(Odometry, self.p['odom_topic'], self._on_odom, qos.SENSOR)
        self.create_subscription(WingSync, 'wing_sync/status', self._on_sync, qos.STATUS)
        self.create_subscription(FlightMode, 'flight_mode', self._on_mode, qos.STATUS)
        self.create_subscription(WrenchStamped, 'control/unallocated_wrench', self._on_unallocated, qos.COMMAND)
        self.create_subscription(PointStamped, 'control/position_setpoint', self._on_position, qos.COMMAND)
        self.create_subscription(TwistStamped, 'control/velocity_setpoint', self._on_velocity, qos.COMMAND)
        self.create_subscription(QuaternionStamped, 'control/attitude_setpoint', self._on_attitude, qos.COMMAND)
        self.pub_wrench = self.create_publisher(WrenchStamped, 'control/wrench_command', qos.COMMAND)
        self.pub_ref = self.create_publisher(QuaternionStamped, 'control/attitude_reference', qos.COMMAND)
        self.pub_att = self.create_publisher(QuaternionStamped, 'control/attitude_filtered', qos.COMMAND)
        self.create_timer(1.0 / self.p['control_rate_hz'], self._control)
        self.get_logger().info(f"filter {cfg.filter.kind}; odometry from {self.p['odom_topic']}")

    def _on_change(self, changed):
        try:
            cfg = flight_control_config(_config_values({**self.p, **changed}))
        except ValueError as exc:
            return str(exc)
        self.ctrl.set_config(cfg)
        return None

    # ------------------------------------------------------------------ helpers
    def _guard(self, topic, fn, *args):
        """Run a core input call; refuse (throttled warning naming the field) on bad input."""
        try:
            fn(*args)
            return True
        except (ValueError, InputError) as exc:
            self.reject(topic, exc)
            return False

    def _world_frame_ok(self, topic, frame):
        if frame in ('', self.world):
            return True
        self.reject(topic, InputError(f"field 'header.frame_id' = {frame!r}: allowed '' or {self.world!r}",
                                      'header.frame_id'))
        return False

    # ------------------------------------------------------------------ inputs
    def _on_imu(self, msg: Imu):
        if msg.orientation_covariance[0] == -1.0:
            return self.reject('imu/data', InputError("field 'orientation' not provided (covariance[0] = -1); "
                                                      'the controller needs an attitude', 'orientation'))
        o, w = msg.orientation, msg.angular_velocity
        self._guard('imu/data', self.ctrl.add_imu, stamp_s(msg.header, self), (o.x, o.y, o.z, o.w), (w.x, w.y, w.z))

    def _on_odom(self, msg: Odometry):
        p, o, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
        try:
            r = quat_to_matrix(quat_normalise((o.x, o.y, o.z, o.w)))
            vw = r @ [v.x, v.y, v.z] if msg.child_frame_id in ('', self.body) else [v.x, v.y, v.z]
        except (ValueError, TypeError) as exc:
            return self.reject(self.p['odom_topic'], exc)
        self._guard(self.p['odom_topic'], self.ctrl.add_odometry, stamp_s(msg.header, self), (p.x, p.y, p.z),
                    tuple(float(x) for x in vw))

    def _on_sync(self, msg: WingSync):
        f = 0.5 * (msg.left_frequency_hz + msg.right_frequency_hz)
        valid = msg.left_frequency_hz > 0.0 and msg.right_frequency_hz > 0.0
        self._guard('wing_sync/status', self.ctrl.set_flapping_frequency, now_s(self), f, valid)

    def _on_mode(self, msg: FlightMode):
        self._guard('flight_mode', self.ctrl.set_flight_mode, max(now_s(self), 0.0), int(msg.mode),
                    int(msg.target_mode))

    def _on_unallocated(self, msg: WrenchStamped):
        w = msg.wrench
        self._guard('control/unallocated_wrench', self.ctrl.set_unallocated, max(now_s(self), 0.0),
                    (w.force.z, w.torque.x, w.torque.y, w.torque.z))

    def _on_position(self, msg: PointStamped):
        if self._world_frame_ok('control/position_setpoint', msg.header.frame_id):
            if self._guard('control/position_setpoint', self.ctrl.set_position_setpoint, max(now_s(self), 0.0),
                           (msg.point.x, msg.point.y, msg.point.z)):
                self.get_logger().info(f'position setpoint ({msg.point.x:.3g}, {msg.point.y:.3g}, {msg.point.z:.3g}) m')

    def _on_velocity(self, msg: TwistStamped):
        frame = msg.header.frame_id
        if frame == self.body:
            kind = 'heading'
        elif self._world_frame_ok('control/velocity_setpoint', frame):
            kind = 'world'
        else:
            return
        lin, ang = msg.twist.linear, msg.twist.angular
        self._guard('control/velocity_setpoint', self.ctrl.set_velocity_setpoint, max(now_s(self), 0.0),
                    (lin.x, lin.y, lin.z), ang.z, kind)

    def _on_attitude(self, msg: QuaternionStamped):
        if self._world_frame_ok('control/attitude_setpoint', msg.header.frame_id):
            q = msg.quaternion
            self._guard('control/attitude_setpoint', self.ctrl.set_attitude_setpoint, max(now_s(self), 0.0),
                        (q.x, q.y, q.z, q.w))

    # ------------------------------------------------------------------ loop
    def _control(self):
        t = now_s(self)
        if t <= 0.0:
            return                                   # sim time not started yet
        if self._last_t is not None and t < self._last_t:
            self.get_logger().warning('clock went backwards (simulation restart?): controller reset')
            self.ctrl = FlightController(self.ctrl.config)
        self._last_t = t
        try:
            out = self.ctrl.update(t)
        except ValueError as exc:
            self.reject('attitude_controller', exc, 'update refused; controller reset')
            self.ctrl = FlightController(self.ctrl.config)
            return
        if out.state == 'no_attitude':
            return                                   # stale IMU: no demand (mode manager falls back)
        stamp = self.get_clock().now().to_msg()
        msg = WrenchStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.body
        msg.wrench.force.z = out.wrench[0]
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = out.wrench[1:]
        self.pub_wrench.publish(msg)
        for pub, q in ((self.pub_ref, out.attitude_setpoint), (self.pub_att, out.attitude)):
            if q is None or not all(math.isfinite(x) for x in q):
                continue
            m = QuaternionStamped()
            m.header.stamp = stamp
            m.header.frame_id = self.world
            m.quaternion.x, m.quaternion.y, m.quaternion.z, m.quaternion.w = q
            pub.publish(m)


def main(args=None):
    return run_node(AttitudeControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
