"""Input validation shared by the control cores (no ROS imports).

Every public entry point of the cores validates its inputs with these helpers, which raise
``ValueError`` with a message naming the field, the offending value and the allowed range.
The nodes turn those messages into refusals or throttled warnings verbatim.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np


def _fmt(x: float) -> str:
    return f'{x:.6g}'


def check_finite(name: str, value) -> float:
    """Return ``value`` as a float; ValueError unless it is a finite real number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite number, got {value!r}') from None
    if not math.isfinite(v):
        raise ValueError(f'{name} must be a finite number, got {v}')
    return v


def check_range(name: str, value, lo: float, hi: float) -> float:
    """Return ``value`` as a float; ValueError unless finite and within [lo, hi]."""
    v = check_finite(name, value)
    if not (lo <= v <= hi):
        raise ValueError(f'{name} = {_fmt(v)} outside the allowed range [{_fmt(lo)}, {_fmt(hi)}]')
    return v


def check_positive(name: str, value, hi: float = math.inf) -> float:
    """Return ``value``; ValueError unless finite, > 0 and <= hi."""
    v = check_finite(name, value)
    if not (0.0 < v <= hi):
        raise ValueError(f'{name} = {_fmt(v)} outside the allowed range (0, {_fmt(hi)}]')
    return v


def check_vector(name: str, values, length: int, lo: float = -math.inf, hi: float = math.inf,
                 labels: Sequence[str] | None = None) -> np.ndarray:
    """Return ``values`` as a float array of ``length``; ValueError naming the element otherwise."""
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be {length} finite numbers, got {values!r}') from None
    if arr.size != length:
        raise ValueError(f'{name} must have exactly {length} elements, got {arr.size}')
    for i, v in enumerate(arr):
        label = f'{name}[{labels[i] if labels else i}]'
        if not math.isfinite(v):
            raise ValueError(f'{label} must be a finite number, got {v}')
        if not (lo <= v <= hi):
            raise ValueError(f'{label} = {_fmt(v)} outside the allowed range [{_fmt(lo)}, {_fmt(hi)}]')
    return arr


def check_choice(name: str, value, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f'{name} = {value!r} is not one of {", ".join(repr(c) for c in choices)}')
    return value


def check_time(name: str, t_s, previous_s: float | None = None) -> float:
    """A timestamp in seconds: finite, >= 0, and not before ``previous_s`` if given."""
    t = check_finite(name, t_s)
    if t < 0.0:
        raise ValueError(f'{name} = {_fmt(t)} outside the allowed range [0, inf)')
    if previous_s is not None and t < previous_s:
        raise ValueError(f'{name} = {_fmt(t)} is earlier than the previous time {_fmt(previous_s)} '
                         f'(allowed range [{_fmt(previous_s)}, inf))')
    return t


def wrap_pi(angle: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
