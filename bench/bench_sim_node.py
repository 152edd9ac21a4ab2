#!/usr/bin/env python3
"""Benchmark: real-time factor of sim_node over ROS, free flight, default step and rates.

Starts sim_node (from sim.launch.xml, plant_mode free, real_time_factor 0 = as fast as
possible) in a private loopback-only domain, commands hover throttle, and for a fixed
wall-clock window counts every plant topic a separate subscriber process receives and
the simulated time that passed. Prints the achieved real-time factor and per-topic
rates (simulated-time rate = messages / simulated seconds). Not a test: figures only.

    source scripts/setup.sh && python bench/bench_sim_node.py [--seconds 10]
"""
import argparse
import json
import os
import sys
import tempfile
import time

COUNTER = r'''
import json, sys, time, rclpy
from rclpy.node import Node
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from tiltwing_common import qos
rclpy.init()
n = Node('bench_counter')
counts = {}
last = {'clock': None, 'first': None}
def counter(name):
    counts[name] = 0
    def cb(m):
        counts[name] += 1
    return cb
for name, typ in (('wings/joint_states', JointState), ('imu/data', Imu), ('sim/wing_wrench/left', WrenchStamped),
                  ('sim/wing_wrench/right', WrenchStamped), ('sim/odom', Odometry)):
    n.create_subscription(typ, name, counter(name), qos.SENSOR)
def on_clock(m):
    t = m.clock.sec + m.clock.nanosec * 1e-9
    last['clock'] = t
    if last['first'] is None:
        last['first'] = t
n.create_subscription(Clock, '/clock', on_clock, 10)
pub = n.create_publisher(Float64MultiArray, 'actuators/motor_command', qos.COMMAND)
seconds = float(sys.argv[1])
deadline = None
sim0 = None
while True:
    rclpy.spin_once(n, timeout_sec=0.01)
    pub.publish(Float64MultiArray(data=[0.75, 0.75]))
    if deadline is None and last['clock'] is not None and last['clock'] > 1.0:
        deadline = time.monotonic() + seconds
        sim0 = last['clock']
        for k in counts: counts[k] = 0
    if deadline is not None and time.monotonic() >= deadline:
        break
sim_s = last['clock'] - sim0
print(json.dumps({'wall_s': seconds, 'sim_s': sim_s, 'counts': counts}), flush=True)
n.destroy_node()
rclpy.shutdown()
'''


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=10.0, help='wall-clock measurement window')
    ap.add_argument('--plant-mode', default='free', choices=('free', 'rig'))
    a = ap.parse_args()
    from tiltwing_common import launch_xml
    from tiltwing_common.processes import ProcessGroup, private_domain
    with private_domain(160, 230) as domain:
        run(a, launch_xml, ProcessGroup, domain)


def run(a, launch_xml, ProcessGroup, domain):
    env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    nodes = launch_xml.load(launch_xml.resolve('tiltwing_sim', 'sim.launch.xml'),
                            {'plant_mode': a.plant_mode, 'real_time_factor': '0.0'})
    with tempfile.TemporaryDirectory() as logs, ProcessGroup(env=env, log_dir=logs) as group:
        for n in nodes:
            group.start(n.label, n.command(sys.executable))
        script = os.path.join(logs, 'counter.py')
        open(script, 'w').write(COUNTER)
        counter = group.start('counter', [sys.executable, script, str(a.seconds)])
        while counter.returncode is None:
            time.sleep(0.2)
        out = counter.output().strip().splitlines()
        res = json.loads(out[-1])
    sim_s = res['sim_s']
    print(f"sim_node over ROS, plant_mode={a.plant_mode}, as fast as possible, default dt and rates")
    print(f"  wall window          {res['wall_s']:.1f} s")
    print(f"  simulated time       {sim_s:.2f} s")
    print(f"  real-time factor     {sim_s / res['wall_s']:.2f}x  (target >= 5x)")
    print(f"  {'topic':24s} {'received':>9s} {'per sim s':>10s} {'per wall s':>11s}")
    for k, v in res['counts'].items():
        print(f"  {k:24s} {v:9d} {v / sim_s:10.1f} {v / res['wall_s']:11.1f}")


if __name__ == '__main__':
    main()
