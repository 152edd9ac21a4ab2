#!/usr/bin/env python3
"""How long a full garbage collection stalls each node, before and after gc.freeze().

run_node freezes everything a node built at start-up (rclpy, numpy, scipy, the node and its
cores: tens of thousands of objects that live until exit), so the collector's full passes
no longer scan them. This builds each control node in a private domain and times
gc.collect(2) (best of 5) as it would run in the node without and with the freeze.

    python bench/perf/gc_pause.py
"""
import gc
import os
import sys
import time

from tiltwing_common.processes import private_domain


def full_collection_ms() -> float:
    best = float('inf')
    for _ in range(5):
        t = time.perf_counter()
        gc.collect(2)
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def main() -> int:
    import rclpy
    from tiltwing_control.dihedral_servo_node import DihedralServoNode
    from tiltwing_control.mode_manager_node import ModeManagerNode
    from tiltwing_control.wing_sync_node import WingSyncNode
    from tiltwing_sim.sim_node import SimNode
    print(f'load average {os.getloadavg()[0]:.2f}')
    print(f'{"node":>16} {"tracked objects":>16} {"full collection":>16} {"after gc.freeze()":>18}')
    with private_domain() as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        for cls in (WingSyncNode, ModeManagerNode, DihedralServoNode, SimNode):
            gc.unfreeze()
            rclpy.init()
            node = cls()
            n_obj = len(gc.get_objects())
            before = full_collection_ms()
            gc.freeze()
            after = full_collection_ms()
            print(f'{node.get_name():>16} {n_obj:16d} {before:13.2f} ms {after:15.3f} ms')
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
