"""Hybrid Scotch-yoke flapping mechanism (paper Sec. II-B, Eqs. 1-2).

Crank angle psi (rad, after the 19x gear train) drives the yoke pin at
eccentricity e_pin; the yoke/rack translates x = e_pin sin(psi); the rack turns
the pinion (pitch diameter d) by 2x/d, so the leading edge follows the
harmonic profile

    phi(psi) = phi_0 + (2 e_pin / d) sin(psi) = phi_0 + (A/2) sin(psi),

with A the peak-to-peak amplitude (Eq. 2: e_pin = A d / 4).  psi = 0 is
mid-stroke moving toward +phi (forward, see architecture.md), psi = pi/2 the
front reversal, psi = 3 pi/2 the rear reversal.
"""

from __future__ import annotations

import math
from typing import Tuple

#: Prototype stroke measured in the paper (Fig. phicycle): +89 deg / -99 deg.
PROTOTYPE_MAX_RAD = math.radians(89.0)
PROTOTYPE_MIN_RAD = math.radians(-99.0)


def clap_amplitude_rad(d_y_m: float, semi_span_m: float) -> float:
    """Eq. 1: peak-to-peak amplitude at which the two wing tips meet.

    phi_max = 2 asin(D_y / s) + pi, with D_y half the distance between the two
    flapping axes and s the distance from the axis to the wing tip.
    """
    if not 0.0 <= d_y_m < semi_span_m:
        raise ValueError('need 0 <= D_y < s')
    return 2.0 * math.asin(d_y_m / semi_span_m) + math.pi


def pin_eccentricity_m(amplitude_rad: float, pinion_diameter_m: float) -> float:
    """Eq. 2: e_pin = l_yoke/2 = l_rack/2 = phi_max d_pinion / 4."""
    return 0.25 * amplitude_rad * pinion_diameter_m


def amplitude_from_pin_rad(e_pin_m: float, pinion_diameter_m: float) -> float:
    """Inverse of Eq. 2."""
    return 4.0 * e_pin_m / pinion_diameter_m


def stroke_from_extremes(phi_max_rad: float, phi_min_rad: float) -> Tuple[float, float]:
    """(peak-to-peak amplitude, mid-stroke offset) from the measured extremes.

    The prototype's +89/-99 deg gives 188 deg and -5 deg (the paper's "10 deg
    zero-point offset" is the difference of the two extremes' magnitudes).
    """
    return phi_max_rad - phi_min_rad, 0.5 * (phi_max_rad + phi_min_rad)


def rack_displacement_m(psi: float, e_pin_m: float) -> float:
    """Yoke/rack position x = e_pin sin(psi) (m)."""
    return e_pin_m * math.sin(psi)


def flap_angle(psi, amplitude_rad: float, offset_rad: float = 0.0):
    """phi(psi) (rad); works on floats and numpy arrays."""
    import numpy as np
    return offset_rad + 0.5 * amplitude_rad * np.sin(psi)


def flap_kinematics(psi: float, amplitude_rad: float, offset_rad: float = 0.0) -> Tuple[float, float, float]:
    """(phi, dphi/dpsi, d2phi/dpsi2) for scalar psi."""
    h = 0.5 * amplitude_rad
    s, c = math.sin(psi), math.cos(psi)
    return offset_rad + h * s, h * c, -h * s


def crank_from_flap(phi: float, amplitude_rad: float, offset_rad: float = 0.0, rising: bool = True) -> float:
    """Crank angle in [-pi, pi) giving phi; ``rising`` picks dphi/dpsi >= 0."""
    x = (phi - offset_rad) / (0.5 * amplitude_rad)
    if abs(x) > 1.0:
        raise ValueError('phi outside the stroke')
    a = math.asin(x)
    return a if rising else (math.pi - a if a >= 0 else -math.pi - a)


def tip_positions_body(phi_l: float, phi_r: float, tip_radius_m: float, d_y_m: float, d_z_m: float,
                       tilt_l: float = 0.0, tilt_r: float = 0.0):
    """Wing-tip (leading-edge end) positions in base_link for both wings (m)."""
    out = []
    for phi, tilt, side in ((phi_l, tilt_l, 1.0), (phi_r, tilt_r, -1.0)):
        # LE direction in base_link before tilt: (sin phi, side cos phi, 0);
        # tilt is a rotation about +y of base_link by beta.
        ex, ey = math.sin(phi), side * math.cos(phi)
        cb, sb = math.cos(tilt), math.sin(tilt)
        out.append((tip_radius_m * ex * cb, side * d_y_m + tip_radius_m * ey, d_z_m - tip_radius_m * ex * sb))
    return out


def tip_gap_m(phi_l: float, phi_r: float, tip_radius_m: float, d_y_m: float,
              tilt_l: float = 0.0, tilt_r: float = 0.0) -> float:
    """Distance between the two wing tips (m): small at the clap reversals."""
    a, b = tip_positions_body(phi_l, phi_r, tip_radius_m, d_y_m, 0.0, tilt_l, tilt_r)
    return math.dist(a, b)
