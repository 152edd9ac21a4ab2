"""Input validation with errors that name the field and the allowed range (no rclpy)."""
import math
from typing import Iterable, Optional, Sequence

import numpy as np


class InputError(ValueError):
    """A value on a ROS boundary is malformed or out of range; the message says which."""

    def __init__(self, message: str, field: str = ''):
        super().__init__(message)
        self.field = field


class RejectionThrottle:
    """Decides which rejections to log: each (source, field) at most once per period.

    Throttling per field (not per call site) means a NaN on one element never hides a
    different fault on another; `counts` keeps every rejection, logged or not.
    """

    def __init__(self, period_s: float = 1.0, clock=None):
        import time
        self.period_s = period_s
        self._clock = clock or time.monotonic
        self._last = {}
        self.counts = {}

    def should_log(self, source: str, field: str) -> bool:
        key = (source, field)
        self.counts[key] = self.counts.get(key, 0) + 1
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self.period_s:
            return False
        self._last[key] = now
        return True

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def _fmt(x: float) -> str:
    return f'{x:.6g}'


def check_vector(values: Iterable[float], field: str, length: int,
                 lo: Optional[float] = None, hi: Optional[float] = None,
                 names: Optional[Sequence[str]] = None) -> np.ndarray:
    """Return `values` as a float array, or raise InputError naming the bad element.

    `names` labels the elements in the message (e.g. ['left', 'right']); without it the
    element is called `field[i]`. Bounds are inclusive; None means unbounded.
    """
    arr = np.asarray(list(values), dtype=float)
    if arr.shape != (length,):
        raise InputError(f"field '{field}' has {arr.size} element(s); expected exactly {length}"
                         + (f" ({', '.join(names)})" if names else ''), field)
    for i, v in enumerate(arr):
        label = f'{field}[{i}]' + (f' ({names[i]})' if names else '')
        check_scalar(v, label, lo, hi)
    return arr


def check_scalar(value: float, field: str, lo: Optional[float] = None,
                 hi: Optional[float] = None) -> float:
    """Return `value` as float if finite and within [lo, hi]; otherwise raise InputError."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"field '{field}' = {value!r} is not a number", field) from None
    rng = f"[{_fmt(lo) if lo is not None else '-inf'}, {_fmt(hi) if hi is not None else 'inf'}]"
    if not math.isfinite(v):
        raise InputError(f"field '{field}' = {v} is not finite; allowed range {rng}", field)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise InputError(f"field '{field}' = {_fmt(v)} is out of range; allowed range {rng}", field)
    return v
