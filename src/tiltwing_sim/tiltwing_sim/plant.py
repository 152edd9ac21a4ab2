"""The simulated plant: two propulsion units on a rig or on a free rigid body.

API (what the ROS node calls; pure Python, no rclpy)::

    from tiltwing_sim.params import SimParams
    from tiltwing_sim.plant import Plant

    plant = Plant(SimParams.from_flat({'plant_mode': 'free'}))   # validated; ValueError names the field
    plant.step([0.9, 0.9], [0.0, 0.0])      # motor_cmd [-1, 1], tilt_cmd_rad; advances dt_s
    plant.run(100, motor_cmd, tilt_cmd)      # N steps with constant commands
    out = plant.output(detail=False)         # PlantOutput: named, unit-suffixed numpy fields
    plant.time_s                             # simulated time (s), = steps * dt_s
    plant.wind_mps = (-6.0, 0.0, 0.0)        # settable air velocity (odom; rig: base_link axes)
    plant.reset(position_m=(0, 0, 1))        # new initial state (same params; crank from mechanism.initial_crank_rad)
    plant.unit_wrench()                      # (2, 6) aerodynamic [F, T] per unit, frame S (cheap)
    plant.term_wrenches()                    # (5, 2, 6) total / drag / lift / rotational / added mass

``output()`` costs ~20 us with ``detail=False`` (joint states, unit and body
wrenches, IMU, pose, twist, momentum) and ~90 us with the per-term and
load-cell breakdown.  Commands are clamped here too (motor to [-1, 1], tilt
to +-servo.limit_rad); NaN/inf commands raise ValueError.

State per wing: crank angle psi and rate (the Scotch yoke gives
phi = phi_0 + A/2 sin psi), passive pitch theta and rate (revolute joint at
the leading edge, inelastic end stops at +-theta_max), tilt beta (servo,
rate-limited).  In 'free' mode the body carries position, attitude, total
linear momentum and angular momentum (world), integrated in momentum form so
that they are conserved exactly when aerodynamics and gravity are off.

Integrator: fixed step, one aerodynamic evaluation per step (both wings in
one numpy pass); Adams-Bashforth-3 rates and the matching third-order angle
update for the joints (AB2, then Euler, while the history since the last
event is shorter);
pitch-stop impacts located within the step with a momentum-conserving crank
impulse; release from the stop interpolated; Karnopp stick-slip for the
transmission; Lie-group Euler for the attitude.  Model, frames, signs and the
convergence study: docs/sim_model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Sequence

import numpy as np

from .aero import TERMS, BladeElementModel
from .motor import DCMotor, ideal_crank_rate
from .params import SimParams

G0 = 9.80665
_SIDE = (1.0, -1.0)   # sigma: +1 left unit, -1 right unit


def _unit_to_body(v, sigma):
    """Unit frame S -> base_link.  Left: X_S=+y, Y_S=-x; right: X_S=-y, Y_S=+x; Z_S=+z."""
    return (-sigma * v[1], sigma * v[0], v[2])


def _body_to_unit(v, sigma):
    return (sigma * v[1], -sigma * v[0], v[2])


def _quat_to_rot(q):
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _mv(R, v):
    return (R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
            R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
            R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2])


def _mtv(R, v):
    return (R[0][0] * v[0] + R[1][0] * v[1] + R[2][0] * v[2],
            R[0][1] * v[0] + R[1][1] * v[1] + R[2][1] * v[2],
            R[0][2] * v[0] + R[1][2] * v[1] + R[2][2] * v[2])


def _ab3(a0, a1, a2, rate, dt):
    """Adams-Bashforth step of a joint: (mean acceleration over the step, angle increment).

    a0, a1, a2: acceleration now, one and two steps back (None if not available since
    the last event: then AB2 with the trapezoid angle, or Euler).  The angle increment
    integrates the same extrapolated acceleration twice, so the angle is as accurate
    as the rate (third order with the full history).  At the default 1 ms step the
    DC drive's reversal (the pitch flips in ~11 steps, crank speed swinging 48-106 rad/s)
    needs the third order: AB2 changed the cycle-mean force by 0.7 % when dt was halved
    (sim_model.md, convergence).  Stable for real eigenvalues down to -6/11 per step
    (AB2: -1); the fastest at 1 ms, the free pitch's aerodynamic damping, is ~ -0.34.
    """
    if a1 is None:
        return a0, (rate + 0.5 * a0 * dt) * dt
    if a2 is None:
        inc = 1.5 * a0 - 0.5 * a1
        return inc, (rate + 0.5 * inc * dt) * dt
    return (_AB3_R0 * a0 + _AB3_R1 * a1 + _AB3_R2 * a2,
            (rate + (_AB3_A0 * a0 + _AB3_A1 * a1 + _AB3_A2 * a2) * dt) * dt)


# AB3 weights: rate (23, -16, 5)/12; angle, the same quadratic integrated twice, (19, -10, 3)/24
_AB3_R0, _AB3_R1, _AB3_R2 = 23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0
_AB3_A0, _AB3_A1, _AB3_A2 = 19.0 / 24.0, -10.0 / 24.0, 3.0 / 24.0


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@dataclass
class PlantOutput:
    """Snapshot of the plant after a step.  Arrays (2, ...) are (left, right).

    Frames: ``*_unit_*`` in each unit's frame S (left_unit / right_unit, origin
    at the centre of rotation); ``*_body_*`` in base_link, torques about the
    centre of mass; ``position_m``/``velocity_world_mps`` in odom.
    """

    time_s: float
    flap_rad: np.ndarray
    flap_rate_rad_s: np.ndarray
    flap_measured_rad: np.ndarray
    tilt_rad: np.ndarray
    tilt_rate_rad_s: np.ndarray
    tilt_measured_rad: np.ndarray
    pitch_rad: np.ndarray
    pitch_rate_rad_s: np.ndarray
    crank_rad: np.ndarray
    crank_rate_rad_s: np.ndarray
    motor_speed_rad_s: np.ndarray
    motor_voltage_v: np.ndarray
    motor_current_a: np.ndarray
    motor_torque_nm: np.ndarray
    transmission_stuck: np.ndarray
    pitch_at_stop: np.ndarray
    aero_force_unit_n: np.ndarray
    aero_torque_unit_nm: np.ndarray
    aero_force_body_n: np.ndarray
    aero_torque_body_nm: np.ndarray
    loadcell_force_unit_n: np.ndarray
    loadcell_torque_unit_nm: np.ndarray
    term_force_unit_n: Dict[str, np.ndarray]
    term_torque_unit_nm: Dict[str, np.ndarray]
    term_force_wing_n: Dict[str, np.ndarray]
    flap_axis_aero_torque_nm: np.ndarray
    position_m: np.ndarray
    orientation_xyzw: np.ndarray
    velocity_world_mps: np.ndarray
    velocity_body_mps: np.ndarray
    angular_velocity_body_rad_s: np.ndarray
    imu_specific_force_mps2: np.ndarray
    imu_angular_velocity_rad_s: np.ndarray
    linear_momentum_world_ns: np.ndarray
    angular_momentum_world_nms: np.ndarray


class Plant:
    """Two flapping propulsion units, on the rig or on a free 6-DOF body."""

    def __init__(self, params: SimParams = None):
        p = (params if params is not None else SimParams()).validate()
        self.params = p
        self.dt_s = p.dt_s
        self._free = p.plant_mode == 'free'
        self._ideal = p.motor_model == 'ideal'
        self._aero = BladeElementModel(p.wing, p.aero_model)
        self._aero_on = p.aero
        self._motors = [DCMotor.from_params(p.motor, i) for i in (0, 1)]
        w = p.wing
        m, L, r0, c = w.mass_kg, w.span_m, w.root_offset_m, w.chord_m
        self._m_w = m
        self._rbar = r0 + 0.5 * L
        self._R2 = r0 * r0 + r0 * L + L * L / 3.0
        self._If0 = m * self._R2 + p.mechanism.output_inertia_kgm2
        self._K = m * self._rbar * c / 2.0
        self._Ip = m * c * c / 3.0
        self._half_c = 0.5 * c
        self._thmax = w.pitch_limit_rad
        self._h = 0.5 * p.mechanism.amplitude_rad
        self._phi0 = tuple(p.mechanism.zero_offset_rad)
        self._g = G0 if p.gravity else 0.0
        self._servo_rate = p.servo.rate_limit_rad_s
        self._servo_lim = p.servo.limit_rad
        b = p.body
        self._mass = b.mass_kg
        self._I = tuple(b.inertia_kgm2)
        self._o = ((0.0, b.d_y_m, b.d_z_m), (0.0, -b.d_y_m, b.d_z_m))
        self._ground = self._free and b.ground_enabled
        self._cradle = self._ground and b.launch_cradle
        if self._ground:
            amp, f_hz, lo, hi = gear_stability(p)
            if amp >= 1.0:
                raise ValueError(
                    f'body.gear_damping_ns_m = {b.gear_damping_ns_m:g} N s/m with body.gear_stiffness_n_m = '
                    f'{b.gear_stiffness_n_m:g} N/m: the ground contact is unstable at dt_s = {p.dt_s:g} s (fastest '
                    f'contact mode {f_hz:.0f} Hz); allowed damping for this stiffness and step: '
                    + (f'[{lo:.3g}, {hi:.3g}] N s/m' if lo is not None else 'none (soften the gear or reduce dt_s)'))
            a, w_, h_, top = b.gear_half_length_m, b.gear_half_width_m, b.gear_height_m, b.gear_top_m
            xy = np.array([(a, w_), (a, -w_), (-a, w_), (-a, -w_)])
            self._gear_pts = np.vstack([np.column_stack([xy, np.full(4, -h_)]), np.column_stack([xy, np.full(4, top)])])
            self._gear_reach = float(np.linalg.norm(self._gear_pts, axis=1).max())
            self._gear_T = np.ascontiguousarray(self._gear_pts.T)
        self._couple = self._free and p.wing_inertia_coupling
        self._mR2 = m * self._R2
        # added-mass inertia about the flapping axis per cos^2(theta) (matches aero's phiddot term)
        self._ma_S2 = self._aero.ma * self._aero.S2 if (p.aero and p.aero_model.added_mass) else 0.0
        self._rng = np.random.default_rng(p.seed)
        self.wind_mps = p.wind_mps
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def wind_mps(self):
        return self._wind

    @wind_mps.setter
    def wind_mps(self, v):
        v = tuple(float(x) for x in v)
        if len(v) != 3 or not all(math.isfinite(x) for x in v):
            raise ValueError('wind_mps must be 3 finite numbers')
        self._wind = v

    @property
    def time_s(self) -> float:
        return self._k * self.dt_s

    def reset(self, position_m=None, orientation_xyzw=(0.0, 0.0, 0.0, 1.0),
              velocity_world_mps=(0.0, 0.0, 0.0), angular_velocity_body_rad_s=(0.0, 0.0, 0.0),
              crank_rad=None, pitch_rad=(0.0, 0.0), tilt_rad=(0.0, 0.0)):
        """New initial state.

        crank_rad None: ``mechanism.initial_crank_rad`` (wings parked at a reversal).
        position_m None: the origin, or with ``body.ground_enabled`` resting on the landing
        gear (lowest contact point at the static sag below z = 0); a pose that puts a
        contact point more than 1 mm into the ground raises ValueError.
        """
        if crank_rad is None:
            crank_rad = self.params.mechanism.initial_crank_rad
        self._k = 0
        self._psi = [float(crank_rad[0]), float(crank_rad[1])]
        self._psid = [0.0, 0.0]
        self._th = [max(-self._thmax, min(self._thmax, float(x))) for x in pitch_rad]
        self._thd = [0.0, 0.0]
        self._stuck = [True, True]
        self._locked = [False, False]
        # joint accelerations (psiddot, thetaddot) one and two steps back, for AB3; None after an event
        self._hist = [[None, None], [None, None]]
        self._hist2 = [[None, None], [None, None]]
        self._thdd_free_prev = [None, None]           # free pitch accel while locked (release timing)
        self._impact_frac = [-1.0, -1.0]              # pitch-stop impact within the last step (fraction) or -1
        self._pending = [None, None]                  # crank correction after an impact
        self._impulse = [None, None]                  # impulsive added-mass load at an impact (S frame)
        self._beta = [float(x) for x in tilt_rad]
        self._betad = [0.0, 0.0]
        self._cmd = [0.0, 0.0]
        self._volts = [math.nan, math.nan]
        self._tilt_cmd = list(self._beta)
        self._acc = [(0.0, 0.0), (0.0, 0.0)]         # (phiddot, thetaddot) at the current state
        self._motor_aux = [(math.nan, 0.0, 0.0), (math.nan, 0.0, 0.0)]  # (V, I, tau)
        self._hot = [[0.0] * 14, [0.0] * 14]
        self._raw = (None, None)
        self._loads_cache = None
        x, y, z, w = (float(v) for v in orientation_xyzw)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        self._q = (w / n, x / n, y / n, z / n)
        self._R = _quat_to_rot(self._q)
        if self._ground:
            Rm = np.array(self._R)
            lowest = float((self._gear_pts @ Rm.T)[:, 2].min())
            sag = self._mass * G0 / (4.0 * self.params.body.gear_stiffness_n_m)
            if position_m is None:
                position_m = (0.0, 0.0, -lowest - sag)
            elif float(position_m[2]) + lowest < -1e-3:
                raise ValueError(f'position_m: z = {float(position_m[2]):g} m puts the landing gear '
                                 f'{-(float(position_m[2]) + lowest) * 1e3:.1f} mm into the ground; allowed z >= '
                                 f'{-lowest - 1e-3:.4f} m for this orientation (body.ground_enabled)')
            self._anchor = np.zeros((2, len(self._gear_pts)))   # touch-down spots (x, y), odom
            self._touch = np.zeros(len(self._gear_pts), dtype=bool)
        elif position_m is None:
            position_m = (0.0, 0.0, 0.0)
        self._contact = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        # launch cradle: held until a whole crank cycle of the left wing (from the parked angle)
        # had a mean aerodynamic lift above the weight; lets go at the end of that cycle
        self._held = self._cradle
        self._release_s = None
        self._lift_impulse = 0.0
        self._lift_t0 = 0.0
        self._lift_cycles = 0
        self._psi_ref = self._psi[0]
        self._x = tuple(float(v) for v in position_m)
        self._v = tuple(float(v) for v in velocity_world_mps)
        self._w = tuple(float(v) for v in angular_velocity_body_rad_s)
        self._v_prev = self._v
        self._joint_trig()
        p_rel, h_rel = self._internal_momentum()
        M = self._mass
        Rp = _mv(self._R, p_rel)
        self._P = tuple(M * self._v[i] + Rp[i] for i in range(3))
        Iw = tuple(self._I[i] * self._w[i] for i in range(3))
        self._L = _mv(self._R, tuple(Iw[i] + h_rel[i] for i in range(3)))
        self._eval_loads()
        self._sol = [self._solve_wing(0), self._solve_wing(1)]
        self._sol_cmd = list(self._cmd)

    # ------------------------------------------------------------------ stepping
    def run(self, n_steps: int, motor_cmd: Sequence[float], tilt_cmd_rad: Sequence[float]) -> None:
        for _ in range(int(n_steps)):
            self.step(motor_cmd, tilt_cmd_rad)

    def step(self, motor_cmd: Sequence[float], tilt_cmd_rad: Sequence[float]) -> float:
        """Advance one dt_s with the given commands; returns the new time (s)."""
        dt = self.dt_s
        u0, u1 = float(motor_cmd[0]), float(motor_cmd[1])
        b0, b1 = float(tilt_cmd_rad[0]), float(tilt_cmd_rad[1])
        if not (math.isfinite(u0) and math.isfinite(u1) and math.isfinite(b0) and math.isfinite(b1)):
            raise ValueError('non-finite command')
        lim = self._servo_lim
        c0 = -1.0 if u0 < -1.0 else (1.0 if u0 > 1.0 else u0)
        c1 = -1.0 if u1 < -1.0 else (1.0 if u1 > 1.0 else u1)
        cmd = self._cmd
        if c0 != cmd[0] or c1 != cmd[1]:
            cmd = self._cmd = [c0, c1]
            self._volts = [self._motors[0].voltage(c0), self._motors[1].voltage(c1)]
        tc = self._tilt_cmd = [max(-lim, min(lim, b0)), max(-lim, min(lim, b1))]

        # loads and geometry were evaluated for the current state at the end of the last step
        # and so were the accelerations (re-solved only if the command changed)
        sol, sc = self._sol, self._sol_cmd
        if sc[0] != c0:
            sol[0] = self._solve_wing(0)
        if sc[1] != c1:
            sol[1] = self._solve_wing(1)
        self._integrate_wing(0, sol[0], dt)
        self._integrate_wing(1, sol[1], dt)
        # tilt servo: rate-limited move toward the setpoint (after the wings used beta)
        beta, betad = self._beta, self._betad
        if beta != tc or betad[0] != 0.0 or betad[1] != 0.0:
            mx = self._servo_rate * dt
            for k in (0, 1):
                d = max(-mx, min(mx, tc[k] - beta[k]))
                beta[k] += d
                betad[k] = d / dt
        self._joint_trig()
        if self._free:
            self._advance_body(dt)
        self._k += 1
        imp = self._impact_frac
        pre = (self._hot, self._geo, list(self._acc)) if (self._free and (imp[0] >= 0.0 or imp[1] >= 0.0)) else None
        self._eval_loads()
        sol = self._sol = [self._solve_wing(0), self._solve_wing(1)]
        self._sol_cmd = [c0, c1]
        if pre is not None:
            self._impact_impulse_to_body(pre, dt)
        pending = self._pending
        if pending[0] is not None or pending[1] is not None:
            for k in (0, 1):
                if pending[k] is not None:
                    tau, inc = pending[k]
                    pending[k] = None
                    da = sol[k][0] - inc
                    r = (1.0 - tau) * dt
                    self._psid[k] += da * r
                    self._psi[k] += 0.5 * da * r * r
        return self._k * dt

    def _joint_trig(self):
        """Per-wing trigonometry of the current joint state, shared by the body step and the loads."""
        h = self._h
        out = []
        for k in (0, 1):
            psi = self._psi[k]
            sp, cp = math.sin(psi), math.cos(psi)
            phi = self._phi0[k] + h * sp
            b, th = self._beta[k], self._th[k]
            out.append((sp, cp, phi, math.sin(phi), math.cos(phi), math.cos(b), _SIDE[k] * math.sin(b),
                        math.sin(th), math.cos(th)))
        self._trig = out

    def _eval_loads(self):
        """Aerodynamic section loads of both wings at the current state (one numpy pass)."""
        h = self._h
        # free stream and gravity seen by the units, base_link axes (rig: fixed body, wind in base axes)
        if self._free:
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R
            wv, v = self._wind, self._v
            e0, e1, e2 = wv[0] - v[0], wv[1] - v[1], wv[2] - v[2]
            rx, ry, rz = r00 * e0 + r10 * e1 + r20 * e2, r01 * e0 + r11 * e1 + r21 * e2, r02 * e0 + r12 * e1 + r22 * e2
            wx, wy, wz = self._w
            g = -self._g
            gx, gy, gz = r20 * g, r21 * g, r22 * g
        else:
            rx, ry, rz = self._wind
            wx = wy = wz = 0.0
            gx, gy, gz = 0.0, 0.0, -self._g
        kin = []
        geo = []
        for k in (0, 1):
            sg = _SIDE[k]
            psid = self._psid[k]
            sp, cp, phi, sf, cf, cb, sb, st, ct = self._trig[k]
            gp = h * cp
            phid = gp * psid
            _, oy, oz = self._o[k]
            # free stream at the unit origin (minus omega x o), then base -> S: (sg y, -sg x, z)
            bx, by, bz = rx - (wy * oz - wz * oy), ry + wx * oz, rz - wx * oy
            sx, sy, sz = sg * by, -sg * bx, bz
            ox_, oy_, oz_ = sg * (wy + self._betad[k]), -sg * wx, wz
            gsx, gsy, gsz = sg * gy, -sg * gx, gz
            # S -> stroke frame P (tilt about X_S by sigma*beta)
            py_, pz_ = cb * sy + sb * sz, -sb * sy + cb * sz
            qy, qz = cb * oy_ + sb * oz_, -sb * oy_ + cb * oz_
            gP = (gsx, cb * gsy + sb * gsz, -sb * gsy + cb * gsz)
            # e_r = (cf, -sg sf, 0), e_phi = (-sf, -sg cf, 0), z = (0, 0, 1)
            aj = -sf * sx - sg * cf * py_
            ar = cf * sx - sg * sf * py_
            bj = sg * qz
            bi = sg * (sf * ox_ + sg * cf * qy)
            th, thd = self._th[k], self._thd[k]
            kin.append((phid, th, thd, aj, pz_, ar, bj, bi))
            geo.append((sg, sp, cp, phi, gp, phid, sf, cf, cb, sb, gP, th, thd, st, ct))
        if self._aero_on:
            self._hot = self._aero.evaluate(kin)
            self._raw = self._aero.last_raw
        else:
            self._hot = [[0.0] * 14, [0.0] * 14]
            self._raw = (None, None)
        self._loads_cache = None
        self._geo = geo

    @property
    def _loads(self):
        """Per-term section loads (42 per wing, aero.BladeElementModel.expand), built on demand."""
        if self._loads_cache is None:
            self._loads_cache = [self._aero.expand(self._raw[0]), self._aero.expand(self._raw[1])]
        return self._loads_cache

    def _solve_wing(self, k):
        """Joint accelerations of wing k at the current state and command (no integration)."""
        ld, geo = self._hot[k], self._geo[k]
        sg, sp, cp, phi, gp, phid, sf, cf, cb, sb, gP, th, thd, st, ct = geo
        h = self._h
        psid = self._psid[k]
        gpp = -h * sp
        Ip, K, hc = self._Ip, self._K, self._half_c
        m = self._m_w
        # generalised aerodynamic forces: Q_phi = sum R_t (+ spanwise lever), Q_theta = -sum M_le;
        # the added-mass part proportional to phiddot goes into the mass matrix.
        # section blocks of 7 (F_t, F_n, R_t, R_n, M_le, F_r, C_r): drag 0, lift 7, rot 14,
        # add 21, add per unit phiddot 28, total of the first four 35
        Qphi0 = ld[2] + st * ld[6]
        Qth0 = -ld[4]
        Qphi1 = ld[9]
        Qth1 = -ld[11]
        # gravity on the wing (g in the stroke frame, basis e_r, e_phi, z)
        g_r = cf * gP[0] - sg * sf * gP[1]
        g_f = -sf * gP[0] - sg * cf * gP[1]
        g_z = gP[2]
        Qphi0 += m * (self._rbar * g_f + hc * st * g_r)
        Qth0 += m * hc * (st * g_z - ct * g_f)
        # Lagrange equations of the wing on (phi, theta) mapped to (psi, theta) by phi = g(psi)
        Jphi = self._If0 + Ip * st * st - Qphi1
        Kc = K * ct
        Kc2 = Kc + Qth1
        hvel = 2.0 * Ip * st * ct * thd * phid + K * st * thd * thd
        b2 = Qth0 + Ip * st * ct * phid * phid + Kc2 * gpp * psid * psid
        at_stop = abs(th) >= self._thmax and thd * th >= 0.0

        if self._ideal:
            phidd = gpp * psid * psid
            thdd = thdd_free = b2 / Ip
            locked = at_stop and thdd * th > 0.0
            if locked:
                thdd = 0.0
            tau_crank = Jphi * gp * phidd - gp * Kc * thdd + gp * hvel - gp * Qphi0
            self._motor_aux[k] = (math.nan, math.nan, tau_crank)
            self._acc[k] = (phidd, thdd)
            return (0.0, thdd, thdd_free, locked, False, 0.0, 0.0, 0.0)

        mot = self._motors[k]
        N = mot.gear
        om_m = N * psid
        volts = self._volts[k]
        if volts != volts:          # ESC deadband: windings open
            cur = 0.0
        else:
            cur = (volts - mot.k_t * om_m) / mot.resistance
        tau_m = mot.k_t * cur
        self._motor_aux[k] = (volts, cur, tau_m)
        M11 = mot.inertia * N * N + Jphi * gp * gp
        M12 = -Kc * gp
        M21 = -Kc2 * gp
        b1 = N * tau_m + gp * (Qphi0 - hvel) - Jphi * gp * gpp * psid * psid
        stuck = self._stuck[k]
        s = 1.0 if b1 >= 0.0 else -1.0
        if stuck:
            # crank held: the pitch moves alone; stiction supplies what keeps psi still
            thdd = thdd_free = b2 / Ip
            locked = at_stop and thdd * th > 0.0
            if locked:
                thdd = 0.0
            hold = b1 - M12 * thdd
            # the wing's share of it loads the teeth and bearings, and so their static friction
            if mot.holds(hold, hold - N * tau_m):
                self._acc[k] = (gpp * psid * psid, thdd)
                return (0.0, thdd, thdd_free, locked, True, 0.0, M11, M12)
            s = 1.0 if hold > 0 else -1.0   # breakaway
        if psid != 0.0:
            s = 1.0 if psid > 0 else -1.0
        b1f = b1 - N * (mot.tau_c * s + mot.visc * om_m)
        det = M11 * Ip - M12 * M21
        psidd = (b1f * Ip - M12 * b2) / det
        thdd = thdd_free = (M11 * b2 - M21 * b1f) / det
        locked = at_stop and thdd * th > 0.0
        if locked:
            thdd = 0.0
            psidd = b1f / M11
        self._acc[k] = (gp * psidd + gpp * psid * psid, thdd)
        return (psidd, thdd, thdd_free, locked, False, s, M11, M12)

    def _integrate_wing(self, k, sol, dt):
        psidd, thdd, thdd_free, locked, stuck, s, M11, M12 = sol
        hist, hist2 = self._hist[k], self._hist2[k]
        self._impact_frac[k] = -1.0
        self._impulse[k] = None
        if locked and not self._locked[k]:
            hist[0] = hist[1] = hist2[0] = hist2[1] = None   # the crank acceleration jumps when the pitch locks
        inc_psi = 0.0
        if self._ideal:
            psid_new = ideal_crank_rate(self.params.ideal_frequency_hz, self._cmd[k])
            self._psid[k] = psid_new
            self._psi[k] += psid_new * dt
        elif stuck:
            self._psid[k] = 0.0
            hist[0] = hist2[0] = None
        else:
            if self._stuck[k]:
                hist[0] = hist2[0] = None
            psid = self._psid[k]
            a1, a2 = hist[0], hist2[0]
            # AB3 (inlined _ab3: this is the hot path)
            if a2 is not None and a1 is not None:
                inc_psi = _AB3_R0 * psidd + _AB3_R1 * a1 + _AB3_R2 * a2
                dpsi = (psid + (_AB3_A0 * psidd + _AB3_A1 * a1 + _AB3_A2 * a2) * dt) * dt
            else:
                inc_psi, dpsi = _ab3(psidd, a1, a2, psid, dt)
            psid_new = psid + inc_psi * dt
            hist2[0] = a1
            hist[0] = psidd
            if psid_new * s < 0.0:   # friction reversed the motion within the step: stick
                psid_new = 0.0
                stuck = True
                hist[0] = hist2[0] = None
                dpsi = 0.5 * psid * dt
            self._psi[k] += dpsi
            self._psid[k] = psid_new
        self._stuck[k] = stuck
        self._locked[k] = locked
        self._integrate_pitch(k, self._th[k], self._thd[k], thdd, locked, dt,
                              None if (self._ideal or stuck) else inc_psi, thdd_free)

    def _integrate_pitch(self, k, th, thd, thdd, locked, dt, m1, thdd_free):
        hist, hist2 = self._hist[k], self._hist2[k]
        if locked:
            self._thd[k] = 0.0
            hist[1] = hist2[1] = None
            self._thdd_free_prev[k] = thdd_free
            return
        a_p = self._thdd_free_prev[k]
        self._thdd_free_prev[k] = None
        if a_p is not None and a_p * thdd < 0.0:
            # released during the previous step: thetaddot ramped from 0 at the
            # interpolated crossing; start from the state after that elapsed time
            e = thdd / (thdd - a_p) * dt
            thd = 0.5 * thdd * e
            th = th + thdd * e * e / 6.0
            hist[1] = a_p                # AB2 continues the ramp through the free value
            hist2[1] = None
        a1, a2 = hist[1], hist2[1]
        if a2 is not None and a1 is not None:
            inc = _AB3_R0 * thdd + _AB3_R1 * a1 + _AB3_R2 * a2
            dth = (thd + (_AB3_A0 * thdd + _AB3_A1 * a1 + _AB3_A2 * a2) * dt) * dt
        else:
            inc, dth = _ab3(thdd, a1, a2, thd, dt)
        thd_new = thd + inc * dt
        hist2[1] = a1
        hist[1] = thdd
        th_new = th + dth
        lim = self._thmax
        if th_new > lim or th_new < -lim:
            th_new = lim if th_new > 0 else -lim
            # fraction of the step at which the stop was hit: th + thd t + inc t^2/2 = stop
            a2, b_, c_ = 0.5 * inc * dt * dt, thd * dt, th - th_new
            if abs(a2) > 1e-15:
                sq = math.sqrt(max(0.0, b_ * b_ - 4 * a2 * c_))
                roots = [x for x in ((-b_ + sq) / (2 * a2), (-b_ - sq) / (2 * a2)) if -1e-9 <= x <= 1 + 1e-9]
                tau = min(roots) if roots else 1.0
            else:
                tau = -c_ / b_ if b_ != 0.0 else 1.0
            tau = max(0.0, min(1.0, tau))
            self._impact_frac[k] = tau
            # inelastic stop: the pitch impulse also kicks the crank (conserve p_psi),
            # with the pitch rate at the impact instant, for the rest of the step
            if m1 is not None:
                inc_psi = m1
                # mass-matrix terms at the impact instant (g' changes fast near reversal)
                psi_i = self._psi[k] - self._psid[k] * (1.0 - tau) * dt
                gpi = self._h * math.cos(psi_i)
                sl, cl = math.sin(th_new), math.cos(th_new)
                Jphi = self._If0 + self._Ip * sl * sl + self._ma_S2 * cl * cl
                M11 = self._motors[k].inertia * self._motors[k].gear ** 2 + Jphi * gpi * gpi
                M12 = -self._K * cl * gpi
                kick = M12 * (thd + inc * tau * dt) / M11
                self._psid[k] += kick
                self._psi[k] += kick * (1.0 - tau) * dt
                hist[0] = hist2[0] = None
                if self._ma_S2:
                    # the flap-rate jump changes the fluid impulse ma u_n n instantly:
                    # an impulsive added-mass load -d(ma u_n n), reported for cycle means
                    a = self._aero
                    dphid = gpi * kick
                    f = -a.ma * cl * dphid * a.S1
                    gm = -a.ma * cl * dphid * a.S2
                    self._impulse[k] = self._section_to_S(k, (f * cl, -f * sl, gm * cl, -gm * sl, 0.5 * a.c * f, 0.0, 0.0))
                # the crank acceleration also jumps (pitch coupling gone); corrected for
                # the rest of the step once the post-impact acceleration is known
                self._pending[k] = (tau, inc_psi)
            thd_new = 0.0
            hist[1] = hist2[1] = None
        self._th[k] = th_new
        self._thd[k] = thd_new

    # ------------------------------------------------------------------ body
    def _wing_frames(self, k):
        sg = _SIDE[k]
        phi = self._phi0[k] + self._h * math.sin(self._psi[k])
        b = self._beta[k]
        return sg, math.sin(phi), math.cos(phi), math.cos(b), sg * math.sin(b)

    @staticmethod
    def _basis_to_S(v, sg, sf, cf, cb, sb):
        """(e_r, e_phi, z) components -> unit frame S (through the tilt)."""
        x = v[0] * cf - v[1] * sf
        y = -sg * (v[0] * sf + v[1] * cf)
        z = v[2]
        return (x, cb * y - sb * z, sb * y + cb * z)

    def _internal_momentum(self):
        """Wings' linear and angular momentum relative to the body (base_link, about the CoM).

        Flapping and pitching only (tilt-rate terms neglected); zero unless the
        free body couples to the wing inertia."""
        if not self._couple:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        m, rb, hc, K, Ip, mR2, h = self._m_w, self._rbar, self._half_c, self._K, self._Ip, self._mR2, self._h
        px = py = pz = hx = hy = hz = 0.0
        trig, psids, thds, os_ = self._trig, self._psid, self._thd, self._o
        for k in (0, 1):
            sg = _SIDE[k]
            sp, cp, phi, sf, cf, cb, sb, st, ct = trig[k]
            phid = h * cp * psids[k]
            thd = thds[k]
            # basis (e_r, e_phi, z) components; H flips with the basis handedness
            pr, pf, pz_ = m * hc * st * phid, m * (rb * phid - hc * ct * thd), m * hc * st * thd
            Hr = -sg * (K * ct * phid - Ip * thd)
            Hf = -sg * (-K * st * thd - Ip * st * ct * phid)
            Hz = -sg * (mR2 * phid - K * ct * thd + Ip * st * st * phid)
            # basis -> P -> S -> body
            x, y = pr * cf - pf * sf, -sg * (pr * sf + pf * cf)
            pBx, pBy, pBz = -sg * (cb * y - sb * pz_), sg * x, sb * y + cb * pz_
            x, y = Hr * cf - Hf * sf, -sg * (Hr * sf + Hf * cf)
            HBx, HBy, HBz = -sg * (cb * y - sb * Hz), sg * x, sb * y + cb * Hz
            _, oy, oz = os_[k]
            px += pBx
            py += pBy
            pz += pBz
            hx += HBx + oy * pBz - oz * pBy
            hy += HBy + oz * pBx
            hz += HBz - oy * pBx
        return (px, py, pz), (hx, hy, hz)

    def _impact_impulse_to_body(self, pre, dt):
        """Free body across a pitch-stop impact within the last step: the body step used the
        pre-impact wrench for the whole step; give it the post-impact one for the rest of the
        step after the impact instant, and the impulsive added-mass load of the crank kick
        (second order per impact instead of first; study.py does the same for the rig)."""
        hot0, geo0, acc0 = pre
        dF = [0.0] * 6
        for k in (0, 1):
            tau = self._impact_frac[k]
            if tau < 0.0:
                continue
            a = self._wing_body_wrench(k, self._hot[k], self._geo[k], self._acc[k][0])
            b = self._wing_body_wrench(k, hot0[k], geo0[k], acc0[k][0])
            r = (1.0 - tau) * dt
            for i in range(6):
                dF[i] += (a[i] - b[i]) * r
            if self._impulse[k] is not None:
                (F, M), sg = self._impulse[k], _SIDE[k]
                Fb, Tb = _unit_to_body(F, sg), _unit_to_body(M, sg)
                oc = _cross(self._o[k], Fb)
                for i in range(3):
                    dF[i] += Fb[i]
                    dF[3 + i] += Tb[i] + oc[i]
        dP, dL = _mv(self._R, dF[:3]), _mv(self._R, dF[3:])
        M, I = self._mass, self._I
        self._P = tuple(self._P[i] + dP[i] for i in range(3))
        self._L = tuple(self._L[i] + dL[i] for i in range(3))
        self._v = tuple(self._v[i] + dP[i] / M for i in range(3))
        dLb = dF[3:]
        self._w = tuple(self._w[i] + dLb[i] / I[i] for i in range(3))

    def _wing_body_wrench(self, k, ld, g, a):
        """One wing's aerodynamic force and torque about the CoM, base_link (as _body_wrench)."""
        sg, sf, cf, cb, sb, st, ct = g[0], g[6], g[7], g[8], g[9], g[13], g[14]
        Ft, Fn = ld[0] + ld[7] * a, ld[1] + ld[8] * a
        Rt, Rn = ld[2] + ld[9] * a, ld[3] + ld[10] * a
        Mle, Fr, Cr = ld[4] + ld[11] * a, ld[5] + ld[12] * a, ld[6] + ld[13] * a
        x, y = Fr * cf - Ft * sf, -sg * (Fr * sf + Ft * cf)
        fx, fy, fz = -sg * (cb * y - sb * Fn), sg * x, sb * y + cb * Fn
        v0, v1, v2 = -sg * Mle, sg * (Rn + ct * Cr), -sg * (Rt + st * Cr)
        x, y = v0 * cf - v1 * sf, -sg * (v0 * sf + v1 * cf)
        _, oy, oz = self._o[k]
        return (fx, fy, fz, -sg * (cb * y - sb * v2) + oy * fz - oz * fy, sg * x + oz * fx, sb * y + cb * v2 - oy * fx)

    def _body_wrench(self):
        """Aerodynamic force and torque about the CoM on the body, base_link (inlined _section_to_S)."""
        Fx = Fy = Fz = Tx = Ty = Tz = 0.0
        for k in (0, 1):
            ld, g = self._hot[k], self._geo[k]
            a = self._acc[k][0]
            sg, sf, cf, cb, sb, st, ct = g[0], g[6], g[7], g[8], g[9], g[13], g[14]
            Ft, Fn = ld[0] + ld[7] * a, ld[1] + ld[8] * a
            Rt, Rn = ld[2] + ld[9] * a, ld[3] + ld[10] * a
            Mle, Fr, Cr = ld[4] + ld[11] * a, ld[5] + ld[12] * a, ld[6] + ld[13] * a
            x, y = Fr * cf - Ft * sf, -sg * (Fr * sf + Ft * cf)
            fx, fy, fz = -sg * (cb * y - sb * Fn), sg * x, sb * y + cb * Fn
            v0, v1, v2 = -sg * Mle, sg * (Rn + ct * Cr), -sg * (Rt + st * Cr)
            x, y = v0 * cf - v1 * sf, -sg * (v0 * sf + v1 * cf)
            _, oy, oz = self._o[k]
            Fx += fx
            Fy += fy
            Fz += fz
            Tx += -sg * (cb * y - sb * v2) + oy * fz - oz * fy
            Ty += sg * x + oz * fx
            Tz += sb * y + cb * v2 - oy * fx
        return Fx, Fy, Fz, Tx, Ty, Tz

    def _section_to_S(self, k, ld5):
        """Section loads (F_t, F_n, R_t, R_n, M_le) -> (force, torque about unit origin) in S.

        Uses the geometry at which the loads were evaluated."""
        g = self._geo[k]
        sg, sf, cf, cb, sb, st, ct = g[0], g[6], g[7], g[8], g[9], g[13], g[14]
        Ft, Fn, Rt, Rn, Mle, Fr, Cr = ld5
        # F = F_r e_r + F_t e_phi + F_n z
        # M = -sg R_t z + sg R_n e_phi - sg M_le e_r + sg C_r (cos th e_phi - sin th z)
        F = self._basis_to_S((Fr, Ft, Fn), sg, sf, cf, cb, sb)
        M = self._basis_to_S((-sg * Mle, sg * (Rn + ct * Cr), -sg * (Rt + st * Cr)), sg, sf, cf, cb, sb)
        return F, M

    def _aero_wrench_S(self, k):
        ld = self._hot[k]
        a = self._acc[k][0]
        tot = tuple(ld[i] + ld[7 + i] * a for i in range(7))
        return self._section_to_S(k, tot)

    def _advance_body(self, dt):
        """Momentum-form step: P, L (about the CoM, world) get the external wrench;
        velocity and rate follow from them minus the wings' internal momentum."""
        M = self._mass
        fx, fy, fz, tx, ty, tz = self._body_wrench()
        R = self._R
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        Fw0 = r00 * fx + r01 * fy + r02 * fz
        Fw1 = r10 * fx + r11 * fy + r12 * fz
        Fw2 = r20 * fx + r21 * fy + r22 * fz - M * self._g
        Tw0 = r00 * tx + r01 * ty + r02 * tz
        Tw1 = r10 * tx + r11 * ty + r12 * tz
        Tw2 = r20 * tx + r21 * ty + r22 * tz
        if self._held:
            self._hold_in_cradle(Fw2 + M * self._g, dt)   # aerodynamic lift only
            return
        if self._ground:
            (c0, c1, c2), (d0, d1, d2) = self._contact = self._contact_wrench()
            Fw0 += c0
            Fw1 += c1
            Fw2 += c2
            Tw0 += d0
            Tw1 += d1
            Tw2 += d2
        (P0, P1, P2), (v0, v1, v2) = self._P, self._v
        L0, L1, L2 = self._L
        # dL/dt about the moving CoM = T - v x P (exactly cancels in L + x x P)
        L0 += (Tw0 - (v1 * P2 - v2 * P1)) * dt
        L1 += (Tw1 - (v2 * P0 - v0 * P2)) * dt
        L2 += (Tw2 - (v0 * P1 - v1 * P0)) * dt
        P = (P0 + Fw0 * dt, P1 + Fw1 * dt, P2 + Fw2 * dt)
        x0, x1, x2 = self._x
        x = (x0 + v0 * dt, x1 + v1 * dt, x2 + v2 * dt)
        (px, py, pz), (hx, hy, hz) = self._internal_momentum()
        Ix, Iy, Iz = self._I
        # predictor rate with the old attitude, then q <- q exp(w dt/2)
        wx = (r00 * L0 + r10 * L1 + r20 * L2 - hx) / Ix
        wy = (r01 * L0 + r11 * L1 + r21 * L2 - hy) / Iy
        wz = (r02 * L0 + r12 * L1 + r22 * L2 - hz) / Iz
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        a = 0.5 * wn * dt
        if wn > 1e-12:
            sa = math.sin(a) / wn
            d0, d1, d2, d3 = math.cos(a), wx * sa, wy * sa, wz * sa
        else:
            d0, d1, d2, d3 = 1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt
        q0, q1, q2, q3 = self._q
        n0 = q0 * d0 - q1 * d1 - q2 * d2 - q3 * d3
        n1 = q0 * d1 + q1 * d0 + q2 * d3 - q3 * d2
        n2 = q0 * d2 - q1 * d3 + q2 * d0 + q3 * d1
        n3 = q0 * d3 + q1 * d2 - q2 * d1 + q3 * d0
        n = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        q = (n0 * n, n1 * n, n2 * n, n3 * n)
        R = _quat_to_rot(q)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        # rate and velocity consistent with the new attitude
        w = ((r00 * L0 + r10 * L1 + r20 * L2 - hx) / Ix,
             (r01 * L0 + r11 * L1 + r21 * L2 - hy) / Iy,
             (r02 * L0 + r12 * L1 + r22 * L2 - hz) / Iz)
        v = ((P[0] - (r00 * px + r01 * py + r02 * pz)) / M,
             (P[1] - (r10 * px + r11 * py + r12 * pz)) / M,
             (P[2] - (r20 * px + r21 * py + r22 * pz)) / M)
        L = (L0, L1, L2)
        self._v_prev = self._v
        self._q, self._R, self._x, self._v, self._w, self._P, self._L = q, R, x, v, w, P, L

    _NO_CONTACT = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def _hold_in_cradle(self, lift_n, dt):
        """Body held at its pose (the cradle takes every load); decide the release."""
        self._lift_impulse += lift_n * dt
        n = int(abs(self._psi[0] - self._psi_ref) // (2.0 * math.pi))
        if n > self._lift_cycles:
            t = (self._k + 1) * dt
            if self._lift_impulse / (t - self._lift_t0) > self._mass * G0:
                self._held = False
                self._release_s = t
            self._lift_impulse, self._lift_t0, self._lift_cycles = 0.0, t, n
        (px, py, pz), (hx, hy, hz) = self._internal_momentum()
        self._v_prev = self._v
        self._v = self._w = (0.0, 0.0, 0.0)
        self._P = _mv(self._R, (px, py, pz))
        self._L = _mv(self._R, (hx, hy, hz))

    @property
    def cradle_release_s(self):
        """Simulated time (s) at which the launch cradle let go, or None (not released / no cradle)."""
        return self._release_s

    @property
    def held_in_cradle(self) -> bool:
        return self._held

    def _contact_wrench(self):
        """Landing-gear contact: force and torque about the CoM (odom axes) at the current state.

        Each contact point (4 feet, 4 hull points) below z = 0 gets a spring-damper normal
        force (no adhesion) and a tangential spring-damper to the point where it touched down
        (static friction without drift), capped at mu F_n (Coulomb sliding: the anchor
        follows).  Explicit, like the rest of the body step; Plant() refuses a stiffness and
        damping that are unstable at dt_s (gear_stability)."""
        x = self._x
        if x[2] > self._gear_reach:           # no point can touch: skip the numpy work
            if self._touch.any():
                self._touch[:] = False
            return self._NO_CONTACT
        G = np.array(self._R) @ self._gear_T         # (3, n) lever arms, odom axes
        gx, gy, gz = G
        z = gz + x[2]
        touch = z < 0.0
        if not touch.any():
            self._touch = touch
            return self._NO_CONTACT
        b = self.params.body
        k, c = b.gear_stiffness_n_m, b.gear_damping_ns_m
        wx, wy, wz = _mv(self._R, self._w)
        v = self._v
        # point velocities v + w x r
        vx, vy, vz = np.array(((0.0, -wz, wy), (wz, 0.0, -wx), (-wy, wx, 0.0))) @ G + np.array(v)[:, None]
        px, py = gx + x[0], gy + x[1]
        ax, ay = self._anchor
        new = touch & ~self._touch
        if new.any():
            ax[new] = px[new]
            ay[new] = py[new]
        self._touch = touch
        fn = np.maximum(-k * z - c * vz, 0.0) * touch
        ftx = (-k * (px - ax) - c * vx) * touch
        fty = (-k * (py - ay) - c * vy) * touch
        mag = np.hypot(ftx, fty)
        lim = b.gear_friction * fn
        slip = mag > lim
        if slip.any():
            s = lim[slip] / mag[slip]
            ftx[slip] *= s
            fty[slip] *= s
            ax[slip] = px[slip] + ftx[slip] / k      # sliding: the anchor follows
            ay[slip] = py[slip] + fty[slip] / k
        F = np.array((ftx, fty, fn))
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (G @ F.T).tolist()   # sum of r_i F_j
        f0, f1, f2 = F.sum(axis=1).tolist()
        return (f0, f1, f2), (m12 - m21, m20 - m02, m01 - m10)

    @property
    def ground_contact_world(self):
        """Landing-gear contact of the last step: (force N, torque about the CoM N m), odom axes."""
        return self._contact

    @property
    def ground_contact_points(self):
        """Number of landing-gear points touching the ground after the last step's contact evaluation."""
        return int(np.count_nonzero(self._touch)) if self._ground else 0

    # ------------------------------------------------------------------ outputs
    @property
    def impact_fraction(self):
        """Per wing: fraction of the last step at which the pitch hit its stop, or -1.

        The wrench jumps there (the pitch rate drops to zero); study.py uses it
        to integrate cycle means exactly across the jump."""
        return tuple(self._impact_frac)

    @property
    def impact_impulse(self):
        """Per wing: impulsive aerodynamic load (N s, N m s; [F, T] in S) of an impact in the
        last step, or None.  The crank kick at a pitch-stop impact changes the flap rate
        instantly, hence the fluid impulse; cycle means must include it (study.py does)."""
        return tuple(None if x is None else x[0] + x[1] for x in self._impulse)

    @property
    def crank_rad(self):
        """Crank angle psi of each wing (left, right), rad, unwrapped (cheap; no output build)."""
        return tuple(self._psi)

    def term_wrenches(self):
        """(5, 2, 6) array: [total, drag, lift, rotational, added_mass] x (left, right) x
        [F_x, F_y, F_z, T_x, T_y, T_z] in frame S (N, N m), at the current state."""
        out = np.empty((5, 2, 6))
        for k in (0, 1):
            ld = self._loads[k]
            a = self._acc[k][0]
            for j in range(4):
                sec = ld[7 * j:7 * j + 7]
                if j == 3:
                    sec = [sec[i] + ld[28 + i] * a for i in range(7)]
                F, M = self._section_to_S(k, sec)
                out[j + 1, k, :3] = F
                out[j + 1, k, 3:] = M
        out[0] = out[1:].sum(axis=0)
        return out

    def unit_wrench(self):
        """Aerodynamic wrench of the last step, (2, 6) [F_x, F_y, F_z, T_x, T_y, T_z] in frame S."""
        out = np.empty((2, 6))
        for k in (0, 1):
            F, M = self._aero_wrench_S(k)
            out[k, :3] = F
            out[k, 3:] = M
        return out

    def _inertial_S(self, k):
        """(m a_cg, d/dt H_O) of wing k in S, from the last step's accelerations (rig view)."""
        sg, sf, cf, cb, sb = self._wing_frames(k)
        h = self._h
        phid = h * math.cos(self._psi[k]) * self._psid[k]
        phidd, thdd = self._acc[k]
        th, thd = self._th[k], self._thd[k]
        s, c = math.sin(th), math.cos(th)
        m, rb, hc, K, Ip = self._m_w, self._rbar, self._half_c, self._K, self._Ip
        er2 = (-phid * phid, phidd, 0.0)
        c2 = (2 * c * thd * phid + s * phidd, -c * thdd + s * thd * thd + s * phid * phid, s * thdd + c * thd * thd)
        a = tuple(rb * er2[i] + hc * c2[i] for i in range(3))
        ch = (0.0, -s, -c)
        t1 = (0.0, 0.0, phidd)
        t2 = (0.0, -c2[2], c2[1])
        t3 = _cross(ch, er2)
        t4 = _cross(ch, c2)
        mR2 = m * self._R2
        Hd = tuple(-sg * (mR2 * t1[i] + K * (t2[i] + t3[i]) + Ip * t4[i]) for i in range(3))
        return (self._basis_to_S(tuple(m * x for x in a), sg, sf, cf, cb, sb),
                self._basis_to_S(Hd, sg, sf, cf, cb, sb))

    def crank_load(self, k: int) -> Dict[str, float]:
        """Torques on wing k's crank (N m, positive driving +psi) at the current state and command.

        Keys: one per aerodynamic term (``aero_<term>``, the generalised force on phi times
        dphi/dpsi), ``gravity``, ``pitch_coupling`` (the reaction of the pitch's acceleration),
        ``inertial`` (velocity terms), ``wing`` (their sum: the wing's load on the crank), ``motor``
        (N tau_m), ``hold`` (what friction must supply to keep the crank still), and the static
        friction it may supply: ``stiction_limit`` = N tau_s + f_L |wing| (``stiction_const``,
        ``stiction_load``); ``stuck``.  What decides stick or slip in the drive, term by term.
        """
        sg, sp, cp, phi, gp, phid, sf, cf, cb, sb, gP, th, thd, st, ct = self._geo[k]
        out: Dict[str, float] = {}
        ld = self._loads[k]
        a = self._acc[k][0]
        for j, name in enumerate(TERMS):
            q = ld[7 * j + 2] + st * ld[7 * j + 6]
            if j == 3:
                q += (ld[30] + st * ld[34]) * a
            out['aero_' + name] = gp * q
        m = self._m_w
        g_r = cf * gP[0] - sg * sf * gP[1]
        g_f = -sf * gP[0] - sg * cf * gP[1]
        out['gravity'] = gp * m * (self._rbar * g_f + self._half_c * st * g_r)
        Jphi = self._If0 + self._Ip * st * st
        psid = self._psid[k]
        hvel = 2.0 * self._Ip * st * ct * thd * phid + self._K * st * thd * thd
        out['inertial'] = -gp * hvel - Jphi * gp * (-self._h * sp) * psid * psid
        out['pitch_coupling'] = self._K * ct * gp * self._sol[k][1] if not self._ideal else 0.0
        out['wing'] = sum(out[x] for x in list(out))
        if self._ideal:
            out['motor'] = out['hold'] = math.nan
            out['stiction_const'] = out['stiction_load'] = out['stiction_limit'] = 0.0
        else:
            mot = self._motors[k]
            out['motor'] = mot.gear * self._motor_aux[k][2]
            out['hold'] = out['wing'] + out['motor']
            out['stiction_const'] = mot.gear * mot.tau_s
            out['stiction_load'] = mot.load_stiction * abs(out['wing'])
            out['stiction_limit'] = out['stiction_const'] + out['stiction_load']
        out['stuck'] = float(self._stuck[k])
        return out

    def _flap_torque(self, k):
        """Aerodynamic generalised force on phi (N m), positive driving +phi."""
        ld = self._hot[k]
        st = self._geo[k][13]
        return ld[2] + st * ld[6] + (ld[9] + st * ld[13]) * self._acc[k][0]

    def output(self, detail: bool = True) -> PlantOutput:
        """Named snapshot of the current state.

        ``detail=False`` skips the per-term breakdown and the load-cell wrench
        (those fields are None) and costs about a third; the ROS node uses it
        for its streams.
        """
        h, psi, psid = self._h, self._psi, self._psid
        sp0, sp1 = math.sin(psi[0]), math.sin(psi[1])
        cp0, cp1 = math.cos(psi[0]), math.cos(psi[1])
        F0, M0 = self._aero_wrench_S(0)
        F1, M1 = self._aero_wrench_S(1)
        bf, bt = [], []
        for k, F, M in ((0, F0, M0), (1, F1, M1)):
            sg = _SIDE[k]
            Fb = _unit_to_body(F, sg)
            oc = _cross(self._o[k], Fb)
            Tb = _unit_to_body(M, sg)
            bf += Fb
            bt += (Tb[0] + oc[0], Tb[1] + oc[1], Tb[2] + oc[2])
        (vl, il, tl), (vr, ir, tr) = self._motor_aux
        v, vp, idt, R = self._v, self._v_prev, 1.0 / self.dt_s, self._R
        f_imu = _mtv(R, ((v[0] - vp[0]) * idt, (v[1] - vp[1]) * idt, (v[2] - vp[2]) * idt + self._g))
        q, x, P, L = self._q, self._x, self._P, self._L
        Lo = _cross(x, P)
        N0, N1 = self._motors[0].gear, self._motors[1].gear
        # one array, fields are views into it (building ~30 small arrays costs more than the physics);
        # layout: 0 phi, 2 phidot, 4 beta, 6 betadot, 8 theta, 10 thetadot, 12 psi, 14 psidot, 16 motor
        # speed, 18 V, 20 I, 22 tau, 24 F_S, 30 T_S, 36 F_B, 42 T_B, 48 flap torque, 50 x, 53 q, 57 v,
        # 60 v_B, 63 w, 66 f_imu, 69 w_imu, 72 P, 75 L
        A = np.array([self._phi0[0] + h * sp0, self._phi0[1] + h * sp1, h * cp0 * psid[0], h * cp1 * psid[1],
                      self._beta[0], self._beta[1], self._betad[0], self._betad[1],
                      self._th[0], self._th[1], self._thd[0], self._thd[1], psi[0], psi[1], psid[0], psid[1],
                      N0 * psid[0], N1 * psid[1], vl if vl == vl else 0.0, vr if vr == vr else 0.0,
                      il if il == il else 0.0, ir if ir == ir else 0.0, tl, tr,
                      *F0, *F1, *M0, *M1, *bf, *bt,
                      self._flap_torque(0), self._flap_torque(1),
                      *x, q[1], q[2], q[3], q[0], *v, *_mtv(R, v), *self._w, *f_imu, *self._w,
                      *P, L[0] + Lo[0], L[1] + Lo[1], L[2] + Lo[2]])
        A.setflags(write=False)   # the fields share this buffer: read-only views
        phi, beta = A[0:2], A[4:6]
        pa = self.params
        rng = self._rng
        noise = pa.joint_noise_rad
        fm = phi + rng.normal(0.0, noise, 2) if noise > 0 else phi.copy()
        tm = beta + rng.normal(0.0, noise, 2) if noise > 0 else beta.copy()
        f_i = A[66:69]
        if pa.imu_accel_noise_mps2 > 0:
            f_i = f_i + rng.normal(0.0, pa.imu_accel_noise_mps2, 3)
        w_i = A[69:72]
        if pa.imu_gyro_noise_rad_s > 0:
            w_i = w_i + rng.normal(0.0, pa.imu_gyro_noise_rad_s, 3)
        terms_F = terms_T = terms_W = lc_F = lc_T = None
        if detail:
            tw = self.term_wrenches()
            terms_F = {name: tw[j + 1, :, :3] for j, name in enumerate(TERMS)}
            terms_T = {name: tw[j + 1, :, 3:] for j, name in enumerate(TERMS)}
            terms_W = {}
            st = np.sin(A[8:10])[:, None]
            ct = np.cos(A[8:10])[:, None]
            for j, name in enumerate(TERMS):
                # wing frame: X_W = chord (-st, -ct), Z_W = normal (ct, -st) in (t, n)
                sec = np.array([self._loads[k][7 * j:7 * j + 2] for k in (0, 1)])
                if name == 'added_mass':
                    sec = sec + np.array([[self._loads[k][28] * self._acc[k][0], self._loads[k][29] * self._acc[k][0]]
                                          for k in (0, 1)])
                terms_W[name] = np.concatenate([-st * sec[:, :1] - ct * sec[:, 1:], ct * sec[:, :1] - st * sec[:, 1:]], axis=1)
            inert = [self._inertial_S(k) for k in (0, 1)]
            lc_F = A[24:30].reshape(2, 3) - np.array([i[0] for i in inert])
            lc_T = A[30:36].reshape(2, 3) - np.array([i[1] for i in inert])
        return PlantOutput(
            time_s=self.time_s, flap_rad=phi, flap_rate_rad_s=A[2:4], flap_measured_rad=fm,
            tilt_rad=beta, tilt_rate_rad_s=A[6:8], tilt_measured_rad=tm,
            pitch_rad=A[8:10], pitch_rate_rad_s=A[10:12], crank_rad=A[12:14], crank_rate_rad_s=A[14:16],
            motor_speed_rad_s=A[16:18], motor_voltage_v=A[18:20], motor_current_a=A[20:22], motor_torque_nm=A[22:24],
            transmission_stuck=np.array(self._stuck), pitch_at_stop=np.array(self._locked),
            aero_force_unit_n=A[24:30].reshape(2, 3), aero_torque_unit_nm=A[30:36].reshape(2, 3),
            aero_force_body_n=A[36:42].reshape(2, 3), aero_torque_body_nm=A[42:48].reshape(2, 3),
            loadcell_force_unit_n=lc_F, loadcell_torque_unit_nm=lc_T,
            term_force_unit_n=terms_F, term_torque_unit_nm=terms_T, term_force_wing_n=terms_W,
            flap_axis_aero_torque_nm=A[48:50],
            position_m=A[50:53], orientation_xyzw=A[53:57], velocity_world_mps=A[57:60], velocity_body_mps=A[60:63],
            angular_velocity_body_rad_s=A[63:66], imu_specific_force_mps2=f_i, imu_angular_velocity_rad_s=w_i,
            linear_momentum_world_ns=A[72:75], angular_momentum_world_nms=A[75:78],
        )


def gear_stability(params: SimParams):
    """Explicit-step stability of the landing-gear contact, resting level on its 4 feet.

    Linearised contact modes (6x6: stiffness of the feet, normal and tangential, against
    the body's mass and inertia); with damping proportional to stiffness (c/k per foot)
    each mode is s^2 + (c/k) w^2 s + w^2 = 0, and an explicit step amplifies it by
    |1 + s dt|.  Returns (largest amplification, fastest mode Hz, lowest and highest
    stable damping N s/m for this stiffness and step, or None, None).
    """
    b, dt = params.body, params.dt_s
    k = b.gear_stiffness_n_m
    K = np.zeros((6, 6))
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            px, py, pz = sx * b.gear_half_length_m, sy * b.gear_half_width_m, -b.gear_height_m
            # foot velocity = v + w x p = J [v; w]
            J = np.array([[1, 0, 0, 0, pz, -py], [0, 1, 0, -pz, 0, px], [0, 0, 1, py, -px, 0]], dtype=float)
            K += k * J.T @ J
    Minv = np.diag(1.0 / np.array([b.mass_kg] * 3 + list(b.inertia_kgm2)))
    w2 = np.linalg.eigvals(Minv @ K).real
    w2 = w2[w2 > 1e-9]

    def amplification(c):
        beta = c / k
        s = [np.roots([1.0, beta * x, x]) for x in w2]
        return float(max(abs(1.0 + r * dt) for roots in s for r in roots))

    amp = amplification(b.gear_damping_ns_m)
    grid = np.geomspace(1e-4, 1e4, 161) * k * dt
    ok = [c for c in grid if amplification(c) < 1.0]
    lo, hi = (float(min(ok)), float(max(ok))) if ok else (None, None)
    return amp, float(np.sqrt(w2.max()) / (2 * math.pi)), lo, hi


def body_inertia_estimate(params: SimParams = None, unit_mass_kg: float = 0.0055,
                          box_m=(0.020, 0.030, 0.040), n_samples: int = 720):
    """Documented estimate of the principal inertia about the CoM (base_link axes), kg m^2.

    Mass budget (Table I: 30 g total): two propulsion units (motor 3.1 g plus
    gear train, yoke and frame, ~5.5 g each) as point masses at their centres
    of rotation (0, +-D_y, D_z); two wings (uniform plates, params.wing) with
    their inertia averaged over the harmonic stroke at the pitch stops
    (theta = +-theta_max, untilted); the rest (battery, avionics, structure)
    as a uniform box ``box_m`` (x, y, z) centred on the z axis where it puts
    the total centre of mass at the origin.  Returns (Ixx, Iyy, Izz) and a
    dict of the parts.
    """
    p = params if params is not None else SimParams()
    w, b = p.wing, p.body
    M = b.mass_kg
    m_rest = M - 2 * unit_mass_kg - 2 * w.mass_kg
    if m_rest <= 0:
        raise ValueError('mass budget negative')
    # wing mass points (plate sampled on a grid) over the stroke, left wing in base_link
    r = w.root_offset_m + (np.arange(8) + 0.5) / 8 * w.span_m
    s = (np.arange(6) + 0.5) / 6 * w.chord_m
    R, S = np.meshgrid(r, s, indexing='ij')
    dm = w.mass_kg / R.size
    psi = np.linspace(0, 2 * np.pi, n_samples, endpoint=False)
    phi = 0.5 * p.mechanism.amplitude_rad * np.sin(psi)
    th = np.where(np.cos(psi) >= 0, 1.0, -1.0) * w.pitch_limit_rad
    pts = []
    for f, t in zip(phi, th):
        # LE direction (sin phi, cos phi, 0); e_phi (cos phi, -sin phi, 0); chord -cos t z - sin t e_phi
        er = np.array([np.sin(f), np.cos(f), 0.0])
        ef = np.array([np.cos(f), -np.sin(f), 0.0])
        ch = -np.cos(t) * np.array([0.0, 0.0, 1.0]) - np.sin(t) * ef
        pts.append(R[..., None] * er + S[..., None] * ch)
    pts = np.array(pts).reshape(-1, 3) + np.array([0.0, b.d_y_m, b.d_z_m])
    mirror = pts * np.array([1.0, -1.0, 1.0])
    wing_pts = np.concatenate([pts, mirror])
    wdm = 2 * w.mass_kg / len(wing_pts)
    wing_cg_z = wing_pts[:, 2].mean()
    # CoM at the origin: box height from the z balance
    z_box = -(2 * unit_mass_kg * b.d_z_m + 2 * w.mass_kg * wing_cg_z) / m_rest
    a, bb, c = box_m

    def point_I(pts_, m_):
        x, y, z = pts_[:, 0], pts_[:, 1], pts_[:, 2]
        return m_ * np.array([(y * y + z * z).sum(), (x * x + z * z).sum(), (x * x + y * y).sum()])

    I_units = point_I(np.array([[0.0, b.d_y_m, b.d_z_m], [0.0, -b.d_y_m, b.d_z_m]]), unit_mass_kg)
    I_wings = point_I(wing_pts, wdm)
    I_box = m_rest * np.array([(bb * bb + c * c) / 12 + z_box ** 2, (a * a + c * c) / 12 + z_box ** 2, (a * a + bb * bb) / 12])
    I = I_units + I_wings + I_box
    return tuple(float(x) for x in I), {'units': I_units, 'wings': I_wings, 'rest': I_box,
                                        'rest_mass_kg': m_rest, 'rest_z_m': z_box, 'wing_mean_cg_z_m': wing_cg_z}
