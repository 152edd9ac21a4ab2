"""Health of the wing synchronisation, from what the PLL itself observes (pure Python).

`wing_sync` reports it on ``/diagnostics``. It sees the two wing-angle estimates, the lock
and the trim it needs to hold the lock:

* a wing whose angle estimate is invalid while the PLL is enabled (sensor dropout, frozen
  value, noise burst, reset: the estimator's own checks, docs/safety.md): ERROR, naming it;
* the lock lost after it was held (not while roll priority has it on purpose), or no lock
  `acquire_warn_s` after the PLL was enabled: WARN;
* a weak motor: the synchroniser's differential trim (the steady differential the two
  motors need to flap at the same frequency: its learnt mismatch, plus the proportional
  part while the trim cannot hold the phase) above `weak_motor_fraction` of the mean demand,
  on the same side, for `weak_motor_window_s`: WARN, naming the side that needs the extra
  command. The trim compensates it up to `sync.trim_max_acquire`; the collective is what
  yields (`WingSynchroniser._apply`). A few per cent of mismatch between healthy units is
  normal and stays below the threshold; so do the trim's short excursions while acquiring.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from .validation import check_range, check_time

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}


@dataclass(frozen=True)
class SyncHealthConfig:
    weak_motor_fraction: float = 0.15   # |learnt mismatch trim| / mean demand beyond this: weak motor
    weak_motor_clear_fraction: float = 0.10   # ... and back below this to clear (hysteresis)
    weak_motor_window_s: float = 1.0    # held this long before it is reported (and before it clears)
    acquire_warn_s: float = 2.0         # enabled and never locked for this long: WARN
    min_demand: float = 0.05            # below this mean demand the fraction is not judged

    def __post_init__(self):
        check_range('weak_motor_fraction', self.weak_motor_fraction, 0.0, 10.0)
        check_range('weak_motor_clear_fraction', self.weak_motor_clear_fraction, 0.0, self.weak_motor_fraction)
        check_range('weak_motor_window_s', self.weak_motor_window_s, 0.0, 60.0)
        check_range('acquire_warn_s', self.acquire_warn_s, 0.0, 600.0)
        check_range('min_demand', self.min_demand, 0.0, 1.0)


@dataclass(frozen=True)
class SyncHealth:
    level: int
    message: str
    weak_motor: str                  # '', 'left' or 'right'
    trim_fraction: float             # trim / mean demand, signed: > 0 when the left motor gets more
    locks_lost: int                  # lock losses since start (roll priority excluded)
    events: Tuple[str, ...] = ()     # what changed at this update (for the log)
    values: Dict[str, str] = field(default_factory=dict)


class SyncHealthMonitor:
    def __init__(self, config: Optional[SyncHealthConfig] = None):
        self.config = config or SyncHealthConfig()
        self.reset()

    def reset(self) -> None:
        self._t: Optional[float] = None
        self._enabled_since: Optional[float] = None
        self._ever_locked = False
        self._was_locked = False
        self._locks_lost = 0
        self._weak = ''
        self._weak_candidate = ''
        self._weak_since: Optional[float] = None
        self._clear_since: Optional[float] = None

    def update(self, t_s: float, enabled: bool, left_valid: bool, right_valid: bool,
               locked: bool, state: str, trim: float, mismatch_trim: float,
               mean_demand: float) -> SyncHealth:
        """One observation of the synchroniser (after its update at `t_s`, s): its status'
        `trim`, `mismatch_trim` and `mean_demand` (throttle units)."""
        c = self.config
        t = check_time('t_s', t_s, self._t)
        self._t = t
        trim = float(check_range('trim', trim, -1.0, 1.0))
        mismatch_trim = float(check_range('mismatch_trim', mismatch_trim, -1.0, 1.0))
        mean_demand = float(check_range('mean_demand', mean_demand, -1.0, 1.0))
        events: List[str] = []
        if not enabled:
            self._enabled_since = None
            self._ever_locked = self._was_locked = False
        elif self._enabled_since is None:
            self._enabled_since = t
        if enabled and locked:
            self._ever_locked = True
        if enabled and self._was_locked and not locked and state != 'roll_priority':
            self._locks_lost += 1
            events.append(f'lock lost (state {state})')
        self._was_locked = bool(enabled and locked)

        # Weak motor, with a window and hysteresis on the trim.
        frac = trim / mean_demand if mean_demand >= c.min_demand else 0.0
        # left gets -trim: a negative trim is more command for the left motor
        frac = -frac
        judged = enabled and left_valid and right_valid and mean_demand >= c.min_demand
        side = ('left' if frac > 0 else 'right') if judged and abs(frac) > c.weak_motor_fraction else ''
        if side and side != self._weak:
            if side != self._weak_candidate:
                self._weak_candidate, self._weak_since = side, t
            if t - self._weak_since >= c.weak_motor_window_s:
                self._weak = side
                self._clear_since = None
                events.append(f'weak motor: {side} (needs {100 * abs(frac):.0f} % more command than the other '
                              f'to hold the phase)')
        elif not side:
            self._weak_candidate, self._weak_since = '', None
        if self._weak and judged and abs(frac) < c.weak_motor_clear_fraction:
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= c.weak_motor_window_s:
                events.append(f'weak motor {self._weak}: cleared')
                self._weak, self._clear_since = '', None
        elif self._weak:
            self._clear_since = None

        # Level and message, worst first.
        missing = [s for s, v in (('left', left_valid), ('right', right_valid)) if not v]
        if enabled and missing:
            level, msg = ERROR, f'no angle estimate: {" and ".join(missing)} wing (PLL unlocked)'
        elif enabled and self._ever_locked and not locked and state != 'roll_priority':
            level, msg = WARN, 'lock lost'
        elif (enabled and not self._ever_locked and self._enabled_since is not None
              and t - self._enabled_since >= c.acquire_warn_s):
            level, msg = WARN, f'no lock {t - self._enabled_since:.1f} s after enabling'
        elif self._weak:
            level, msg = WARN, f'weak motor: {self._weak}'
        elif not enabled:
            level, msg = OK, 'inactive'
        else:
            level, msg = OK, 'locked' if locked else state.replace('_', ' ')
        if self._weak and 'weak motor' not in msg:
            msg += f'; weak motor: {self._weak}'
        values = {'enabled': str(bool(enabled)), 'locked': str(bool(locked)), 'state': state,
                  'left_estimate_valid': str(bool(left_valid)), 'right_estimate_valid': str(bool(right_valid)),
                  'locks_lost': str(self._locks_lost), 'weak_motor': self._weak or 'none',
                  'trim_fraction': f'{frac:.4f}', 'trim': f'{trim:.4f}', 'mismatch_trim': f'{mismatch_trim:.4f}'}
        return SyncHealth(level, msg, self._weak, float(frac), self._locks_lost, tuple(events), values)
