"""Quasi-steady blade-element aerodynamics of the paper (Eqs. 3-11).

Geometry of one blade element (docs/sim_model.md has the figure in words):
the element at radius r sits on the leading edge (LE); its section plane is
spanned by the stroke tangent e_phi (direction of motion for dphi/dt > 0) and
the flapping axis z.  Section coordinates are written (t, n).  The chord
points from LE to trailing edge (TE): c = (-sin theta, -cos theta), so
theta = 0 hangs the chord perpendicular to the stroke plane and theta > 0
lets the TE trail a dphi/dt > 0 stroke.  The paper's wing frame is X_W = c
(chordwise) and Z_W = rot90(c) = (cos theta, -sin theta) (normal).

The air velocity relative to the element (the free stream it sees) is
w = (V_j - phidot r, V_i): V_j is the free stream along e_phi, V_i along z
(the paper's V_j, V_i).  Both are affine in r (body velocity, wind, body and
tilt rates), which is what makes the hot path cheap: the only per-element
numpy work is the angle of attack and the coefficients; everything linear in
the velocity is integrated with three precomputed spanwise moments.

Terms (each available separately, per wing):
* ``drag``: Eq. 5, along w.
* ``lift``: Eq. 4, perpendicular to w on the suction side.  Eqs. 7-8 are the
  projection of these two onto X_W, Z_W.
* ``rotational``: Eq. 9, C_r rho c^2 thetadot |w| along Z_W, exactly as
  Eqs. 9 and 11 (Kramer sign in attached flow: pitching up adds to the normal
  force).  No flip for trailing-edge-first flow: that would make the force
  jump when the chord passes perpendicular to the flow in mid-rotation.
* ``added_mass``: Eq. 10 in the form of its sources (Sane & Dickinson 2001,
  Chin & Lentink 2016): rho pi c^2/4 (r phiddot sin a + r phidot adot cos a)
  along Z_W, at mid-chord; the printed Eq. 10 has |dV/dt| and alpha where the
  sources have the signed acceleration and alpha-dot (see sim_model.md).
  With ``added_mass_model='impulse'`` (default) the force is the full rate of
  change of the fluid impulse, -d/dt(m_a u_n n): the normal part above plus
  the parts from the turning normal (chordwise, and spanwise from phidot).
  It averages to exactly zero over a periodic cycle, as potential-flow added
  mass must; the normal-only form ('normal') leaves a spurious mean spanwise
  force (about -0.08 N on F_x at 10 Hz).

alpha is the acute angle between chord line and flow (0..pi/2) for the
coefficients; the force directions come from the vectors, so reversed flow
(TE first, |alpha_geom| > 90 deg) is handled, unlike the principal-value
arctan of Eq. 3 (identical in attached flow, tested).
"""

from __future__ import annotations

import math
from typing import Dict, List, Sequence

import numpy as np

from .params import AeroParams, WingParams

TERMS = ('drag', 'lift', 'rotational', 'added_mass')

_INV_PI = 1.0 / math.pi


def lift_coefficient(alpha, coeffs=(0.225, 1.58, 2.13, 0.1257)):
    """C_l = 0.225 + 1.58 sin(2.13 alpha - 0.1257), alpha in rad (Eq. 6 / Dickinson 1999)."""
    a, b, k, p = coeffs
    return a + b * np.sin(k * np.asarray(alpha, dtype=float) - p)


def drag_coefficient(alpha, coeffs=(1.92, 1.55, 2.04, 0.1714)):
    """C_d = 1.92 - 1.55 cos(2.04 alpha - 0.1714), alpha in rad (Eq. 7 / Dickinson 1999)."""
    a, b, k, p = coeffs
    return a - b * np.cos(k * np.asarray(alpha, dtype=float) - p)


