"""ROS helpers shared by the three control nodes (the package's one place for plumbing)."""

from __future__ import annotations

import math
from typing import Dict, Optional, Sequence, Tuple

from tiltwing_common.checks import InputError, RejectionThrottle
from tiltwing_common.params import ParamSpec

from .config import Spec

PI = math.pi


def param_specs(table: Sequence[Spec]) -> list:
    """tiltwing_common ParamSpecs (descriptor, range, on-set check) from a config table."""
    return [ParamSpec(s.name, s.default, s.description, s.lo, s.hi, choices=s.choices) for s in table]


class Rejections:
    """Throttled warnings for refused inputs, one per (topic, field) and second."""

    def __init__(self, node, period_s: float = 1.0):
        self._node = node
        self._throttle = RejectionThrottle(period_s)

    def __call__(self, topic: str, exc: Exception, what: str = 'rejected'):
        field = getattr(exc, 'field', '') or str(exc).split(' ')[0]
        if self._throttle.should_log(topic, field):
            n = self._throttle.counts.get((topic, field), 1)
            self._node.get_logger().warning(f'{topic}: {what} ({exc}) [{n} so far]')

    @property
    def total(self) -> int:
        return self._throttle.total


def stamp_s(header, node) -> float:
    """Measurement time of a stamped message (s, node clock); the receipt time if unstamped."""
    t = header.stamp.sec + 1e-9 * header.stamp.nanosec
    if t <= 0.0:
        return now_s(node)
    return t


def now_s(node) -> float:
    return node.get_clock().now().nanoseconds * 1e-9


def joint_samples(msg, names: Sequence[str], limit: float = PI) -> Dict[str, Tuple[float, Optional[float]]]:
    """{joint: (position, velocity or None)} for the joints of ``names`` present in a JointState.

    Raises InputError naming the field on a malformed message (length mismatch, NaN/inf,
    out of range); a message carrying none of ``names`` gives an empty dict.
    """
    if len(msg.position) != len(msg.name):
        raise InputError(f"field 'position' has {len(msg.position)} element(s) for {len(msg.name)} name(s)",
                         'position')
    has_vel = len(msg.velocity) == len(msg.name)
    out = {}
    for i, n in enumerate(msg.name):
        if n not in names:
            continue
        p = float(msg.position[i])
        if not math.isfinite(p) or abs(p) > limit:
            raise InputError(f"field 'position[{i}]' ({n}) = {p} is not finite or outside [-{limit:.4g}, {limit:.4g}] rad",
                             f'position[{i}]')
        v = float(msg.velocity[i]) if has_vel else None
        if v is not None and not math.isfinite(v):
            v = None
        out[n] = (p, v)
    return out
