"""The simulated plant: two propulsion units on a rig or on a free rigid body.

API (what the ROS node calls; pure Python, no rclpy)::

    from tiltwing_sim.params import SimParams
    from tiltwing_sim.plant import Plant

    plant = Plant(SimParams.from_flat({'plant_mode': 'free'}))
    plant.step([0.9, 0.9], [0.0, 0.0])      # motor_cmd [-1, 1], tilt_cmd_rad; advances dt_s
    plant.run(100, motor_cmd, tilt_cmd)      # N steps with constant commands
    out = plant.output()                     # PlantOutput: named, unit-suffixed numpy fields
    plant.time_s                             # simulated time (s), = steps * dt_s
    plant.wind_mps = (6.0, 0.0, 0.0)         # settable steady wind (odom / rig axes)
    plant.reset(position_m=(0, 0, 1))        # new initial state (same params)

Commands are clamped here too (motor to [-1, 1], tilt to +-servo.limit_rad);
NaN/inf commands raise ValueError (the node rejects them before).

State per wing: crank angle psi and rate (the Scotch yoke gives
phi = phi_0 + A/2 sin psi), passive pitch theta and rate (revolute joint at the
leading edge with inelastic end stops at +-theta_max), tilt beta (servo,
rate-limited).  In 'free' mode the body has position, attitude quaternion,
total linear momentum and angular momentum (world), integrated so that
momentum is exactly conserved when aerodynamics and gravity are off.

Integrator: fixed step, semi-implicit (symplectic) Euler for the joints with
one aerodynamic evaluation per step, exact clamp + momentum-conserving
inelastic impact at the pitch stops, Karnopp stick-slip for the
transmission; the body uses a momentum-form Lie-group Euler step.  Frames,
signs and the model are documented in docs/sim_model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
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
    extra: Dict[str, float] = field(default_factory=dict)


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

    def reset(self, position_m=(0.0, 0.0, 0.0), orientation_xyzw=(0.0, 0.0, 0.0, 1.0),
              velocity_world_mps=(0.0, 0.0, 0.0), angular_velocity_body_rad_s=(0.0, 0.0, 0.0),
              crank_rad=(0.0, 0.0), pitch_rad=(0.0, 0.0), tilt_rad=(0.0, 0.0)):
        self._k = 0
        self._psi = [float(crank_rad[0]), float(crank_rad[1])]
        self._psid = [0.0, 0.0]
        self._th = [max(-self._thmax, min(self._thmax, float(x))) for x in pitch_rad]
        self._thd = [0.0, 0.0]
        self._stuck = [True, True]
        self._locked = [False, False]
        self._beta = [float(x) for x in tilt_rad]
        self._betad = [0.0, 0.0]
        self._cmd = [0.0, 0.0]
        self._tilt_cmd = list(self._beta)
        self._acc = [(0.0, 0.0), (0.0, 0.0)]         # (phiddot, thetaddot) of the last step
        self._motor_aux = [(math.nan, 0.0, 0.0), (math.nan, 0.0, 0.0)]  # (V, I, tau)
        self._loads = [[0.0] * 25, [0.0] * 25]
        self._wrench_S = [(0.0,) * 6, (0.0,) * 6]
        x, y, z, w = (float(v) for v in orientation_xyzw)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        self._q = (w / n, x / n, y / n, z / n)
        self._R = _quat_to_rot(self._q)
        self._x = tuple(float(v) for v in position_m)
        self._v = tuple(float(v) for v in velocity_world_mps)
        self._w = tuple(float(v) for v in angular_velocity_body_rad_s)
        self._f_imu = _mtv(self._R, (0.0, 0.0, self._g))
        p_rel, h_rel = self._internal_momentum()
        M = self._mass
        Rp = _mv(self._R, p_rel)
        self._P = tuple(M * self._v[i] + Rp[i] for i in range(3))
        Iw = tuple(self._I[i] * self._w[i] for i in range(3))
        self._L = _mv(self._R, tuple(Iw[i] + h_rel[i] for i in range(3)))
        self._eval_loads()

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
        self._cmd = [max(-1.0, min(1.0, u0)), max(-1.0, min(1.0, u1))]
        self._tilt_cmd = [max(-lim, min(lim, b0)), max(-lim, min(lim, b1))]

        # loads and geometry were evaluated for the current state at the end of the last step
        loads, geo = self._loads, self._geo
        for k in (0, 1):
            self._advance_wing(k, loads[k], geo[k], dt)
        if self._free:
            self._advance_body(dt)
        self._k += 1
        # tilt servo: rate-limited move toward the setpoint (after the wings used beta)
        for k in (0, 1):
            d = self._tilt_cmd[k] - self._beta[k]
            mx = self._servo_rate * dt
            d = max(-mx, min(mx, d))
            self._beta[k] += d
            self._betad[k] = d / dt
        self._eval_loads()
        return self._k * dt

    def _eval_loads(self):
        """Aerodynamic section loads of both wings at the current state (one numpy pass)."""
        h = self._h
        # body quantities seen by the wings (rig: fixed body, wind in base axes)
        if self._free:
            R = self._R
            wv = self._wind
            rel = _mtv(R, (wv[0] - self._v[0], wv[1] - self._v[1], wv[2] - self._v[2]))
            om = self._w
            g_B = _mtv(R, (0.0, 0.0, -self._g))
        else:
            rel = self._wind
            om = (0.0, 0.0, 0.0)
            g_B = (0.0, 0.0, -self._g)
        kin = []
        geo = []
        for k in (0, 1):
            sg = _SIDE[k]
            psi, psid = self._psi[k], self._psid[k]
            sp, cp = math.sin(psi), math.cos(psi)
            phi = self._phi0[k] + h * sp
            gp = h * cp
            phid = gp * psid
            o = self._o[k]
            # free stream at the unit origin and unit angular rate, body axes
            wo = _cross(om, o)
            w0 = _body_to_unit((rel[0] - wo[0], rel[1] - wo[1], rel[2] - wo[2]), sg)
            omS = _body_to_unit((om[0], om[1] + self._betad[k], om[2]), sg)
            gS = _body_to_unit(g_B, sg)
            cb, sb = math.cos(self._beta[k]), sg * math.sin(self._beta[k])
            # S -> stroke frame P (tilt about X_S by sigma*beta)
            w0P = (w0[0], cb * w0[1] + sb * w0[2], -sb * w0[1] + cb * w0[2])
            omP = (omS[0], cb * omS[1] + sb * omS[2], -sb * omS[1] + cb * omS[2])
            gP = (gS[0], cb * gS[1] + sb * gS[2], -sb * gS[1] + cb * gS[2])
            sf, cf = math.sin(phi), math.cos(phi)
            # e_r = (cf, -sg sf, 0), e_phi = (-sf, -sg cf, 0), z = (0, 0, 1)
            aj = -sf * w0P[0] - sg * cf * w0P[1]
            ar = cf * w0P[0] - sg * sf * w0P[1]
            ai = w0P[2]
            bj = sg * omP[2]
            bi = -sg * (-sf * omP[0] - sg * cf * omP[1])
            th, thd = self._th[k], self._thd[k]
            kin.append((phid, th, thd, aj, ai, ar, bj, bi))
            geo.append((sg, sp, cp, phi, gp, phid, sf, cf, cb, sb, gP, th, thd))
        if self._aero_on:
            self._loads = self._aero.evaluate(kin)
        else:
            self._loads = [[0.0] * 25, [0.0] * 25]
        self._geo = geo

    def _advance_wing(self, k, ld, geo, dt):
        sg, sp, cp, phi, gp, phid, sf, cf, cb, sb, gP, th, thd = geo
        h = self._h
        st, ct = math.sin(th), math.cos(th)
        psid = self._psid[k]
        gpp = -h * sp
        Ip, K, hc = self._Ip, self._K, self._half_c
        m = self._m_w
        # generalised aerodynamic forces: Q_phi = sum R_t, Q_theta = -sum M_le;
        # the added-mass part proportional to phiddot goes into the mass matrix
        Qphi0 = ld[2] + ld[7] + ld[12] + ld[17]
        Qth0 = -(ld[4] + ld[9] + ld[14] + ld[19])
        Qphi1 = ld[22]
        Qth1 = -ld[24]
        # gravity on the wing (g in the stroke frame, basis e_r, e_phi, z)
        g_r = cf * gP[0] - sg * sf * gP[1]
        g_f = -sf * gP[0] - sg * cf * gP[1]
        g_z = gP[2]
        Qphi0 += m * (self._rbar * g_f + hc * st * g_r)
        Qth0 += m * hc * (st * g_z - ct * g_f)
        Jphi = self._If0 + Ip * st * st - Qphi1
        Kc = K * ct
        Kc2 = Kc + Qth1
        hvel = 2.0 * Ip * st * ct * thd * phid + K * st * thd * thd
        b2 = Qth0 + Ip * st * ct * phid * phid + Kc2 * gpp * psid * psid
        at_stop = abs(th) >= self._thmax and thd * th >= 0.0

        if self._ideal:
            psid_new = ideal_crank_rate(self.params.ideal_frequency_hz, self._cmd[k])
            psidd = 0.0
            phidd = gpp * psid * psid
            thdd = (b2 + Kc2 * gp * psidd) / Ip
            locked = at_stop and thdd * th > 0.0
            if locked:
                thdd = 0.0
            tau_crank = Jphi * gp * phidd - gp * Kc * thdd + gp * hvel - gp * Qphi0
            self._motor_aux[k] = (math.nan, math.nan, tau_crank)
            self._psid[k] = psid_new
            self._psi[k] += psid_new * dt
            thd_new = 0.0 if locked else thd + thdd * dt
            self._integrate_pitch(k, th, thd_new, dt, None)
            self._acc[k] = (phidd, thdd)
            self._locked[k] = locked
            return

        mot = self._motors[k]
        N = mot.gear
        om_m = N * psid
        volts = mot.voltage(self._cmd[k])
        tau_m = mot.torque(volts, om_m)
        M11 = mot.inertia * N * N + Jphi * gp * gp
        M12 = -Kc * gp
        M21 = -Kc2 * gp
        b1 = N * tau_m + gp * (Qphi0 - hvel) - Jphi * gp * gpp * psid * psid
        stuck = self._stuck[k]
        tau_f_dir = 1.0 if b1 >= 0.0 else -1.0
        if stuck:
            # hold the crank: pitch moves alone; friction supplies what keeps psi still
            thdd = b2 / Ip
            locked = at_stop and thdd * th > 0.0
            if locked:
                thdd = 0.0
            hold = b1 - M12 * thdd
            if abs(hold) <= N * mot.tau_s:
                psidd = 0.0
                psid_new = 0.0
            else:
                stuck = False
                tau_f_dir = 1.0 if hold > 0 else -1.0
        if not stuck:
            s = (1.0 if psid > 0 else -1.0) if psid != 0.0 else tau_f_dir
            b1f = b1 - N * (mot.tau_c * s + mot.visc * om_m)
            det = M11 * Ip - M12 * M21
            psidd = (b1f * Ip - M12 * b2) / det
            thdd = (M11 * b2 - M21 * b1f) / det
            locked = at_stop and thdd * th > 0.0
            if locked:
                thdd = 0.0
                psidd = b1f / M11
            psid_new = psid + psidd * dt
            if psid_new * s < 0.0:   # friction reversed the motion: stick
                psid_new = 0.0
                stuck = True
        self._stuck[k] = stuck
        self._psid[k] = psid_new
        self._psi[k] += psid_new * dt
        I_a = mot.current(volts, om_m)
        self._motor_aux[k] = (volts, I_a, tau_m)
        thd_new = 0.0 if locked else thd + thdd * dt
        self._integrate_pitch(k, th, thd_new, dt, (M11, M12))
        self._acc[k] = (gp * psidd + gpp * psid * psid, thdd)
        self._locked[k] = locked

    def _integrate_pitch(self, k, th, thd_new, dt, m1):
        th_new = th + thd_new * dt
        lim = self._thmax
        if th_new > lim or th_new < -lim:
            th_new = lim if th_new > 0 else -lim
            # inelastic stop: the pitch impulse also kicks the crank (conserve p_psi)
            if m1 is not None and not self._stuck[k]:
                M11, M12 = m1
                self._psid[k] += M12 * thd_new / M11
            thd_new = 0.0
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
        """Wings' linear and angular momentum relative to the body (base_link, about the CoM)."""
        p_tot = [0.0, 0.0, 0.0]
        h_tot = [0.0, 0.0, 0.0]
        m, rb, hc, K, Ip = self._m_w, self._rbar, self._half_c, self._K, self._Ip
        mR2 = m * self._R2
        for k in (0, 1):
            sg, sf, cf, cb, sb = self._wing_frames(k)
            phid = self._h * math.cos(self._psi[k]) * self._psid[k]
            th, thd = self._th[k], self._thd[k]
            st, ct = math.sin(th), math.cos(th)
            pv = (m * hc * st * phid, m * (rb * phid - hc * ct * thd), m * hc * st * thd)
            Hf = (K * ct * phid - Ip * thd, -K * st * thd - Ip * st * ct * phid,
                  mR2 * phid - K * ct * thd + Ip * st * st * phid)
            Hb = (-sg * Hf[0], -sg * Hf[1], -sg * Hf[2])   # basis handedness
            pB = _unit_to_body(self._basis_to_S(pv, sg, sf, cf, cb, sb), sg)
            HB = _unit_to_body(self._basis_to_S(Hb, sg, sf, cf, cb, sb), sg)
            oc = _cross(self._o[k], pB)
            for i in range(3):
                p_tot[i] += pB[i]
                h_tot[i] += HB[i] + oc[i]
        if not (self._free and self.params.wing_inertia_coupling):
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return tuple(p_tot), tuple(h_tot)

    def _section_to_S(self, k, ld5):
        """Section loads (F_t, F_n, R_t, R_n, M_le) -> (force, torque about unit origin) in S.

        Uses the geometry at which the loads were evaluated."""
        g = self._geo[k]
        sg, sf, cf, cb, sb = g[0], g[6], g[7], g[8], g[9]
        Ft, Fn, Rt, Rn, Mle = ld5
        # F = F_t e_phi + F_n z;  M = -sg R_t z + sg R_n e_phi - sg M_le e_r
        F = self._basis_to_S((0.0, Ft, Fn), sg, sf, cf, cb, sb)
        M = self._basis_to_S((-sg * Mle, sg * Rn, -sg * Rt), sg, sf, cf, cb, sb)
        return F, M

    def _aero_wrench_S(self, k):
        ld = self._loads[k]
        phidd = self._acc[k][0]
        tot = [ld[i] + ld[5 + i] + ld[10 + i] + ld[15 + i] + ld[20 + i] * phidd for i in range(5)]
        return self._section_to_S(k, tot)

    def _advance_body(self, dt):
        M = self._mass
        F_B = [0.0, 0.0, 0.0]
        T_B = [0.0, 0.0, 0.0]
        for k in (0, 1):
            sg = _SIDE[k]
            FS, MS = self._aero_wrench_S(k)
            Fb, Mb = _unit_to_body(FS, sg), _unit_to_body(MS, sg)
            oc = _cross(self._o[k], Fb)
            for i in range(3):
                F_B[i] += Fb[i]
                T_B[i] += Mb[i] + oc[i]
        R = self._R
        Fw = _mv(R, F_B)
        Tw = _mv(R, T_B)
        P0, v0 = self._P, self._v
        P = (P0[0] + Fw[0] * dt, P0[1] + Fw[1] * dt, P0[2] + (Fw[2] - M * self._g) * dt)
        vxP = _cross(v0, P0)
        L = tuple(self._L[i] + (Tw[i] - vxP[i]) * dt for i in range(3))
        x = tuple(self._x[i] + v0[i] * dt for i in range(3))
        p_rel, h_rel = self._internal_momentum()
        I = self._I
        Lb = _mtv(R, L)
        w = tuple((Lb[i] - h_rel[i]) / I[i] for i in range(3))
        # attitude: q <- q * exp(w dt / 2)
        wn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        a = 0.5 * wn * dt
        if wn > 1e-12:
            s = math.sin(a) / wn
            dq = (math.cos(a), w[0] * s, w[1] * s, w[2] * s)
        else:
            dq = (1.0, 0.5 * w[0] * dt, 0.5 * w[1] * dt, 0.5 * w[2] * dt)
        q0 = self._q
        q = (q0[0] * dq[0] - q0[1] * dq[1] - q0[2] * dq[2] - q0[3] * dq[3],
             q0[0] * dq[1] + q0[1] * dq[0] + q0[2] * dq[3] - q0[3] * dq[2],
             q0[0] * dq[2] - q0[1] * dq[3] + q0[2] * dq[0] + q0[3] * dq[1],
             q0[0] * dq[3] + q0[1] * dq[2] - q0[2] * dq[1] + q0[3] * dq[0])
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q = (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
        R = _quat_to_rot(q)
        Lb = _mtv(R, L)
        w = tuple((Lb[i] - h_rel[i]) / I[i] for i in range(3))
        Rp = _mv(R, p_rel)
        v = tuple((P[i] - Rp[i]) / M for i in range(3))
        if self.params.body.ground_enabled and x[2] <= 0.0 and v[2] <= 0.0:
            # resting on the ground: inelastic, no sliding, no rotation
            x = (x[0], x[1], 0.0)
            v = (0.0, 0.0, 0.0)
            P = Rp
            w = (0.0, 0.0, 0.0)
            L = _mv(R, h_rel)
        a_w = tuple((v[i] - v0[i]) / dt for i in range(3))
        self._f_imu = _mtv(R, (a_w[0], a_w[1], a_w[2] + self._g))
        self._q, self._R, self._x, self._v, self._w, self._P, self._L = q, R, x, v, w, P, L

    # ------------------------------------------------------------------ outputs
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

    def output(self) -> PlantOutput:
        """Build the named output snapshot (costs ~100 us: call it at publish rate)."""
        h = self._h
        phi = np.array([self._phi0[k] + h * math.sin(self._psi[k]) for k in (0, 1)])
        phid = np.array([h * math.cos(self._psi[k]) * self._psid[k] for k in (0, 1)])
        beta = np.array(self._beta)
        wrench = self.unit_wrench()
        terms_F, terms_T, terms_W = {}, {}, {}
        for j, name in enumerate(TERMS):
            F = np.empty((2, 3))
            T = np.empty((2, 3))
            Wf = np.empty((2, 2))
            for k in (0, 1):
                ld = self._loads[k]
                sec = ld[5 * j:5 * j + 5]
                if name == 'added_mass':
                    sec = [sec[i] + ld[20 + i] * self._acc[k][0] for i in range(5)]
                f, t = self._section_to_S(k, sec)
                F[k], T[k] = f, t
                st, ct = math.sin(self._th[k]), math.cos(self._th[k])
                # wing frame: X_W = chord (-st, -ct), Z_W = normal (ct, -st) in (t, n)
                Wf[k] = (-st * sec[0] - ct * sec[1], ct * sec[0] - st * sec[1])
            terms_F[name], terms_T[name], terms_W[name] = F, T, Wf
        body_F = np.empty((2, 3))
        body_T = np.empty((2, 3))
        lc_F = np.empty((2, 3))
        lc_T = np.empty((2, 3))
        for k in (0, 1):
            sg = _SIDE[k]
            Fb = _unit_to_body(wrench[k, :3], sg)
            Tb = _unit_to_body(wrench[k, 3:], sg)
            body_F[k] = Fb
            body_T[k] = np.add(Tb, _cross(self._o[k], Fb))
            ma, Hd = self._inertial_S(k)
            lc_F[k] = wrench[k, :3] - np.array(ma)
            lc_T[k] = wrench[k, 3:] - np.array(Hd)
        volts = np.array([a[0] for a in self._motor_aux])
        rng = self._rng
        pa = self.params
        noise = pa.joint_noise_rad
        fm = phi + (rng.normal(0.0, noise, 2) if noise > 0 else 0.0)
        tm = beta + (rng.normal(0.0, noise, 2) if noise > 0 else 0.0)
        f_imu = np.array(self._f_imu)
        if pa.imu_accel_noise_mps2 > 0:
            f_imu = f_imu + rng.normal(0.0, pa.imu_accel_noise_mps2, 3)
        w_imu = np.array(self._w)
        if pa.imu_gyro_noise_rad_s > 0:
            w_imu = w_imu + rng.normal(0.0, pa.imu_gyro_noise_rad_s, 3)
        q = self._q
        gear = np.array([m.gear for m in self._motors])
        return PlantOutput(
            time_s=self.time_s, flap_rad=phi, flap_rate_rad_s=phid, flap_measured_rad=fm,
            tilt_rad=beta, tilt_rate_rad_s=np.array(self._betad), tilt_measured_rad=tm,
            pitch_rad=np.array(self._th), pitch_rate_rad_s=np.array(self._thd),
            crank_rad=np.array(self._psi), crank_rate_rad_s=np.array(self._psid),
            motor_speed_rad_s=gear * np.array(self._psid), motor_voltage_v=np.nan_to_num(volts),
            motor_current_a=np.nan_to_num(np.array([a[1] for a in self._motor_aux])),
            motor_torque_nm=np.array([a[2] for a in self._motor_aux]),
            transmission_stuck=np.array(self._stuck), pitch_at_stop=np.array(self._locked),
            aero_force_unit_n=wrench[:, :3].copy(), aero_torque_unit_nm=wrench[:, 3:].copy(),
            aero_force_body_n=body_F, aero_torque_body_nm=body_T,
            loadcell_force_unit_n=lc_F, loadcell_torque_unit_nm=lc_T,
            term_force_unit_n=terms_F, term_torque_unit_nm=terms_T, term_force_wing_n=terms_W,
            flap_axis_aero_torque_nm=np.array([sum(self._loads[k][2 + 5 * j] for j in range(4))
                                               + self._loads[k][22] * self._acc[k][0] for k in (0, 1)]),
            position_m=np.array(self._x), orientation_xyzw=np.array([q[1], q[2], q[3], q[0]]),
            velocity_world_mps=np.array(self._v), velocity_body_mps=np.array(_mtv(self._R, self._v)),
            angular_velocity_body_rad_s=np.array(self._w),
            imu_specific_force_mps2=f_imu, imu_angular_velocity_rad_s=w_imu,
            linear_momentum_world_ns=np.array(self._P),
            angular_momentum_world_nms=np.add(self._L, np.cross(self._x, self._P)),
        )
