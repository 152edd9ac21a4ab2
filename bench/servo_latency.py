"""How much command-path latency the glide-mode dihedral servo tolerates (simulated rig).

In the graph the servo's command travels dihedral_servo -> mode_manager -> wing_sync -> the
plant, so its position loop sees the transport and the nodes' publishing latency. This
runs the servo core (the default variant, or ``--variant paper``) on the plant's wing at the glide tilt
(40 deg) with the command delayed by a fixed time, from rest at the front stroke reversal
to a 5 deg dihedral, with the flapping-angle noise of the simulated sensor, and prints the
error at the end and the largest excursion in the last second, in still air and in the
paper's 6 m/s glide stream.

    python bench/servo_latency.py [--variant paper]
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import deque
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for sub in ('src/tiltwing_sim', 'src/tiltwing_control', 'src/tiltwing_msgs'):
    sys.path.insert(0, str(ROOT / sub))

from tiltwing_control.dihedral import DihedralServo, DihedralServoConfig, flap_angle_for_dihedral  # noqa: E402
from tiltwing_sim.params import SimParams  # noqa: E402
from tiltwing_sim.plant import Plant  # noqa: E402

SAMPLE_HZ = 500.0      # wings/joint_states of the simulated plant


def run(delay_s: float, duration_s: float = 4.0, tilt_rad: float = math.radians(40.0),
        dihedral_rad: float = math.radians(5.0), seed: int = 1, wind_mps: float = 0.0, variant: str = 'improved'):
    plant = Plant(SimParams.from_flat({'plant_mode': 'rig', 'joint_noise_rad': math.radians(0.5), 'seed': seed}))
    plant.reset(tilt_rad=(tilt_rad, tilt_rad))
    plant.wind_mps = (-wind_mps, 0.0, 0.0)
    servo = DihedralServo(DihedralServoConfig(variant=variant))
    sp = servo.clamp_setpoint(flap_angle_for_dihedral(dihedral_rad, tilt_rad))
    every = max(1, round(1.0 / (SAMPLE_HZ * plant.dt_s)))
    lag = int(round(delay_s * SAMPLE_HZ))
    queue = deque([0.0] * (lag + 1), maxlen=lag + 1)
    cmd, phi = 0.0, []
    for i in range(int(round(duration_s / plant.dt_s))):
        plant.step((cmd, 0.0), (tilt_rad, tilt_rad))
        if (i + 1) % every:
            continue
        o = plant.output(detail=False)
        queue.append(servo.update(plant.time_s, float(o.flap_measured_rad[0]), sp).command)
        cmd = queue[0]
        phi.append(float(o.flap_rad[0]))
    phi = np.array(phi)
    last = phi[-int(SAMPLE_HZ):]
    return math.degrees(abs(phi[-1] - sp)), math.degrees(np.abs(last - sp).max()), servo.config.variant


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--variant', choices=('improved', 'paper'), default='improved',
                    help="servo.variant: 'improved' (the default) or 'paper' (P with +-10 deg deadzone)")
    args = ap.parse_args(argv)
    print('air speed | command-path delay | |phi - setpoint| at 4 s | largest in the last second | variant')
    for wind in (0.0, 6.0):
        for d in (0.0, 0.004, 0.010, 0.015, 0.020, 0.030, 0.040):
            end, worst, variant = run(d, wind_mps=wind, variant=args.variant)
            print(f'{wind:5.1f} m/s | {d * 1e3:6.0f} ms          | {end:8.2f} deg            | {worst:8.2f} deg'
                  f'                 | {variant}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
