"""
Curvature, torsion and the angular velocity of the Frenet frame along a moving setpoint.

For a regular curve r(u) with ``c = r' x r''`` (derivatives in u):

- curvature ``kappa = |c| / |r'|^3``, torsion ``tau = (c . r''') / |c|^2``;
- along arc length, with ``c' = r' x r'''`` and ``(c . r''')' = c . r''''``,
  ``dkappa/du = (c . c') / (|c| |r'|^3) - 3 kappa (r' . r'') / |r'|^2`` and
  ``dtau/du = (c . r'''') / |c|^2 - 2 tau (c . c') / |c|^2``; ``d/ds = (1 / |r'|) d/du``.

When the setpoint moves with speed ``s' = |r'| u'`` the Frenet frame (t, n, b) turns with the
Darboux vector ``w = s' (tau t + kappa b)`` (Frenet-Serret: t' = w x t, n' = w x n, b' = w x b),
and, since ``w x w = 0`` leaves only the rates of its coefficients,
``w' = (tau s')' t + (kappa s')' b`` with ``(kappa s')' = kappa_s s'^2 + kappa s''`` and the
same for tau. A sign-continuous Frenet frame (b and n both flipped) turns with the same w.

The rotation-minimising frame, which the local-frame controller uses on planar paths (b the
plane normal), turns with the ``kappa s' b`` part alone; the torsion term is the twist about t
that a non-planar Frenet frame adds. ``r''''`` is zero inside every span of a non-rational
cubic B-spline (the package's NURBS paths), so it may be left out there.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from sr4c_contour.core.checks import finite_array
from sr4c_contour.core.errors import GeometryError

#: Below this sine of the angle between r' and r'' the Frenet frame is not defined (the same
#: guard as the local frame's): curvature, torsion and their rates are reported as zero.
MIN_SINE_R1_R2 = 1e-10


class FrameRatesError(GeometryError):
    """Malformed derivatives or time-law rates given to :func:`frenet_rates`."""


@dataclass(frozen=True)
class FrenetRates:
    """
    Curvature, torsion, their arc-length rates, and the Frenet frame's angular motion.

    :param tangent: unit tangent t (3,).
    :param binormal: unit Frenet binormal b = c / |c| (3,); zeros where undefined.
    :param curvature_per_m: kappa >= 0, 1/m.
    :param torsion_per_m: tau, 1/m.
    :param curvature_rate_per_m2: dkappa/ds, 1/m^2.
    :param torsion_rate_per_m2: dtau/ds, 1/m^2.
    :param speed_m_s: s' = |r'| u', m/s.
    :param path_acceleration_m_s2: s'', m/s^2.
    :param angular_velocity_rad_s: Darboux vector w (3,), rad/s.
    :param angular_acceleration_rad_s2: w' (3,), rad/s^2.
    """

    tangent: np.ndarray
    binormal: np.ndarray
    curvature_per_m: float
    torsion_per_m: float
    curvature_rate_per_m2: float
    torsion_rate_per_m2: float
    speed_m_s: float
    path_acceleration_m_s2: float
    angular_velocity_rad_s: np.ndarray
    angular_acceleration_rad_s2: np.ndarray


def _vector(value, name: str) -> np.ndarray:
    return finite_array(value, (3,), name, FrameRatesError)


def torsion_and_rate(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray,
                     d4: Optional[np.ndarray] = None) -> tuple[float, float]:
    """
    Return tau and dtau/du from r', r'', r''' (and r'''', zero when None).

    :param d1: r' (3,).
    :param d2: r'' (3,).
    :param d3: r''' (3,).
    :param d4: r'''' (3,), or None for zero.
    :return: (tau in 1/m, dtau/du in 1/m per unit u); (0, 0) where the frame is undefined.
    """
    c = np.cross(d1, d2)
    c2 = float(c @ c)
    if not math.sqrt(c2) > MIN_SINE_R1_R2 * float(np.linalg.norm(d1) * np.linalg.norm(d2)):
        return 0.0, 0.0
    tau = float(c @ d3) / c2
    c_u = np.cross(d1, d3)
    fourth = 0.0 if d4 is None else float(c @ d4)
    return tau, fourth / c2 - 2.0 * tau * float(c @ c_u) / c2


def frenet_rates(d1, d2, d3, d4=None, *, u_dot: float, u_ddot: float) -> FrenetRates:
    """
    Return curvature, torsion and the Frenet frame's angular velocity and acceleration.

    :param d1: r'(u) (3,), m per unit u.
    :param d2: r''(u) (3,).
    :param d3: r'''(u) (3,).
    :param d4: r''''(u) (3,), or None for zero (exact inside the spans of a cubic B-spline).
    :param u_dot: du/dt, 1/s.
    :param u_ddot: d2u/dt2, 1/s^2.
    :return: the rates; curvature, torsion, binormal and w are zero where r' x r'' vanishes.
    :raises FrameRatesError: for malformed input or r' = 0 (no tangent).
    """
    r1, r2, r3 = (_vector(d, name) for d, name in ((d1, "r'"), (d2, "r''"), (d3, "r'''")))
    r4 = None if d4 is None else _vector(d4, "r''''")
    for name, value in (('u_dot', u_dot), ('u_ddot', u_ddot)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            raise FrameRatesError(f'{name} must be a finite number, got {value!r}')
    sigma = float(np.linalg.norm(r1))
    if not sigma > 0.0:
        raise FrameRatesError("r' is zero: the curve has no tangent there")
    t = r1 / sigma
    sigma_u = float(r1 @ r2) / sigma
    s_dot = sigma * u_dot
    s_ddot = sigma_u * u_dot ** 2 + sigma * u_ddot
    c = np.cross(r1, r2)
    c_norm = float(np.linalg.norm(c))
    zero = np.zeros(3)
    if not c_norm > MIN_SINE_R1_R2 * sigma * float(np.linalg.norm(r2)):
        return FrenetRates(t, zero, 0.0, 0.0, 0.0, 0.0, s_dot, s_ddot, zero, zero.copy())
    b = c / c_norm
    kappa = c_norm / sigma ** 3
    c_u = np.cross(r1, r3)
    kappa_u = float(c @ c_u) / (c_norm * sigma ** 3) - 3.0 * kappa * sigma_u / sigma
    tau, tau_u = torsion_and_rate(r1, r2, r3, r4)
    kappa_s, tau_s = kappa_u / sigma, tau_u / sigma
    w = s_dot * (tau * t + kappa * b)
    w_dot = ((tau_s * s_dot ** 2 + tau * s_ddot) * t
             + (kappa_s * s_dot ** 2 + kappa * s_ddot) * b)
    return FrenetRates(t, b, kappa, tau, kappa_s, tau_s, s_dot, s_ddot, w, w_dot)
