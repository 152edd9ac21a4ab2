"""Shared pieces of the free-flight bench scripts: the graph's sampling as the harnesses run
it, and a virtual test stand.

The plant's own launch cradle (``body.launch_cradle``) holds the whole pose until the lift
exceeds the weight; identifying the body's response needs a hold that ends at a chosen time
and, on a gimbal, one that pins only the centre of mass. ``hold`` does that by resetting the
plant's momentum state each step (the body momenta equal to the wings' internal ones).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for _sub in ('src/tiltwing_sim', 'src/tiltwing_control', 'src/tiltwing_msgs'):
    if str(ROOT / _sub) not in sys.path:
        sys.path.insert(0, str(ROOT / _sub))

from tiltwing_sim.plant import Plant, _mv, _quat_to_rot  # noqa: E402

DT_S = 5e-4                           # plant step of the free-flight harnesses, s
JOINT_EVERY = 4                       # wings/joint_states at 500 Hz
SYNC_EVERY = 8                        # wing_sync at 250 Hz
FRONT = (math.pi / 2, math.pi / 2)    # cranks parked at the front stroke reversal


def hold(plant: Plant, rotation: bool = True, position_m=(0.0, 0.0, 1.0)) -> None:
    """Pin the body at ``position_m``, at rest. With ``rotation`` also level and not
    rotating (the stand); without it a gimbal at the centre of mass."""
    p_rel, h_rel = plant._internal_momentum()
    if rotation:
        plant._q, plant._R = (1.0, 0.0, 0.0, 0.0), _quat_to_rot((1.0, 0.0, 0.0, 0.0))
        plant._w = (0.0, 0.0, 0.0)
        plant._L = _mv(plant._R, h_rel)
    plant._x, plant._v = tuple(float(v) for v in position_m), (0.0, 0.0, 0.0)
    plant._P = _mv(plant._R, p_rel)
