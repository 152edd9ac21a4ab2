"""Lock-step of the plant to its command streams. Pure core (no rclpy); times are passed in.

With ``real_time_factor`` alone the plant is paced by the wall clock: when the machine is
loaded and a controller falls behind, the plant flies on with stale commands, so the closed
loop sees a latency (in simulated time) that depends on the load. The gate bounds the
actuator hop of it (not how late the nodes upstream of the actuator commands are): each
live command stream (``actuators/motor_command``, ``actuators/tilt_command``) holds the plant
once it has run ``max_lag_s`` of simulated time past the moment that stream's next message is
due, i.e. its last arrival plus its own period, learnt from the arrivals (the contract's
command messages carry no stamp; the plant's time at arrival is what counts). A stream that
stayed silent for ``stream_timeout_s`` of *wall* time no longer holds the plant (a node that
stopped publishing, e.g. in IDLE, or died), until it publishes again and its period is
learnt anew.

The plant never waits for a command that cannot come: the nodes' timers run on the plant's
/clock, so ``max_lag_s`` must cover one /clock period (checked by the node).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Dict, Iterable, Optional


@dataclass(frozen=True)
class GateConfig:
    max_lag_s: float = 0.006            # simulated time past a stream's due message, s
    stream_timeout_s: float = 1.0       # wall time of silence after which a stream stops holding, s
    min_period_s: float = 1e-4          # learnt periods are clipped to [min, max], s
    max_period_s: float = 0.1
    window: int = 16                    # arrivals the period is the median of

    def __post_init__(self):
        for name, lo, hi in (('max_lag_s', 0.0, 1.0), ('stream_timeout_s', 1e-3, 3600.0),
                             ('min_period_s', 0.0, 1.0), ('max_period_s', 1e-6, 10.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f'{name} = {v!r} outside the allowed range [{lo}, {hi}]')
        if self.min_period_s > self.max_period_s:
            raise ValueError(f'min_period_s = {self.min_period_s} above max_period_s = {self.max_period_s}')
        if not (isinstance(self.window, int) and 1 <= self.window <= 1000):
            raise ValueError(f'window = {self.window!r} outside the allowed range [1, 1000]')


class _Stream:
    def __init__(self, window: int):
        self.last_sim: Optional[float] = None
        self.last_wall: Optional[float] = None
        self.intervals: Deque[float] = deque(maxlen=window)
        self.period: Optional[float] = None       # learnt on arrival, not per integration step


class CommandGate:
    """``arrived(name, sim_s, wall_s)`` per command message; ``holding(next_sim_s, wall_s)``
    before each integration step: the name of the stream that holds the plant, or None."""

    def __init__(self, streams: Iterable[str], config: Optional[GateConfig] = None):
        self.config = config or GateConfig()
        self._streams: Dict[str, _Stream] = {n: _Stream(self.config.window) for n in streams}
        if not self._streams:
            raise ValueError('streams: at least one command stream is needed')

    def _live(self, s: _Stream, wall_s: float) -> bool:
        return s.last_wall is not None and wall_s - s.last_wall <= self.config.stream_timeout_s

    def arrived(self, name: str, sim_s: float, wall_s: float) -> None:
        if name not in self._streams:
            raise ValueError(f'stream {name!r} is not one of {sorted(self._streams)}')
        s = self._streams[name]
        if not self._live(s, wall_s):
            s.intervals.clear()                 # back after a silence: learn the period anew
            s.period = None
        elif s.last_sim is not None and sim_s > s.last_sim:
            s.intervals.append(sim_s - s.last_sim)
            iv = sorted(s.intervals)
            c = self.config
            s.period = min(max(iv[len(iv) // 2], c.min_period_s), c.max_period_s)
        s.last_sim, s.last_wall = sim_s, wall_s

    def period_s(self, name: str) -> Optional[float]:
        """The stream's learnt period (simulated s), None until two arrivals."""
        return self._streams[name].period

    def holding(self, next_sim_s: float, wall_s: float) -> Optional[str]:
        for name, s in self._streams.items():
            if not self._live(s, wall_s):
                continue
            if s.period is not None and next_sim_s > s.last_sim + s.period + self.config.max_lag_s:
                return name
        return None
