"""Glide-mode dihedral/anhedral position servo (one per wing). Pure core, time passed in (s).

In glide the flapping motor is a bidirectional position actuator for the leading edge: the
servo drives the normalised ESC command from the flapping-angle feedback phi toward a
setpoint. Two controllers, selected by ``variant``:

* ``'paper'``: the paper's P-controller with a +-10 deg deadzone (Sec. IV-E): zero command
  while |e| <= deadzone, otherwise ``Kp*e`` (saturated).
* ``'improved'`` (default): overcomes the transmission's static friction without limit
  cycling. A position loop produces a speed reference limited by the braking capability
  (``sqrt(2 a |e|)``), a speed loop with a friction/back-EMF feed-forward tracks it, an
  adaptive breakaway kick (ramping until the wing moves) starts it, and a HOLD state with a
  hysteresis band (enter below ``settle_band``, leave above ``hold_band``) switches the motor
  off once the wing has settled -- static friction then holds it, so there is nothing left to
  oscillate. A slow integral, frozen in HOLD and clipped below the breakaway command, learns
  a steady external load (e.g. the aerodynamic moment in wind) as a holding bias.

Mechanism sign: the Scotch yoke gives phi = o + A cos(psi) with psi advancing for a positive
command, so d(phi)/d(command) has the sign of -sin(psi): it depends on which half of the
crank turn the wing stopped in. ``branch`` (+1/-1) is that sign; set it from the PLL phase
when flapping stops (``branch_from_phase``) -- the servo also re-learns it online if the wing
moves against the command.

Geometry: with the stroke plane tilted by beta, a leading edge at phi has the dihedral
``Gamma = asin(-sin(phi) sin(beta))`` (tip up positive; see ``dihedral_for_flap_angle``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Optional, Tuple

from .validation import check_choice, check_positive, check_range, check_time

DEG = math.pi / 180.0


def branch_from_phase(phase_rad: float) -> int:
    """Sign of d(phi)/d(command) for a wing stopped at PLL phase psi (phi = o + A cos psi)."""
    psi = check_range('phase_rad', phase_rad, -2 * math.pi, 2 * math.pi)
    return 1 if -math.sin(psi) >= 0.0 else -1


def dihedral_for_flap_angle(phi_rad: float, tilt_rad: float) -> float:
    """Dihedral (rad, wing tip up positive) of a leading edge at phi in a stroke plane tilted by beta."""
    phi = check_range('phi_rad', phi_rad, -math.pi, math.pi)
    beta = check_range('tilt_rad', tilt_rad, -math.pi / 2, math.pi / 2)
    return math.asin(max(-1.0, min(1.0, -math.sin(phi) * math.sin(beta))))


def flap_angle_for_dihedral(dihedral_rad: float, tilt_rad: float) -> float:
    """Flapping angle phi (rad, |phi| <= 90 deg) giving a dihedral at tilt beta; ValueError if unreachable."""
    beta = check_range('tilt_rad', tilt_rad, -math.pi / 2, math.pi / 2)
    reach = math.asin(abs(math.sin(beta)))
    gam = check_range(f'dihedral_rad (reachable at tilt {beta:.4g} rad)', dihedral_rad, -reach, reach)
    if reach < 1e-6:
        return 0.0
    return math.asin(max(-1.0, min(1.0, -math.sin(gam) / math.sin(beta))))


@dataclass(frozen=True)
class DihedralServoConfig:
    variant: str = 'improved'                    # 'paper' | 'improved'
    # Setpoint range of the leading edge (inside the stroke, away from the dead points).
    phi_min_rad: float = -80.0 * DEG
    phi_max_rad: float = 80.0 * DEG
    command_max: float = 0.6                     # |command| limit in glide
    # --- paper: P with deadzone
    paper_kp_per_rad: float = 2.0
    paper_deadzone_rad: float = 10.0 * DEG
    paper_command_max: float = 1.0
    # --- improved
    hold_band_rad: float = 1.5 * DEG             # leave HOLD above this error
    settle_band_rad: float = 0.6 * DEG           # enter HOLD below this error ...
    settle_speed_rad_s: float = 0.3              # ... with the wing this slow
    position_gain_per_s: float = 12.0            # speed reference = gain * error (small errors)
    max_speed_rad_s: float = 6.0                 # speed reference cap
    braking_accel_rad_s2: float = 150.0          # speed reference <= sqrt(2 a |e|)
    coulomb_command: float = 0.11                # command that just keeps the wing sliding
    breakaway_command: float = 0.15              # first kick (static friction)
    kick_ramp_per_s: float = 2.0                 # kick grows while the wing does not move
    kick_max: float = 0.35
    speed_per_command_rad_s: float = 260.0       # d(phi_dot)/d(command) above the Coulomb level
    speed_gain: float = 0.01                     # command per rad/s of speed error
    moving_speed_rad_s: float = 0.2              # faster than this: the wing is moving
    integral_gain_per_rad_s: float = 0.3         # load integral: command per rad of speed error
    integral_max: float = 0.4                    # load bias limit (6 m/s wind needs ~0.2-0.3)
    hold_creep_gain: float = 10.0                # load bias gain (command per rad*s) while creeping in HOLD
    estimation_window_s: float = 0.012          # phi and phi_dot from a line fit over this window
    motion_window_s: float = 0.02                # stuck = moved less than motion_threshold in this window
    motion_threshold_rad: float = 0.6 * DEG
    # Online branch (mechanism sign) check, near the stroke reversals only.
    stroke_min_rad: float = -95.0 * DEG
    stroke_max_rad: float = 95.0 * DEG
    dead_point_zone_rad: float = 8.0 * DEG
    branch_check_command: float = 0.2
    branch_check_samples: int = 8

    def __post_init__(self):
        check_choice('variant', self.variant, ('paper', 'improved'))
        check_range('phi_min_rad', self.phi_min_rad, -math.pi, 0.0)
        check_range('phi_max_rad', self.phi_max_rad, 0.0, math.pi)
        check_range('stroke_min_rad', self.stroke_min_rad, -math.pi, self.phi_min_rad)
        check_range('stroke_max_rad', self.stroke_max_rad, self.phi_max_rad, math.pi)
        check_range('dead_point_zone_rad', self.dead_point_zone_rad, 0.0, math.pi / 4)
        check_range('command_max', self.command_max, 0.0, 1.0)
        check_range('paper_kp_per_rad', self.paper_kp_per_rad, 0.0, 100.0)
        check_range('paper_deadzone_rad', self.paper_deadzone_rad, 0.0, math.pi / 2)
        check_range('paper_command_max', self.paper_command_max, 0.0, 1.0)
        check_range('hold_band_rad', self.hold_band_rad, 0.0, math.pi / 4)
        check_range('settle_band_rad', self.settle_band_rad, 0.0, self.hold_band_rad)
        for name in ('settle_speed_rad_s', 'position_gain_per_s', 'max_speed_rad_s', 'braking_accel_rad_s2',
                     'speed_per_command_rad_s', 'moving_speed_rad_s'):
            check_positive(name, getattr(self, name), 1e5)
        for name in ('coulomb_command', 'breakaway_command', 'kick_max', 'speed_gain', 'integral_max',
                     'branch_check_command'):
            check_range(name, getattr(self, name), 0.0, 1.0)
        check_range('kick_ramp_per_s', self.kick_ramp_per_s, 0.0, 1e3)
        check_range('integral_gain_per_rad_s', self.integral_gain_per_rad_s, 0.0, 1e3)
        check_range('hold_creep_gain', self.hold_creep_gain, 0.0, 1e4)
        check_range('estimation_window_s', self.estimation_window_s, 0.0, 1.0)
        check_range('motion_window_s', self.motion_window_s, 0.0, 1.0)
        check_range('motion_threshold_rad', self.motion_threshold_rad, 0.0, math.pi / 4)
        if not (1 <= int(self.branch_check_samples) <= 1000):
            raise ValueError(f'branch_check_samples = {self.branch_check_samples} outside the allowed range [1, 1000]')


@dataclass(frozen=True)
class ServoOutput:
    command: float        # normalised ESC command for this wing's motor
    error_rad: float      # setpoint - phi
    state: str            # 'paper' | 'hold' | 'move'
    branch: int


class DihedralServo:
    def __init__(self, config: Optional[DihedralServoConfig] = None, branch: int = 1):
        self.config = config or DihedralServoConfig()
        self.branch = 1
        self.set_branch(branch)
        self.reset()

    def set_branch(self, branch: int) -> None:
        if branch not in (1, -1):
            raise ValueError(f'branch = {branch!r} is not one of 1, -1')
        self.branch = branch

    def reset(self) -> None:
        self._t: Optional[float] = None
        self._phi: Optional[float] = None
        self._speed = 0.0
        self._state = 'hold'
        self._kick = self.config.breakaway_command
        self._integral = 0.0
        self._setpoint: Optional[float] = None
        self._against = 0
        self._last_cmd = 0.0
        self._near_dead_point_t: Optional[float] = None
        self._hist: Deque[Tuple[float, float]] = deque()
        self._moving = False

    def clamp_setpoint(self, phi_sp: float) -> float:
        c = self.config
        return min(max(phi_sp, c.phi_min_rad), c.phi_max_rad)

    def update(self, t_s: float, phi_rad: float, setpoint_rad: float,
               speed_rad_s: Optional[float] = None) -> ServoOutput:
        """One step: feedback phi (and its rate if measured), setpoint phi_sp -> motor command."""
        c = self.config
        t = check_time('t_s', t_s, self._t)
        phi = check_range('phi_rad', phi_rad, -math.pi, math.pi)
        sp = check_range('setpoint_rad', setpoint_rad, c.phi_min_rad, c.phi_max_rad)
        dt = 0.0 if self._t is None else t - self._t
        # Position and speed from a least-squares line over the last few samples (the raw
        # difference quotient of a noisy sensor is useless at these speeds); motion from the
        # displacement over a longer window.
        self._hist.append((t, phi))
        horizon = max(c.estimation_window_s, c.motion_window_s)
        while self._hist and t - self._hist[0][0] > horizon + 1e-9:
            self._hist.popleft()
        win = [(ti, pi) for ti, pi in self._hist if t - ti <= c.estimation_window_s + 1e-9]
        phi_f = phi
        if len(win) >= 3:
            ts = [ti - t for ti, _ in win]
            ps = [pi for _, pi in win]
            n = len(win)
            mt, mp = sum(ts) / n, sum(ps) / n
            stt = sum((ti - mt) ** 2 for ti in ts)
            slope = sum((ti - mt) * (pi - mp) for ti, pi in zip(ts, ps)) / stt if stt > 0 else 0.0
            phi_f = mp - slope * mt
            self._speed = slope
        elif self._phi is not None and dt > 0.0:
            self._speed = (phi - self._phi) / dt
        if speed_rad_s is not None:
            self._speed = check_range('speed_rad_s', speed_rad_s, -1e4, 1e4)
        old = [pi for ti, pi in self._hist if t - ti >= c.motion_window_s - 1e-9]
        if old:
            self._moving = abs(phi_f - old[-1]) > c.motion_threshold_rad
        else:
            self._moving = abs(self._speed) > c.moving_speed_rad_s
        # Online branch check: the crank can only have changed half-turn if the wing went
        # through a stroke reversal (a dead point). Only then does a sizeable command with the
        # wing moving steadily the other way mean a flipped sign (elsewhere it is a load).
        if phi > c.stroke_max_rad - c.dead_point_zone_rad or phi < c.stroke_min_rad + c.dead_point_zone_rad:
            self._near_dead_point_t = t
        recent = self._near_dead_point_t is not None and t - self._near_dead_point_t < 0.5
        if not recent:
            self._against = 0
        elif abs(self._last_cmd) >= c.branch_check_command and abs(self._speed) > 5 * c.moving_speed_rad_s:
            if (self._speed > 0) != (self._last_cmd * self.branch > 0):
                self._against += 1
                if self._against >= c.branch_check_samples:
                    self.branch = -self.branch
                    self._against = 0
                    self._integral = 0.0
            else:
                self._against = 0
        self._t, self._phi = t, phi
        self._setpoint = sp
        err = sp - phi_f
        if c.variant == 'paper':
            err = sp - phi          # the paper's controller acts on the raw reading
            u_phi = 0.0 if abs(err) <= c.paper_deadzone_rad else c.paper_kp_per_rad * err
            u_phi = max(-c.paper_command_max, min(c.paper_command_max, u_phi))
            state = 'paper'
        else:
            u_phi, state = self._improved(err, dt)
        cmd = self.branch * u_phi
        self._last_cmd = cmd
        return ServoOutput(float(cmd), float(err), state, self.branch)

    def _improved(self, err: float, dt: float):
        c = self.config
        aerr = abs(err)
        speed = self._speed
        if self._state == 'hold':
            if aerr > c.hold_band_rad:
                self._state = 'move'
                self._kick = c.breakaway_command
            else:
                # Static friction holds the wing with the learned load bias. If an external load
                # makes it creep away from the setpoint, strengthen the bias -- only while it
                # creeps, never while it is stuck (integrating against stiction is what hunts).
                creeping_away = self._moving and speed * err < 0.0
                if creeping_away and dt > 0.0:
                    self._integral += c.hold_creep_gain * err * dt
                    self._integral = max(-c.integral_max, min(c.integral_max, self._integral))
                return self._integral, 'hold'
        # MOVE: position loop -> speed reference (braking-limited) -> speed loop with friction
        # and back-EMF feed-forward and an integral that learns the external load.
        sgn = 1.0 if err >= 0 else -1.0
        v_ref = sgn * min(c.max_speed_rad_s, math.sqrt(2.0 * c.braking_accel_rad_s2 * aerr),
                          c.position_gain_per_s * aerr)
        ff = math.copysign(c.coulomb_command, v_ref) * min(1.0, aerr / max(c.hold_band_rad, 1e-6)) \
            + v_ref / c.speed_per_command_rad_s
        v_err = v_ref - speed
        if dt > 0.0:
            self._integral += c.integral_gain_per_rad_s * v_err * dt
            self._integral = max(-c.integral_max, min(c.integral_max, self._integral))
        u = ff + c.speed_gain * v_err + self._integral
        if not self._moving and aerr > c.settle_band_rad:
            # Stuck: breakaway kick (growing until it moves) on top of what holds the load.
            u = sgn * max(u * sgn, self._kick + self._integral * sgn)
            if dt > 0.0:
                self._kick = min(c.kick_max, self._kick + c.kick_ramp_per_s * dt)
        else:
            self._kick = c.breakaway_command
        if aerr < c.settle_band_rad and not self._moving:
            self._state = 'hold'
            return self._integral, 'hold'
        return max(-c.command_max, min(c.command_max, u)), 'move'
