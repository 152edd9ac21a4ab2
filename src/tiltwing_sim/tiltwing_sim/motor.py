"""Drive models: BLDC-as-DC-motor with transmission friction, and the ideal drive.

DC model (per wing, at the motor shaft, omega_m = N dpsi/dt):

    V   = V_bus sgn(u) (|u| - u_db) / (1 - u_db)      (|u| > u_db, else open)
    I   = (V - K_e omega_m) / R                       (L/R ~ 10 us << dt: quasi-static)
    tau = K_t I,   K_t = K_e = 60 / (2 pi KV)

Friction of the whole transmission (gears, yoke, rack, sleeve bearings) is
lumped at the motor shaft: stiction tau_s (breakaway), Coulomb tau_c and
viscous b.  While stuck the crank holds until the torque needed to keep it
still exceeds N tau_s + f_L |T_w| (Karnopp stick-slip), T_w being the wing's
load torque on the crank: the tooth and bearing forces, hence their static
friction, grow with the load the train carries (f_L = 1 - static backdrive
efficiency).  Without it the 6 m/s glide wind backdrove the train, which the
paper's rig did not (Table II: wing held at 1 deg with the servo idle).
That stiction is what makes the glide-mode position servo need large
commands and overshoot (paper Sec. IV-E).  Inside the ESC deadband the
windings are open (coast, no braking).

The ideal drive imposes dpsi/dt = 2 pi f_ideal u (the paper's constant-speed
multibody motor) and reports the torque it would need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .params import MotorParams


@dataclass(frozen=True)
class DCMotor:
    """One wing's motor with its per-wing scale factors applied."""

    k_t: float          # N m/A (= K_e, V s/rad)
    resistance: float   # ohm
    v_bus: float        # V
    deadband: float     # -
    inertia: float      # kg m^2 at the motor shaft
    gear: float         # motor turns per crank turn
    tau_s: float        # N m, stiction (breakaway)
    tau_c: float        # N m, Coulomb
    visc: float         # N m s/rad
    load_stiction: float = 0.0   # -, static friction per unit of the wing's load torque on the crank

    @classmethod
    def from_params(cls, p: MotorParams, wing: int) -> 'DCMotor':
        kv = p.kv_rpm_per_v * p.kv_scale[wing]
        f = p.friction_scale[wing]
        return cls(k_t=60.0 / (2.0 * math.pi * kv), resistance=p.resistance_ohm * p.resistance_scale[wing],
                   v_bus=p.supply_voltage_v, deadband=p.deadband, inertia=p.rotor_inertia_kgm2,
                   gear=p.gear_ratio, tau_s=p.static_friction_nm * f, tau_c=p.coulomb_friction_nm * f,
                   visc=p.viscous_friction_nms * f, load_stiction=min(1.0, p.static_load_friction * f))

    def voltage(self, u: float) -> float:
        """Applied voltage (V) for a command u in [-1, 1]; NaN if open (deadband)."""
        u = max(-1.0, min(1.0, u))
        a = abs(u)
        if a <= self.deadband:
            return math.nan
        return math.copysign(self.v_bus * (a - self.deadband) / (1.0 - self.deadband), u)

    def torque(self, volts: float, omega_m: float) -> float:
        """Electromagnetic torque (N m) at shaft speed omega_m (rad/s)."""
        if volts != volts:  # open windings
            return 0.0
        return self.k_t * (volts - self.k_t * omega_m) / self.resistance

    def current(self, volts: float, omega_m: float) -> float:
        if volts != volts:
            return 0.0
        return (volts - self.k_t * omega_m) / self.resistance

    def no_load_speed(self, volts: float) -> float:
        """Shaft speed (rad/s) with no load and no friction."""
        return volts / self.k_t

    def stall_torque(self) -> float:
        return self.k_t * self.v_bus / self.resistance

    def holds(self, hold_crank_nm: float, wing_load_crank_nm: float) -> bool:
        """Stuck crank: can static friction supply ``hold_crank_nm`` (N m at the crank, what keeps
        it still) while the wing loads the crank with ``wing_load_crank_nm``?"""
        return abs(hold_crank_nm) <= self.gear * self.tau_s + self.load_stiction * abs(wing_load_crank_nm)

    def breakaway_command(self) -> float:
        """Smallest |u| whose stall torque beats stiction (unloaded mechanism)."""
        v = self.tau_s * self.resistance / self.k_t
        return self.deadband + (1.0 - self.deadband) * v / self.v_bus


def ideal_crank_rate(frequency_hz: float, u: float) -> float:
    """Ideal drive: crank rate (rad/s) = 2 pi f u, u clipped to [-1, 1]."""
    return 2.0 * math.pi * frequency_hz * max(-1.0, min(1.0, u))
