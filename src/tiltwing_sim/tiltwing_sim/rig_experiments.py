"""rig_experiments: the paper's throttle and tilt series, run against the plant over ROS.

A client of the plant contract only: it commands `actuators/motor_command` and
`actuators/tilt_command`, listens to `wings/joint_states` and `sim/wing_wrench/left`
(the load-cell reading of the measured unit), and times everything on the plant's
clock (use_sim_time). It writes CSV, a Markdown table and the paper's figures.

    rig_experiments --out out/rig_experiments [--quick]  (plus --ros-args ...)
"""
import argparse
import math
from pathlib import Path
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tiltwing_common import qos
from tiltwing_common.runtime import BackgroundSpinner

from . import experiments as ex

COMMAND_PERIOD_S = 0.05  # re-send commands this often (sim time): keeps the plant's watchdog fed


class RigExperiments(Node):
    def __init__(self, plan, out_dir: Path):
        super().__init__('rig_experiments',
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.plan = plan
        self.out_dir = out_dir
        self.done = threading.Event()
        self.rows = []
        self.windows = [ex.Window(s) for s in plan]
        self.t0 = None
        self.current = None
        self.last_cmd_s = -1.0
        self.error = None
        self.last_joint_wall = time.monotonic()
        self.pub_motor = self.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
        self.pub_tilt = self.create_publisher(Float64MultiArray, 'actuators/tilt_command', qos.COMMAND)
        self.create_subscription(JointState, 'wings/joint_states', self._on_joints, qos.SENSOR)
        self.create_subscription(WrenchStamped, 'sim/wing_wrench/left', self._on_wrench, qos.SENSOR)

    def _command(self, setting):
        self.pub_motor.publish(Float64MultiArray(data=[setting.throttle, setting.throttle]))
        self.pub_tilt.publish(Float64MultiArray(data=[setting.tilt_rad, setting.tilt_rad]))

    def _on_joints(self, msg: JointState):
        self.last_joint_wall = time.monotonic()
        if self.done.is_set():
            return
        t = Time.from_msg(msg.header.stamp).nanoseconds * 1e-9
        if self.t0 is None:
            self.t0 = t
        ph = ex.phase_of(t, self.plan, self.t0)
        if ph is None:
            self.get_logger().info(f'series complete at simulated t = {t:.2f} s')
            self._finish()
            return
        idx, stage = ph
        changed = idx != self.current
        if changed:
            if self.current is not None:
                self._report(self.current)
            self.current = idx
            s = self.plan[idx]
            self.get_logger().info(f'[{idx + 1}/{len(self.plan)}] {s.experiment}: throttle '
                                   f'{s.throttle * 100:.0f} %, tilt {math.degrees(s.tilt_rad):+.0f} deg')
        if changed or t - self.last_cmd_s >= COMMAND_PERIOD_S:
            self._command(self.plan[idx])
            self.last_cmd_s = t
        if stage == 'measure' and 'left_flap' in msg.name:
            w = self.windows[idx]
            w.phi_t_s.append(t)
            w.phi_rad.append(msg.position[msg.name.index('left_flap')])

    def _on_wrench(self, msg: WrenchStamped):
        if self.t0 is None or self.done.is_set():
            return
        t = Time.from_msg(msg.header.stamp).nanoseconds * 1e-9
        ph = ex.phase_of(t, self.plan, self.t0)
        if ph is not None and ph[1] == 'measure':
            f, q = msg.wrench.force, msg.wrench.torque
            w = self.windows[ph[0]]
            w.t_s.append(t)
            w.wrench.append([f.x, f.y, f.z, q.x, q.y, q.z])

    def _report(self, idx):
        try:
            r = self.windows[idx].result()
        except ValueError as exc:
            self.error = str(exc)
            self.done.set()
            return
        self.rows.append(r)
        self.get_logger().info(f"    f = {r['frequency_hz']:.2f} Hz, F = ({r['fx_n']:+.4f}, {r['fy_n']:+.4f}, "
                               f"{r['fz_n']:+.4f}) N, |T| = {r['thrust_n']:.4f} N "
                               f"({r['samples']} wrench samples)")

    def _finish(self):
        if self.current is not None and len(self.rows) < len(self.plan):
            self._report(self.current)
        self.done.set()


def main(argv=None):
    argv = sys.argv if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--out', default='out/rig_experiments', help='output folder')
    ap.add_argument('--quick', action='store_true', help='three throttle and five tilt settings, short windows')
    ap.add_argument('--timeout-s', type=float, default=900.0, help='give up after this much wall time')
    ap.add_argument('--plant-timeout-s', type=float, default=30.0,
                    help='give up if the plant sends no joint state for this long (wall time)')
    a = ap.parse_args(remove_ros_args(argv)[1:])
    if a.quick:
        plan = ex.schedule(throttles=(0.6, 0.8, 1.0), tilts_deg=(-90, -45, 0, 45, 90),
                           settle_s=1.0, measure_s=1.5)
    else:
        plan = ex.schedule()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    rclpy.init(args=argv)
    node = RigExperiments(plan, out)
    code = 0
    try:
        with BackgroundSpinner(node):
            start = time.monotonic()
            while not node.done.wait(0.5):
                waited = time.monotonic() - start
                silent = time.monotonic() - node.last_joint_wall
                if silent > a.plant_timeout_s:
                    node.error = (f'no wings/joint_states for {a.plant_timeout_s:g} s: is the plant '
                                  'running (sim_node, or tiltwing_hal)?')
                    break
                if waited > a.timeout_s:
                    node.error = f'experiments did not finish within {a.timeout_s:g} s of wall time'
                    break
            # Stop the motors and let the command go out before the node is destroyed.
            node.pub_motor.publish(Float64MultiArray(data=[0.0, 0.0]))
            time.sleep(0.2)
    except KeyboardInterrupt:
        node.error = 'interrupted'
    finally:
        rows, error = node.rows, node.error
        node.destroy_node()
        rclpy.try_shutdown()
    if error:
        print(f'rig_experiments: {error}', file=sys.stderr)
        code = 1
    if rows:
        ex.write_csv(rows, out / 'forces.csv')
        md = ex.summary_markdown(rows)
        (out / 'summary.md').write_text(md)
        figs = ex.plot(rows, out)
        print(md)
        print('wrote ' + ', '.join(str(p) for p in [out / 'forces.csv', out / 'summary.md', *figs]))
    return code


if __name__ == '__main__':
    sys.exit(main())
