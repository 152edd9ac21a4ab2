"""Flight-mode state machine of the mode manager. Pure core: no ROS, time passed in (s).

Modes (equal to tiltwing_msgs/FlightMode): IDLE=0, HOVER=1, DIRECTIONAL=2, GLIDE=3.

A request is answered ``(accepted, reason)``; it is refused for an unknown mode, a
transition that is not allowed from the current state, or a guard that is not met. An
accepted transition runs in phases, each ramping rather than jumping:

* ``blend``: the mixer blends the effectiveness models (and trims, bounds, priorities) of the
  two modes with ``sigma`` going linearly 0 -> 1; because the bounds blend too, the motors
  and tilts ramp (e.g. motor bounds go to zero when entering glide: flapping stops).
* ``wait_stop`` (entering GLIDE): motors at zero until both wings have stopped, then the
  motors are handed to the dihedral servo and GLIDE is reported.
* ``wait_lock`` (IDLE->HOVER, GLIDE->HOVER): the wings flap and the PLL trims; HOVER is
  reported only once the PLL reports lock.

Every transition has a deadline (its timeout) and an abort target that it turns into when
the deadline passes or a guard it depends on is lost. The reported ``mode`` stays the
origin until the transition completes; ``target_mode`` is where it is going.

Stale inputs (``degraded``): in steady HOVER or DIRECTIONAL, stale wing-angle feedback, a
stale ``wing_sync`` status, or a PLL that has stayed unlocked for longer than
``lock_timeout_s`` mean the moment demands would be allocated on data nobody can vouch for.
HOVER then holds the tilts at the trim and the throttle symmetric (thrust only; the
moments are reported unallocated, the PLL keeps trying to lock); DIRECTIONAL blends back to
HOVER (and is degraded there). In GLIDE, stale feedback takes the motors from the dihedral
servo (zero command: the transmission's friction holds the wings) while the tilts keep the
glide incidence: the glide goes on as a controlled descent. Normal operation resumes as soon
as the inputs are good again. ``ModeState.degraded`` names the reason ('' when normal).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

from .validation import check_range, check_time

IDLE, HOVER, DIRECTIONAL, GLIDE = 0, 1, 2, 3
MODE_NAMES = {IDLE: 'IDLE', HOVER: 'HOVER', DIRECTIONAL: 'DIRECTIONAL', GLIDE: 'GLIDE'}
FLAPPING_MODES = (HOVER, DIRECTIONAL)


def mode_name(mode) -> str:
    return MODE_NAMES.get(mode, f'unknown({mode!r})')


@dataclass(frozen=True)
class ModeConfig:
    spin_up_s: float = 1.0              # IDLE->HOVER: motor ramp (blend IDLE->HOVER)
    lock_timeout_s: float = 5.0         # ... then wait at most this long for the PLL lock
    directional_blend_s: float = 1.5    # HOVER<->DIRECTIONAL blend
    glide_entry_s: float = 1.0          # flapping -> GLIDE blend (motors ramp to 0, tilts to incidence)
    wing_stop_timeout_s: float = 2.0    # ... then wait at most this long for the wings to stop
    glide_exit_s: float = 1.0           # GLIDE -> HOVER blend (spin-up), then wait_lock
    stop_s: float = 0.5                 # any -> IDLE ramp
    allow_glide_from_hover: bool = True
    allow_glide_from_idle: bool = False  # rig tests of the dihedral servo only
    require_lock_for_directional: bool = True

    def __post_init__(self):
        for name in ('spin_up_s', 'lock_timeout_s', 'directional_blend_s', 'glide_entry_s',
                     'wing_stop_timeout_s', 'glide_exit_s', 'stop_s'):
            check_range(name, getattr(self, name), 0.0, 60.0)


@dataclass(frozen=True)
class ModeInputs:
    """What the guards look at, refreshed by the node every cycle."""

    feedback_ok: bool = True      # wing angle samples fresh (both wings)
    pll_locked: bool = False      # the PLL reports lock (and its status is fresh)
    wings_stopped: bool = False   # both |phi_dot| below the node's threshold
    sync_fresh: bool = True       # a wing_sync status arrived within the node's timeout


@dataclass(frozen=True)
class ModeState:
    mode: int                      # reported FlightMode.mode
    target_mode: int               # reported FlightMode.target_mode (== mode when steady)
    mix_from: int                  # mixer blend: from this mode's model ...
    mix_to: int                    # ... to this one, with
    sigma: float                   # weight of mix_to in [0, 1]
    phase: str                     # 'steady' | 'blend' | 'wait_stop' | 'wait_lock'
    motor_owner: str               # 'none' | 'mixer' | 'servo'
    sync_enabled: bool             # PLL trims active
    servo_enabled: bool            # dihedral servo drives the motors
    events: Tuple[str, ...] = ()   # what happened in this update (for the log)
    degraded: str = ''             # why the safe behaviour is active ('' = normal operation)
    allocate_moments: bool = True  # False: allocate the thrust only, at the trim (moments unallocated)

    @property
    def in_transition(self) -> bool:
        return self.mode != self.target_mode or self.phase != 'steady'


@dataclass
class _Transition:
    origin: int
    target: int
    mix_from: int
    mix_to: int
    phase: str
    phase_start: float
    blend_s: float
    sigma0: float
    deadline: float
    abort_to: int
    sigma: float = 0.0
    on_timeout: str = 'abort'      # 'abort' (to abort_to) or 'finish' (report the target anyway)


class ModeMachine:
    def __init__(self, config: Optional[ModeConfig] = None, t_s: float = 0.0):
        self.config = config or ModeConfig()
        self._mode = IDLE
        self._tr: Optional[_Transition] = None
        self._t = check_time('t_s', t_s)
        self._events: List[str] = []
        self._degraded = ''
        self._unlocked_since: Optional[float] = None

    # ------------------------------------------------------------------ queries
    @property
    def mode(self) -> int:
        return self._mode

    @property
    def target_mode(self) -> int:
        return self._tr.target if self._tr else self._mode

    # ------------------------------------------------------------------ requests
    def request(self, mode, t_s: float, inputs: ModeInputs = ModeInputs()) -> Tuple[bool, str]:
        """Ask for ``mode``; returns (accepted, reason)."""
        t = check_time('t_s', t_s, self._t)
        self.update(t, inputs)
        if isinstance(mode, bool) or not isinstance(mode, int) or mode not in MODE_NAMES:
            return False, (f'unknown mode {mode!r}: allowed 0=IDLE, 1=HOVER, 2=DIRECTIONAL, 3=GLIDE')
        cur, tr = self._mode, self._tr
        name = mode_name(mode)
        if tr is not None:
            if mode == tr.target:
                return True, f'already in transition to {name}'
            if mode == IDLE:
                self._start_stop(t, 'IDLE requested')
                return True, f'stopping: ramping the motors down to IDLE within {self.config.stop_s:g} s'
            if mode == tr.origin and tr.phase == 'blend':
                self._reverse(t)
                return True, f'reversing the transition back to {name}'
            return False, (f'transition not allowed from here: {mode_name(tr.origin)} -> '
                           f'{mode_name(tr.target)} is in progress ({tr.phase}); request IDLE or wait')
        if mode == cur:
            return True, f'already in {name}'
        ok, why = self._allowed(cur, mode)
        if not ok:
            return False, f'transition not allowed from here: {mode_name(cur)} -> {name}: {why}'
        ok, why = self._guard(cur, mode, inputs)
        if not ok:
            return False, f'guard not met for {mode_name(cur)} -> {name}: {why}'
        return True, self._start(cur, mode, t)

    def _allowed(self, cur: int, mode: int) -> Tuple[bool, str]:
        c = self.config
        if mode == IDLE:
            return True, ''
        if cur == IDLE:
            if mode == HOVER:
                return True, ''
            if mode == GLIDE and c.allow_glide_from_idle:
                return True, ''
            return False, 'take off into HOVER first'
        if cur == HOVER:
            if mode == GLIDE and not c.allow_glide_from_hover:
                return False, 'glide is entered from DIRECTIONAL flight (allow_glide_from_hover is false)'
            return True, ''
        if cur == DIRECTIONAL:
            return True, ''
        if cur == GLIDE:
            if mode == HOVER:
                return True, ''
            return False, 'leave GLIDE through HOVER (spin-up and PLL lock) first'
        return False, 'unknown state'

    def _guard(self, cur: int, mode: int, inputs: ModeInputs) -> Tuple[bool, str]:
        if mode in (HOVER, GLIDE) and not inputs.feedback_ok:
            return False, 'no fresh wing-angle feedback (wings/joint_states) for both wings'
        if mode == DIRECTIONAL:
            if not inputs.feedback_ok:
                return False, 'no fresh wing-angle feedback (wings/joint_states) for both wings'
            if self.config.require_lock_for_directional and not inputs.pll_locked:
                return False, 'the wings are not synchronised (PLL not locked)'
        return True, ''

    # ------------------------------------------------------------------ transitions
    def _start(self, cur: int, mode: int, t: float) -> str:
        c = self.config
        if mode == IDLE:
            self._start_stop(t, f'{mode_name(cur)} -> IDLE requested')
            return f'stopping: ramping the motors down to IDLE within {c.stop_s:g} s'
        if cur == IDLE and mode == HOVER:
            self._tr = _Transition(IDLE, HOVER, IDLE, HOVER, 'blend', t, c.spin_up_s, 0.0,
                                   t + c.spin_up_s + c.lock_timeout_s, IDLE)
            return (f'spinning up over {c.spin_up_s:g} s, HOVER once the PLL locks '
                    f'(timeout {c.spin_up_s + c.lock_timeout_s:g} s, then IDLE)')
        if mode == DIRECTIONAL or (cur == DIRECTIONAL and mode == HOVER):
            self._tr = _Transition(cur, mode, cur, mode, 'blend', t, c.directional_blend_s, 0.0,
                                   t + c.directional_blend_s + 1.0, HOVER)
            return f'blending {mode_name(cur)} -> {mode_name(mode)} over {c.directional_blend_s:g} s'
        if mode == GLIDE:
            abort = HOVER if cur in FLAPPING_MODES else IDLE
            self._tr = _Transition(cur, GLIDE, cur, GLIDE, 'blend', t, c.glide_entry_s, 0.0,
                                   t + c.glide_entry_s + c.wing_stop_timeout_s, abort)
            return (f'entering GLIDE: flapping stops over {c.glide_entry_s:g} s, then the dihedral '
                    f'servo takes the motors (timeout {c.glide_entry_s + c.wing_stop_timeout_s:g} s, '
                    f'then {mode_name(abort)})')
        if cur == GLIDE and mode == HOVER:
            self._tr = _Transition(GLIDE, HOVER, GLIDE, HOVER, 'blend', t, c.glide_exit_s, 0.0,
                                   t + c.glide_exit_s + c.lock_timeout_s, GLIDE)
            return (f'leaving GLIDE: spinning up over {c.glide_exit_s:g} s, HOVER once the PLL locks '
                    f'(timeout {c.glide_exit_s + c.lock_timeout_s:g} s, then back to GLIDE)')
        raise AssertionError('unreachable')

    def _start_stop(self, t: float, why: str):
        tr = self._tr
        if tr is not None:
            # Blend from whichever model dominates at the moment (the mixer blends two models).
            dominant = tr.mix_to if tr.sigma >= 0.5 else tr.mix_from
        else:
            dominant = self._mode
        origin = self._mode
        if dominant == IDLE:
            self._mode, self._tr = IDLE, None
            self._events.append(f'{why}: IDLE')
            return
        self._tr = _Transition(origin, IDLE, dominant, IDLE, 'blend', t, self.config.stop_s, 0.0,
                               t + self.config.stop_s + 0.5, IDLE, on_timeout='finish')
        self._events.append(why)

    def _reverse(self, t: float):
        """Run the current blend backwards from where it is (the reported mode is unchanged)."""
        tr = self._tr
        c = self.config
        back = _Transition(self._mode, tr.origin, tr.mix_to, tr.mix_from, 'blend', t, tr.blend_s,
                           1.0 - tr.sigma, 0.0, tr.origin, on_timeout='finish')
        back.sigma = back.sigma0
        wait = {HOVER: c.lock_timeout_s, GLIDE: c.wing_stop_timeout_s}.get(tr.origin, 1.0)
        back.deadline = t + tr.blend_s * (1.0 - back.sigma0) + wait
        self._tr = back
        self._events.append(f'reversing to {mode_name(back.target)}')

    def _abort(self, t: float, why: str):
        tr = self._tr
        target = tr.abort_to
        self._events.append(f'{mode_name(tr.origin)} -> {mode_name(tr.target)} aborted ({why}); '
                            f'going to {mode_name(target)}')
        if target == IDLE:
            self._start_stop(t, 'abort')
            return
        c = self.config
        if tr.phase == 'blend' and target == tr.mix_from:
            self._reverse(t)
        elif target == GLIDE:
            self._tr = _Transition(self._mode, GLIDE, tr.mix_to, GLIDE, 'blend', t, c.glide_entry_s,
                                   0.0, t + c.glide_entry_s + c.wing_stop_timeout_s, GLIDE)
        else:   # HOVER, from a finished blend (waiting for the wings to stop)
            self._tr = _Transition(self._mode, HOVER, tr.mix_to, HOVER, 'blend', t, c.glide_exit_s,
                                   0.0, t + c.glide_exit_s + c.lock_timeout_s, HOVER)
        # The way back from an abort does not abort again: at its deadline it completes.
        self._tr.on_timeout = 'finish'

    # ------------------------------------------------------------------ stepping
    def update(self, t_s: float, inputs: ModeInputs = ModeInputs()) -> ModeState:
        t = check_time('t_s', t_s, self._t)
        self._t = t
        tr = self._tr
        if tr is not None:
            if tr.phase == 'blend':
                tr.sigma = 1.0 if tr.blend_s <= 0.0 else min(1.0, tr.sigma0 + (t - tr.phase_start) / tr.blend_s)
                if tr.sigma >= 1.0:
                    self._blend_done(t)
            tr = self._tr
            if tr is not None and tr.phase == 'wait_lock' and inputs.pll_locked:
                self._finish()
            elif tr is not None and tr.phase == 'wait_stop' and inputs.wings_stopped:
                self._finish()
            tr = self._tr
            if tr is not None and t > tr.deadline:
                what = {'wait_lock': 'no PLL lock', 'wait_stop': 'the wings did not stop'}.get(tr.phase, 'timeout')
                if tr.on_timeout == 'finish':
                    self._events.append(f'{what} by the deadline; completing {mode_name(tr.target)} anyway')
                    self._finish()
                else:
                    self._abort(t, f'{what} by the deadline')
            elif tr is not None and tr.target == DIRECTIONAL and not inputs.feedback_ok:
                self._abort(t, 'wing-angle feedback lost')
        self._update_degraded(t, inputs)
        return self._state()

    def _update_degraded(self, t: float, inputs: ModeInputs):
        """The safe behaviour for stale inputs (module docstring)."""
        tr = self._tr
        # Flying: a flapping mode, steady or blending to another flapping mode (HOVER <-> DIRECTIONAL).
        flying = self._mode in FLAPPING_MODES and (tr is None or tr.target in FLAPPING_MODES)
        gliding = self._mode == GLIDE and tr is None
        if flying and inputs.sync_fresh and not inputs.pll_locked:
            if self._unlocked_since is None:
                self._unlocked_since = t
        else:
            self._unlocked_since = None
        why = ''
        if (flying or gliding) and not inputs.feedback_ok:
            why = 'wing-angle feedback (wings/joint_states) stale'
        elif flying and not inputs.sync_fresh:
            why = 'wing_sync/status stale'
        elif flying and self._unlocked_since is not None and t - self._unlocked_since > self.config.lock_timeout_s:
            why = f'PLL unlocked for more than {self.config.lock_timeout_s:g} s'
        if why != self._degraded:
            if why:
                what = 'motors off, tilts at the glide incidence' if gliding else 'tilts at the trim, symmetric throttle'
                self._events.append(f'degraded: {why}; {what}')
            else:
                self._events.append(f'inputs good again ({self._degraded}): normal operation')
            self._degraded = why
        if not why:
            return
        # DIRECTIONAL flight does not go on with stale inputs: back to HOVER (degraded there).
        if tr is None and self._mode == DIRECTIONAL:
            self._start(DIRECTIONAL, HOVER, t)
            self._events.append('degraded in DIRECTIONAL: blending back to HOVER')
        elif tr is not None and tr.target == DIRECTIONAL and tr.phase == 'blend' and tr.on_timeout == 'abort':
            self._abort(t, why)

    @property
    def degraded(self) -> str:
        return self._degraded

    def _blend_done(self, t: float):
        tr = self._tr
        tr.sigma = 1.0
        if tr.target == HOVER and tr.mix_from in (IDLE, GLIDE):
            tr.phase, tr.phase_start = 'wait_lock', t
        elif tr.target == GLIDE:
            tr.phase, tr.phase_start = 'wait_stop', t
        else:
            self._finish()

    def _finish(self):
        tr = self._tr
        self._events.append(f'{mode_name(tr.origin)} -> {mode_name(tr.target)} complete')
        self._mode, self._tr = tr.target, None

    def _state(self) -> ModeState:
        ev, self._events = tuple(self._events), []
        tr = self._tr
        deg = self._degraded
        if tr is None:
            m = self._mode
            owner = {IDLE: 'none', GLIDE: 'servo'}.get(m, 'mixer')
            servo = m == GLIDE
            if deg and m == GLIDE:
                owner, servo = 'none', False
            return ModeState(m, m, m, m, 0.0, 'steady', owner, m in FLAPPING_MODES, servo, ev,
                             degraded=deg, allocate_moments=not deg)
        flapping_target = tr.target in FLAPPING_MODES
        if tr.target == GLIDE:
            owner, sync = ('mixer' if tr.phase == 'blend' else 'none'), False
        elif tr.target == IDLE:
            owner, sync = ('none' if tr.mix_from in (GLIDE, IDLE) else 'mixer'), False
        else:
            owner, sync = 'mixer', flapping_target
        # A degraded DIRECTIONAL -> HOVER blend back keeps the moments off. So does a take-off
        # until the lock: a sustained moment demand (roll by differential throttle) would give
        # roll priority over the phase loop, so the lock, and with it HOVER, would never come
        # (the soak's aborted take-offs, docs/safety.md); the robot is still on the ground.
        take_off = tr.origin == IDLE and tr.target == HOVER
        return ModeState(self._mode, tr.target, tr.mix_from, tr.mix_to, float(tr.sigma), tr.phase, owner,
                         sync, False, ev, degraded=deg, allocate_moments=not deg and not take_off)
