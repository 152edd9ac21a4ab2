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
from dataclasses import dataclass
from typing import Optional

from .validation import check_choice, check_finite, check_positive, check_range, check_time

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
    paper_kp_per_rad: float = 1.5
    paper_deadzone_rad: float = 10.0 * DEG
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
    integral_gain_per_rad_s: float = 0.5
    integral_max: float = 0.12
    integral_zone_rad: float = 5.0 * DEG          # integrate only this close to the setpoint
    speed_filter_s: float = 0.004                # first-order filter of the differentiated phi
    # Online branch (mechanism sign) check.
    branch_check_command: float = 0.2
    branch_check_samples: int = 8

    def __post_init__(self):
        check_choice('variant', self.variant, ('paper', 'improved'))
        check_range('phi_min_rad', self.phi_min_rad, -math.pi, 0.0)
        check_range('phi_max_rad', self.phi_max_rad, 0.0, math.pi)
        check_range('command_max', self.command_max, 0.0, 1.0)
        check_range('paper_kp_per_rad', self.paper_kp_per_rad, 0.0, 100.0)
        check_range('paper_deadzone_rad', self.paper_deadzone_rad, 0.0, math.pi / 2)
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
        check_range('integral_zone_rad', self.integral_zone_rad, 0.0, math.pi)
        check_range('speed_filter_s', self.speed_filter_s, 0.0, 1.0)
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
        # Speed: measured, or differentiated and filtered.
        if speed_rad_s is not None:
            self._speed = check_range('speed_rad_s', speed_rad_s, -1e4, 1e4)
        elif self._phi is not None and dt > 0.0:
            raw = (phi - self._phi) / dt
            a = dt / (dt + c.speed_filter_s) if c.speed_filter_s > 0 else 1.0
            self._speed += a * (raw - self._speed)
        # Online branch check: a sizeable command and the wing moving steadily the other way.
        if abs(self._last_cmd) >= c.branch_check_command and abs(self._speed) > 5 * c.moving_speed_rad_s:
            if (self._speed > 0) != (self._last_cmd * self.branch > 0):
                self._against += 1
                if self._against >= c.branch_check_samples:
                    self.branch = -self.branch
                    self._against = 0
                    self._integral = 0.0
            else:
                self._against = 0
        self._t, self._phi = t, phi
        if self._setpoint is not None and abs(sp - self._setpoint) > c.hold_band_rad:
            # New setpoint: the learned holding bias belonged to the old position.
            self._integral = 0.0
        self._setpoint = sp
        err = sp - phi
        if c.variant == 'paper':
            u_phi = 0.0 if abs(err) <= c.paper_deadzone_rad else c.paper_kp_per_rad * err
            u_phi = max(-c.command_max, min(c.command_max, u_phi))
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
                return max(-c.integral_max, min(c.integral_max, self._integral)), 'hold'
        # MOVE
        sgn = 1.0 if err >= 0 else -1.0
        v_ref = sgn * min(c.max_speed_rad_s, math.sqrt(2.0 * c.braking_accel_rad_s2 * aerr),
                          c.position_gain_per_s * aerr)
        ff = 0.0
        if abs(v_ref) > 0.0:
            ff = math.copysign(c.coulomb_command, v_ref) * min(1.0, aerr / max(c.hold_band_rad, 1e-6)) \
                + v_ref / c.speed_per_command_rad_s
        u = ff + c.speed_gain * (v_ref - speed)
        if dt > 0.0 and aerr < c.integral_zone_rad:
            self._integral += c.integral_gain_per_rad_s * err * dt
            self._integral = max(-c.integral_max, min(c.integral_max, self._integral))
        u += self._integral
        moving = abs(speed) > c.moving_speed_rad_s
        if not moving and aerr > c.settle_band_rad:
            # Stuck: kick (growing) in the direction of the error until it breaks away.
            u = sgn * max(u * sgn, self._kick)
            if dt > 0.0:
                self._kick = min(c.kick_max, self._kick + c.kick_ramp_per_s * dt)
        else:
            self._kick = c.breakaway_command
        if aerr < c.settle_band_rad and abs(speed) < c.settle_speed_rad_s:
            self._state = 'hold'
            return max(-c.integral_max, min(c.integral_max, self._integral)), 'hold'
        return max(-c.command_max, min(c.command_max, u)), 'move'
