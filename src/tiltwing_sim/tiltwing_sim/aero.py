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
* ``rotational``: Eq. 9, C_r rho c^2 thetadot |w| along Z_W (Kramer sign:
  pitching up adds to the normal force, as the paper in attached flow).
* ``added_mass``: Eq. 10 in the form of its sources (Sane & Dickinson 2001,
  Chin & Lentink 2016): rho pi c^2/4 (r phiddot sin a + r phidot adot cos a)
  along Z_W, at mid-chord; the printed Eq. 10 has |dV/dt| and alpha where the
  sources have the signed acceleration and alpha-dot (see sim_model.md).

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
    and returns per wing a list of 25 floats: for each of
    (drag, lift, rotational, added_mass, added_mass per unit phiddot) the
    section loads (F_t, F_n, R_t, R_n, M_le):

    * F_t, F_n: force along e_phi and z (N);
    * R_t, R_n: sum of r F_t, r F_n (N m), so R_t is the generalised force on
      phi (aerodynamic torque about the flapping axis, signed with phi);
    * M_le: sum of x (c x F) (N m), the moment about the LE in the section
      plane; the generalised force on theta is -M_le.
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
        self._buf = np.zeros((2, 5, n))
        self._bP, self._bQ, self._bR, self._bMD, self._bML = (self._buf[:, i] for i in range(5))
        c = wing.chord_m
        rho = aero.rho_kg_m3
        self.c = c
        self.ks = 0.5 * rho * c
        self.kr = aero.rotational_coefficient * rho * c * c
        self.ma = rho * math.pi * c * c / 4.0
        self.cl = tuple(aero.cl_coeffs)
        self.cd = tuple(aero.cd_coeffs)
        self.cop_fixed = aero.cop_model == 'fixed'
        self.cop_frac = aero.cop_fixed_fraction
        self.rot_frac = aero.rotational_cop_fraction
        self.on = (aero.translational, aero.translational, aero.rotational, aero.added_mass)

    # -- hot path --------------------------------------------------------
    def evaluate(self, kin: Sequence[Sequence[float]]) -> List[List[float]]:
        pre = []
        coef = []
        for (phidot, th, thd, aj, ai, ar, bj, bi) in kin:
            st, ct = math.sin(th), math.cos(th)
            et = bj - phidot
            # dot = c.w and crs = c x w, both affine in r
            d0, d1 = -st * aj - ct * ai, -st * et - ct * bi
            x0, x1 = -st * ai + ct * aj, -st * bi + ct * et
            coef.append(((d0, d1), (x0, x1)))
            pre.append((st, ct, et, d0, d1))
        X = np.array(coef) @ self._R1
        dot, crs = X[:, 0], X[:, 1]
        wabs = np.sqrt(dot * dot + crs * crs)
        alpha = np.arctan2(np.abs(crs), np.abs(dot))
        a, b, k, p = self.cl
        cl = np.sin(k * alpha - p)
        cl *= b
        cl += a
        a, b, k, p = self.cd
        cd = np.cos(k * alpha - p)
        cd *= -b
        cd += a
        P, Q = self._bP, self._bQ
        np.multiply(wabs, cd, out=P)
        np.multiply(wabs, cl, out=Q)
        Q *= np.sign(dot * crs)
        np.copysign(wabs, dot, out=self._bR)
        if self.cop_fixed:
            xcp = self.cop_frac
        else:
            xcp = alpha * (0.82 * _INV_PI)
            xcp += 0.05
        np.multiply(P, crs, out=self._bMD)
        self._bMD *= xcp
        np.multiply(Q, dot, out=self._bML)
        self._bML *= xcp
        sums = (self._buf @ self._W).tolist()

        ks, kr, ma, c = self.ks, self.kr, self.ma, self.c
        S0, S1, S2 = self.S0, self.S1, self.S2
        on_t, _, on_r, on_a = self.on
        out = []
        for w in range(2):
            phidot, th, thd, aj, ai, ar, bj, bi = kin[w]
            st, ct, et, d0, d1 = pre[w]
            (P0, P1, P2), (Q0, Q1, Q2), (R0, R1, _), (MD0, _, _), (ML0, _, _) = sums[w]
            if on_t:
                drag = [ks * (aj * P0 + et * P1), ks * (ai * P0 + bi * P1),
                        ks * (aj * P1 + et * P2), ks * (ai * P1 + bi * P2), ks * c * MD0]
                lift = [-ks * (ai * Q0 + bi * Q1), ks * (aj * Q0 + et * Q1),
                        -ks * (ai * Q1 + bi * Q2), ks * (aj * Q1 + et * Q2), ks * c * ML0]
            else:
                drag = [0.0] * 5
                lift = [0.0] * 5
            if on_r:
                m0, m1 = kr * thd * R0, kr * thd * R1
                rot = [m0 * ct, -m0 * st, m1 * ct, -m1 * st, self.rot_frac * c * m0]
            else:
                rot = [0.0] * 5
            if on_a:
                # along Z_W: ma (thetadot c.w + cos(theta) dV_j/dt - r cos(theta) phiddot),
                # dV_j/dt = -phidot V_r from the rotation of e_phi
                f0 = ma * (thd * (d0 * S0 + d1 * S1) - ct * phidot * ar * S0)
                g0 = ma * (thd * (d0 * S1 + d1 * S2) - ct * phidot * ar * S1)
                f1, g1 = -ma * ct * S1, -ma * ct * S2
                add = [f0 * ct, -f0 * st, g0 * ct, -g0 * st, 0.5 * c * f0]
                add1 = [f1 * ct, -f1 * st, g1 * ct, -g1 * st, 0.5 * c * f1]
            else:
                add = [0.0] * 5
                add1 = [0.0] * 5
            out.append(drag + lift + rot + add + add1)
        return out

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
        rot = (self.kr * thetadot * wabs * np.sign(dot) * dr)[:, None] * nw
        adot = thetadot * dot + ct * (-phidot * v_r) - ct * phiddot * r
        add = (self.ma * adot * dr)[:, None] * nw
        on_t, _, on_r, on_a = self.on
        terms = {'drag': drag * on_t, 'lift': lift * on_t, 'rotational': rot * on_r, 'added_mass': add * on_a}
        out = {'r_m': r, 'alpha_rad': alpha, 'alpha_paper_rad': angle_of_attack_paper(theta, phidot * r, v_i, v_j),
               'cl': cl, 'cd': cd}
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
