#!/usr/bin/env python3
"""What /clock costs a node on use_sim_time: an otherwise idle dihedral_servo's CPU while a
publisher sends /clock at each rate (0 = none), in a private loopback-only domain.

    python bench/perf/clock_cost.py [--rates 0,100,250,500] [--seconds 8]
"""
import argparse
import os
import signal
import subprocess
import sys
import time


def cpu_s(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        v = f.read().rsplit(')', 1)[1].split()
    return (int(v[11]) + int(v[12])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rates', default='0,100,250,500')
    ap.add_argument('--seconds', type=float, default=8.0)
    a = ap.parse_args()
    import rclpy
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from tiltwing_common.processes import private_domain
    exe = f"{get_package_prefix('tiltwing_control')}/lib/tiltwing_control/dihedral_servo"
    params = f"{get_package_share_directory('tiltwing_control')}/config/control.yaml"
    print(f'load average {os.getloadavg()[0]:.2f}')
    with private_domain() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        os.environ.update(env)
        for rate in (float(r) for r in a.rates.split(',')):
            p = subprocess.Popen([sys.executable, exe, '--ros-args', '--params-file', params,
                                  '-p', 'use_sim_time:=true'], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            rclpy.init()
            node = Node('clock_source')
            pub = node.create_publisher(Clock, '/clock', 10)
            try:
                time.sleep(4.0)                       # start-up imports are not the clock's cost
                t0, c0, k = time.monotonic(), cpu_s(p.pid), 0
                while time.monotonic() - t0 < a.seconds:
                    if rate > 0 and k < (time.monotonic() - t0) * rate:
                        k += 1
                        m = Clock()
                        m.clock.sec, m.clock.nanosec = divmod(int(k * 1e9 / rate), 1_000_000_000)
                        pub.publish(m)
                    time.sleep(0.0002)
                used = cpu_s(p.pid) - c0
                wall = time.monotonic() - t0
                per = f', {1e3 * used / k:.2f} ms per message' if k else ''
                print(f'/clock at {rate:5.0f} Hz: dihedral_servo {100 * used / wall:5.1f} % of a core{per}')
            finally:
                p.send_signal(signal.SIGINT)
                p.wait(timeout=30)
                node.destroy_node()
                rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