def cop_fraction(alpha, model: str = 'dickson', fixed: float = 0.25):
    """Chordwise centre of pressure x_cp/c from the LE.

    'dickson': 0.05 + 0.82 |alpha|/pi (fit to Robofly data used in Dickson et
    al.'s integrative model and Whitney & Wood 2010): near the LE at small
    alpha, 0.46 c at 90 deg.  'fixed': the paper's Simscape quarter chord.
    """
    alpha = np.abs(np.asarray(alpha, dtype=float))
    if model == 'fixed':
        return np.full_like(alpha, fixed)
    return 0.05 + 0.82 * _INV_PI * alpha


def angle_of_attack_paper(theta, phidot_r, v_i, v_j):
    """Eq. 3 verbatim (principal-value arctan), for cross-checks."""
    st, ct = np.sin(theta), np.cos(theta)
    num = ct * phidot_r - ct * v_j + st * v_i
    den = -st * phidot_r + st * v_j + ct * v_i
    return np.arctan(num / den)


class BladeElementModel:
    """Vectorised BET for the two wings at once (arrays shaped (2, n_elements)).

    ``evaluate(kin)`` takes, per wing, the tuple
    ``(phidot, theta, thetadot, a_j, a_i, a_r, b_j, b_i)`` with
    V_j(r) = a_j + b_j r, V_i(r) = a_i + b_i r, V_r = a_r (radial free stream)
    and returns per wing 14 floats: the total section loads (F_t, F_n, R_t, R_n,
    M_le, F_r, C_r) and the added-mass part per unit phiddot.  ``expand(last_raw[k])``
    gives the per-term breakdown, 42 floats: blocks of 7 for (drag, lift,
    rotational, added_mass, added_mass per unit phiddot, total), each block

    * F_t, F_n: force along e_phi and z (N);
    * R_t, R_n: sum of r F_t, r F_n (N m), so R_t is the generalised force on
      phi (aerodynamic torque about the flapping axis, signed with phi);
    * M_le: sum of x (c x F) (N m), the moment about the LE in the section
      plane; the generalised force on theta is -M_le;
    * F_r: spanwise force along e_r (N), C_r: its sum of chordwise lever x F_r
      (N m); only the impulse form of the added mass has them.
    """

    def __init__(self, wing: WingParams, aero: AeroParams, n_elements: int = None):
        n = int(n_elements or wing.n_elements)
        self.n = n
        self.wing, self.aero = wing, aero
        dr = wing.span_m / n
        r = wing.root_offset_m + (np.arange(n) + 0.5) * dr
        self.r, self.dr = r, dr
        self._W = np.stack([np.full(n, dr), dr * r, dr * r * r], axis=1)
        self.S0, self.S1, self.S2 = (float(x) for x in self._W.sum(axis=0))
        self._R1 = np.stack([np.ones(n), r])
        # per-element rows summed by one matmul: 0 |w|sgn, 1 |w|, 2 |w|sgn S_l,
        # 3 |w| S_d, 4 unused, 5-8 rows 0-3 times x_cp*[dot, crs, dot, crs]
        buf = self._buf = np.zeros((2, 9, n))
        self._b_ws, self._b_w = buf[:, 0], buf[:, 1]
        self._b_pair, self._b_pairS = buf[:, 0:2], buf[:, 2:4]
        self._b_rot = buf[:, 4]
        self._b_four = buf[:, 0:4].reshape(2, 2, 2, n)
        self._b_mom = buf[:, 5:9].reshape(2, 2, 2, n)
        assert np.shares_memory(self._b_four, buf) and np.shares_memory(self._b_mom, buf)
        # preallocated work arrays and their views (the hot path allocates nothing big)
        self._C = np.empty((2, 2, 2))
        self._Cf = self._C.reshape(8)   # flat view for filling
        assert np.shares_memory(self._Cf, self._C)
        self._X = np.empty((2, 2, n))
        self._dot, self._crs = self._X[:, 0], self._X[:, 1]
        self._aX = np.empty((2, 2, n))
        self._aX0, self._aX1 = self._aX[:, 0], self._aX[:, 1]
        self._alpha = np.empty((2, n))
        self._alpha3 = self._alpha[:, None, :]
        self._S = np.empty((2, 2, n))
        self._tmp = np.empty((2, n))
        self._xcp = np.empty((2, n))
        self._xcp3 = self._xcp[:, None, :]
        self._F = np.empty((2, 2, n))
        self._F4 = self._F[:, None]
        self._sums = np.empty((2, 9, 3))
        c = wing.chord_m
        rho = aero.rho_kg_m3
        self.c = c
        self.ks = 0.5 * rho * c
        self.kr = aero.rotational_coefficient * rho * c * c
        self.ma = rho * math.pi * c * c / 4.0
        self.cl = tuple(aero.cl_coeffs)
        self.cd = tuple(aero.cd_coeffs)
        (la, lb, lk, lp), (da, db, dk, dp) = self.cl, self.cd
        # C_d = da - db cos(dk a - dp) = da - db sin(dk a - dp + pi/2)
        col = lambda x, y: np.array([[x], [y]])
        self._ck, self._cp = col(lk, dk), col(lp, dp - 0.5 * math.pi)
        self._aff = (la, lb, da, -db)
        self.cop_fixed = aero.cop_model == 'fixed'
        self.cop_frac = aero.cop_fixed_fraction
        self.rot_frac = aero.rotational_cop_fraction
        self.on = (aero.translational, aero.translational, aero.rotational, aero.added_mass)
        self.impulse = aero.added_mass_model == 'impulse'

    # -- hot path --------------------------------------------------------
    def evaluate(self, kin: Sequence[Sequence[float]]) -> List[List[float]]:
        sin, cos = math.sin, math.cos
        (phidot, th, thd, aj, ai, ar, bj, bi), k1 = kin
        st, ct = sin(th), cos(th)
        et = bj - phidot
        # dot = c.w and crs = c x w, both affine in r
        d0, d1 = -st * aj - ct * ai, -st * et - ct * bi
        x0, x1 = -st * ai + ct * aj, -st * bi + ct * et
        pre0 = (st, ct, et, d0, d1, x0, x1)
        (phidot, th, thd, aj, ai, ar, bj, bi) = k1
        st, ct = sin(th), cos(th)
        et = bj - phidot
        e0, e1 = -st * aj - ct * ai, -st * et - ct * bi
        y0, y1 = -st * ai + ct * aj, -st * bi + ct * et
        pre1 = (st, ct, et, e0, e1, y0, y1)
        self._Cf[:] = (d0, d1, x0, x1, e0, e1, y0, y1)
        X = np.matmul(self._C, self._R1, out=self._X)     # (2 wings, [dot, crs], n)
        dot, crs = self._dot, self._crs
        wabs = np.hypot(dot, crs, out=self._b_w)           # row 1: |w|
        np.abs(X, out=self._aX)
        alpha = np.arctan2(self._aX1, self._aX0, out=self._alpha)   # acute angle chord line / flow
        # sin parts of [C_l, C_d] in one call (cos folded into sin); the affine
        # parts a + b*S are applied after the spanwise sums
        S = np.multiply(self._alpha3, self._ck, out=self._S)
        np.subtract(S, self._cp, out=S)
        np.sin(S, out=S)
        np.copysign(wabs, np.multiply(dot, crs, out=self._tmp), out=self._b_ws)   # row 0: |w| sgn (lift side)
        np.multiply(self._b_pair, S, out=self._b_pairS)         # rows 2, 3: |w| sgn S_l, |w| S_d
        if self.cop_fixed:
            np.multiply(X, self.cop_frac, out=self._F)
        else:
            xcp = np.multiply(alpha, 0.82 * _INV_PI, out=self._xcp)
            np.add(xcp, 0.05, out=xcp)
            np.multiply(self._xcp3, X, out=self._F)             # [x dot, x crs]
        np.multiply(self._b_four, self._F4, out=self._b_mom)    # rows 5-8: moments about the LE
        sums = np.matmul(self._buf, self._W, out=self._sums).tolist()
        s0, s1 = sums
        self.last_raw = [(kin[0], pre0, s0), (k1, pre1, s1)]
        return [self._totals(kin[0], pre0, s0), self._totals(k1, pre1, s1)]

    def _combine(self, sw):
        la, lb, da, db = self._aff
        (l0, l1, l2), (d0_, d1_, d2_), (m0_, m1_, m2_), (e0_, e1_, e2_) = sw[:4]
        Q = (la * l0 + lb * m0_, la * l1 + lb * m1_, la * l2 + lb * m2_)
        P = (da * d0_ + db * e0_, da * d1_ + db * e1_, da * d2_ + db * e2_)
        return Q, P, (d0_, d1_), la * sw[5][0] + lb * sw[7][0], da * sw[6][0] + db * sw[8][0]

    def _totals(self, kin, pre, sw):
        """Hot path: sum of the four terms (7 section loads) and the added mass per unit phiddot (7).

        Same arithmetic as ``_combine`` + ``_added_mass`` (inlined for speed; ``expand`` uses those)."""
        phidot, th, thd, aj, ai, ar, bj, bi = kin
        st, ct, et, d0, d1, x0, x1 = pre
        la, lb, da, db = self._aff
        (l0, l1, l2), (R0, R1, d2_), (m0_, m1_, m2_), (e0_, e1_, e2_), _, s5, s6, s7, s8 = sw
        c = self.c
        on_t, _, on_r, on_a = self.on
        Ft = Fn = Rt = Rn = Mle = 0.0
        if on_t:
            ks = self.ks
            Q0, Q1, Q2 = la * l0 + lb * m0_, la * l1 + lb * m1_, la * l2 + lb * m2_
            P0, P1, P2 = da * R0 + db * e0_, da * R1 + db * e1_, da * d2_ + db * e2_
            Ft = ks * (aj * P0 + et * P1 - ai * Q0 - bi * Q1)
            Fn = ks * (ai * P0 + bi * P1 + aj * Q0 + et * Q1)
            Rt = ks * (aj * P1 + et * P2 - ai * Q1 - bi * Q2)
            Rn = ks * (ai * P1 + bi * P2 + aj * Q1 + et * Q2)
            Mle = ks * c * ((da * s6[0] + db * s8[0]) + (la * s5[0] + lb * s7[0]))
        if on_r:
            kt = self.kr * thd
            m0, m1 = kt * R0, kt * R1
            Ft += m0 * ct
            Fn -= m0 * st
            Rt += m1 * ct
            Rn -= m1 * st
            Mle += self.rot_frac * c * m0
        if not on_a:
            return [Ft, Fn, Rt, Rn, Mle, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ma, S0, S1, S2 = self.ma, self.S0, self.S1, self.S2
        ctp = ct * phidot * ar
        f0 = ma * (thd * (d0 * S0 + d1 * S1) - ctp * S0)
        g0 = ma * (thd * (d0 * S1 + d1 * S2) - ctp * S1)
        mct = -ma * ct
        f1, g1 = mct * S1, mct * S2
        aFt, aFn, aFr = f0 * ct, -f0 * st, 0.0
        aRt, aRn = g0 * ct, -g0 * st
        if self.impulse:
            xs0, xs1 = x0 * S0 + x1 * S1, x0 * S1 + x1 * S2
            mt = ma * thd
            fc0, fc1 = mt * xs0, mt * xs1
            aFt -= st * fc0
            aFn -= ct * fc0
            aRt -= st * fc1
            aRn -= ct * fc1
            aFr = mct * phidot * xs0
        hc = 0.5 * c
        return [Ft + aFt, Fn + aFn, Rt + aRt, Rn + aRn, Mle + hc * f0, aFr, hc * aFr,
                f1 * ct, -f1 * st, g1 * ct, -g1 * st, hc * f1, 0.0, 0.0]

    def _added_mass(self, kin, pre):
        phidot, th, thd, aj, ai, ar, bj, bi = kin
        st, ct, et, d0, d1, x0, x1 = pre
        ma, c, S0, S1, S2 = self.ma, self.c, self.S0, self.S1, self.S2
        # normal part (Eq. 10 / Sane & Dickinson): along Z_W, at mid-chord,
        # ma (thetadot c.w + cos(theta) dV_j/dt - r cos(theta) phiddot), dV_j/dt = -phidot V_r
        f0 = ma * (thd * (d0 * S0 + d1 * S1) - ct * phidot * ar * S0)
        g0 = ma * (thd * (d0 * S1 + d1 * S2) - ct * phidot * ar * S1)
        f1, g1 = -ma * ct * S1, -ma * ct * S2
        Ft, Fn, Fr = f0 * ct, -f0 * st, 0.0
        Rt, Rn = g0 * ct, -g0 * st
        if self.impulse:
            # rest of -d/dt(ma u_n n): the normal turns with thetadot (along the
            # chord) and with phidot (spanwise), u_n = -(c x w)
            xs0, xs1 = x0 * S0 + x1 * S1, x0 * S1 + x1 * S2
            fc0, fc1 = ma * thd * xs0, ma * thd * xs1
            Ft -= st * fc0
            Fn -= ct * fc0
            Rt -= st * fc1
            Rn -= ct * fc1
            Fr = -ma * ct * phidot * xs0
        return ([Ft, Fn, Rt, Rn, 0.5 * c * f0, Fr, 0.5 * c * Fr],
                [f1 * ct, -f1 * st, g1 * ct, -g1 * st, 0.5 * c * f1, 0.0, 0.0])

    def expand(self, raw) -> List[float]:
        """Per-term section loads of one wing from ``last_raw[k]``: 42 floats, blocks of 7 for
        (drag, lift, rotational, added_mass, added_mass per unit phiddot, total)."""
        if raw is None:
            return [0.0] * 42
        kin, pre, sw = raw
        phidot, th, thd, aj, ai, ar, bj, bi = kin
        st, ct, et, d0, d1, x0, x1 = pre
        (Q0, Q1, Q2), (P0, P1, P2), (R0, R1), ML0, MD0 = self._combine(sw)
        ks, kr, c = self.ks, self.kr, self.c
        on_t, _, on_r, on_a = self.on
        z7 = [0.0] * 7
        if on_t:
            drag = [ks * (aj * P0 + et * P1), ks * (ai * P0 + bi * P1),
                    ks * (aj * P1 + et * P2), ks * (ai * P1 + bi * P2), ks * c * MD0, 0.0, 0.0]
            lift = [-ks * (ai * Q0 + bi * Q1), ks * (aj * Q0 + et * Q1),
                    -ks * (ai * Q1 + bi * Q2), ks * (aj * Q1 + et * Q2), ks * c * ML0, 0.0, 0.0]
        else:
            drag = lift = z7
        if on_r:
            m0, m1 = kr * thd * R0, kr * thd * R1
            rot = [m0 * ct, -m0 * st, m1 * ct, -m1 * st, self.rot_frac * c * m0, 0.0, 0.0]
        else:
            rot = z7
        add, add1 = self._added_mass(kin, pre) if on_a else (z7, z7)
        tot = [drag[i] + lift[i] + rot[i] + add[i] for i in range(7)]
        return drag + lift + rot + add + add1 + tot

    # -- reference / inspection path -------------------------------------
    def element_table(self, phidot, theta, thetadot, v_j, v_i, v_r=0.0, phiddot=0.0) -> Dict[str, np.ndarray]:
        """Per-element quantities of ONE wing, computed element by element.

        v_j, v_i, v_r: free-stream components (scalars or arrays over r).
        Returns alpha (acute, rad), alpha_paper (Eq. 3), C_l, C_d and the
        per-element forces per term in section coordinates (t, n) and in the
        wing frame (chordwise X_W, normal Z_W), each shaped (n,) in N.
        Independent of the affine shortcut of ``evaluate`` (used in tests).
        """
        r, dr, c = self.r, self.dr, self.c
        v_j = np.broadcast_to(np.asarray(v_j, float), r.shape)
        v_i = np.broadcast_to(np.asarray(v_i, float), r.shape)
        v_r = np.broadcast_to(np.asarray(v_r, float), r.shape)
        st, ct = math.sin(theta), math.cos(theta)
        ch = np.array([-st, -ct])
        nw = np.array([ct, -st])
        wt, wn = v_j - phidot * r, v_i
        W = np.stack([wt, wn], axis=-1)
        wabs = np.hypot(wt, wn)
        dot = W @ ch
        crs = ch[0] * wn - ch[1] * wt
        alpha = np.arctan2(np.abs(crs), np.abs(dot))
        cl = lift_coefficient(alpha, self.cl)
        cd = drag_coefficient(alpha, self.cd)
        q = self.ks * wabs ** 2 * dr
        with np.errstate(invalid='ignore', divide='ignore'):
            what = np.where(wabs[:, None] > 0, W / wabs[:, None], 0.0)
        perp = np.stack([-what[:, 1], what[:, 0]], axis=-1)
        drag = (q * cd)[:, None] * what
        lift = (q * cl * np.sign(dot * crs))[:, None] * perp
        rot = (self.kr * thetadot * wabs * dr)[:, None] * nw
        adot = thetadot * dot + ct * (-phidot * v_r) - ct * phiddot * r
        add = (self.ma * adot * dr)[:, None] * nw
        if self.impulse:
            add = add + (self.ma * thetadot * crs * dr)[:, None] * ch
        add_r = -self.ma * ct * phidot * crs * dr if self.impulse else np.zeros_like(r)
        on_t, _, on_r, on_a = self.on
        terms = {'drag': drag * on_t, 'lift': lift * on_t, 'rotational': rot * on_r, 'added_mass': add * on_a}
        out = {'r_m': r, 'alpha_rad': alpha, 'alpha_paper_rad': angle_of_attack_paper(theta, phidot * r, v_i, v_j),
               'cl': cl, 'cd': cd}
        out['added_mass_r_n'] = add_r * on_a
        for name, f in terms.items():
            out[name + '_tn_n'] = f
            out[name + '_wing_n'] = np.stack([f @ ch, f @ nw], axis=-1)
        return out


def quasi_steady_validity(phi_l, phi_r, phidot_l, phidot_r, tip_radius_m: float, d_y_m: float,
                          chord_m: float, tilt_l=0.0, tilt_r=0.0) -> Dict[str, np.ndarray]:
    """Flags where the quasi-steady BET is outside its validity, per sample.

    * ``clap``: the two wing tips are closer than one chord (wing-wing
      interaction, clap-and-fling; the model has no wing-wing term and
      underestimates the fling lift).  Returns the tip gap (m) too.
    * ``wake_capture``: the first 10 % of each half-stroke after reversal
      (the wing re-enters its own wake; the model has no wake).
    Both only make sense for mirror-synchronised wings; inputs are arrays.
    """
    phi_l = np.asarray(phi_l, float)
    phi_r = np.asarray(phi_r, float)
    bl = np.broadcast_to(np.asarray(tilt_l, float), phi_l.shape)
    br = np.broadcast_to(np.asarray(tilt_r, float), phi_l.shape)
    ex_l, ey_l = np.sin(phi_l), np.cos(phi_l)
    ex_r, ey_r = np.sin(phi_r), -np.cos(phi_r)
    pl = np.stack([tip_radius_m * ex_l * np.cos(bl), d_y_m + tip_radius_m * ey_l, -tip_radius_m * ex_l * np.sin(bl)])
    pr = np.stack([tip_radius_m * ex_r * np.cos(br), -d_y_m + tip_radius_m * ey_r, -tip_radius_m * ex_r * np.sin(br)])
    gap = np.linalg.norm(pl - pr, axis=0)
    clap = gap < chord_m
    # samples since the last sign change of phidot, as a fraction of the half-stroke
    wake = np.zeros(phi_l.shape, bool)
    for pd in (np.asarray(phidot_l, float), np.asarray(phidot_r, float)):
        s = np.sign(pd)
        idx = np.flatnonzero(np.diff(s) != 0) + 1
        for a, b in zip(idx[:-1], idx[1:]):
            wake[a:a + max(1, int(0.1 * (b - a)))] = True
    return {'tip_gap_m': gap, 'clap': clap, 'wake_capture': wake}
