"""
Rates of the desired path's unit tangent (the local frame's motion) and 3-vector helpers.

:func:`frame_kinematics` differentiates the tangent of the commanded path with respect to
time from r', r'', r''' and the time law; the task-space laws use its angular velocity and
acceleration for the frame-rate terms of the error dynamics.
"""

import dataclasses
from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.control.references import ZERO3
from sr4c_contour.core.geometry.frenet_rates import torsion_and_rate

#: Below this |r'| (m per unit parameter) the path speed is treated as zero.
_MIN_PARAMETRIC_SPEED = 1e-12


@dataclass(frozen=True)
class FrameKinematics:
    """
    Rates of the unit tangent of the desired path, from r', r'', r''' and the time law.

    The angular velocity is that of the rotation-minimising frame, ``w = t x t'``: it turns t
    along the path without twisting about it. For a planar path whose binormal is the plane
    normal this *is* the local frame's angular velocity (kappa |v| b); a Frenet frame on a
    non-planar path also twists about t with the torsion, which :func:`with_frenet_twist`
    adds (the task-space laws do so whenever their frame is the Frenet one).

    :param tangent: unit tangent r'/|r'| (3,); zeros when |r'| vanishes.
    :param u_dot: du/dt.
    :param u_ddot: d^2u/dt^2.
    :param tangent_rate: dt/dt (3,), 1/s.
    :param tangent_acceleration: d^2t/dt^2 (3,), 1/s^2.
    :param angular_velocity: w = t x t' (3,), rad/s.
    :param angular_acceleration: w' = t x t'' (3,), rad/s^2.
    """

    tangent: np.ndarray
    u_dot: float
    u_ddot: float
    tangent_rate: np.ndarray
    tangent_acceleration: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


# The per-step 3-vector algebra below runs on Python floats: numpy's per-call overhead on a
# (3,) array is several times the arithmetic. The operations and their order are
# those of the array expressions they replace (written in the comments).

def fcross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def fdot(a: tuple, b: tuple) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def frame_kinematics(path_derivatives: np.ndarray, velocity_m_s: np.ndarray,
                     acceleration_m_s2: np.ndarray) -> FrameKinematics:
    """
    Differentiate the unit tangent of the desired path with respect to time.

    With ``v_d = r' u'`` and ``a_d = r'' u'^2 + r' u''``: ``u' = v_d . r' / |r'|^2``,
    ``u'' = (a_d - r'' u'^2) . r' / |r'|^2``. With ``Q = I - t t^T`` and ``s = |r'|``,
    ``t_u = Q r'' / s`` and ``t_uu = (Q r''' - t (t_u . r'') - 2 (t . r'') t_u) / s``; then
    ``t' = t_u u'`` and ``t'' = t_uu u'^2 + t_u u''``. (u''' is not needed: it only moves the
    point along t.) Where |r'| vanishes (rest points of rest-to-rest paths) every rate is zero.

    :param path_derivatives: rows r', r'', r''' (3, 3).
    :param velocity_m_s: X_d' (3,).
    :param acceleration_m_s2: X_d'' (3,).
    :return: the rates.
    """
    (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = np.asarray(path_derivatives,
                                                          dtype=float).tolist()
    speed = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    if speed <= _MIN_PARAMETRIC_SPEED:
        return FrameKinematics(ZERO3, 0.0, 0.0, ZERO3, ZERO3, ZERO3, ZERO3)
    vx, vy, vz = np.asarray(velocity_m_s, dtype=float).tolist()
    ax, ay, az = np.asarray(acceleration_m_s2, dtype=float).tolist()
    speed2 = speed ** 2
    tx, ty, tz = x1 / speed, y1 / speed, z1 / speed
    u_dot = (vx * x1 + vy * y1 + vz * z1) / speed2
    # (a_d - r'' u'^2) . r'
    u_dot2 = u_dot ** 2
    u_ddot = ((ax - x2 * u_dot2) * x1 + (ay - y2 * u_dot2) * y1 + (az - z2 * u_dot2) * z1) \
        / speed2
    t_r2 = tx * x2 + ty * y2 + tz * z2
    ux, uy, uz = (x2 - t_r2 * tx) / speed, (y2 - t_r2 * ty) / speed, (z2 - t_r2 * tz) / speed
    # t_uu = (r3 - (t . r3) t - t (t_u . r2) - 2 (t . r2) t_u) / s, with r2 = r'', r3 = r'''
    t_r3 = tx * x3 + ty * y3 + tz * z3
    tu_r2 = ux * x2 + uy * y2 + uz * z2
    twice = 2.0 * t_r2
    uux = (x3 - t_r3 * tx - tx * tu_r2 - twice * ux) / speed
    uuy = (y3 - t_r3 * ty - ty * tu_r2 - twice * uy) / speed
    uuz = (z3 - t_r3 * tz - tz * tu_r2 - twice * uz) / speed
    t = (tx, ty, tz)
    rate = (ux * u_dot, uy * u_dot, uz * u_dot)
    acceleration = (uux * u_dot2 + ux * u_ddot, uuy * u_dot2 + uy * u_ddot,
                    uuz * u_dot2 + uz * u_ddot)
    return FrameKinematics(np.array(t), u_dot, u_ddot, np.array(rate), np.array(acceleration),
                           np.array(fcross(t, rate)), np.array(fcross(t, acceleration)))


def with_frenet_twist(rates: FrameKinematics, path_derivatives: np.ndarray,
                      fourth_derivative: 'np.ndarray | None' = None) -> FrameKinematics:
    """
    Add the torsion twist of a Frenet frame to the rates of the rotation-minimising frame.

    :func:`frame_kinematics` gives ``w_r = t x t' = kappa s' b`` and ``w_r' = t x t''``. The
    Frenet frame of a non-planar path also turns about t at ``tau s'``
    (:mod:`sr4c_contour.core.geometry.frenet_rates`), so its angular velocity and acceleration
    are ``w = w_r + tau s' t`` and ``w' = w_r' + (tau s')' t + tau s' t'`` with
    ``(tau s')' = (dtau/du) u' s' + tau s''``, ``s' = |r'| u'``,
    ``s'' = (t . r'') u'^2 + |r'| u''``. The tangent rates are unchanged.

    :param rates: the rates of :func:`frame_kinematics` at this point.
    :param path_derivatives: rows r', r'', r''' (3, 3).
    :param fourth_derivative: r'''' (3,), or None for zero (exact inside the spans of a
        non-rational cubic B-spline).
    :return: the rates of the Frenet frame.
    """
    if not rates.tangent.any():
        return rates
    d1, d2, d3 = np.asarray(path_derivatives, dtype=float)
    tau, tau_u = torsion_and_rate(d1, d2, d3, fourth_derivative)
    if tau == 0.0 and tau_u == 0.0:
        return rates
    sigma = float(np.linalg.norm(d1))
    t = rates.tangent
    s_dot = sigma * rates.u_dot
    s_ddot = float(t @ d2) * rates.u_dot ** 2 + sigma * rates.u_ddot
    twist = tau * s_dot
    twist_rate = tau_u * rates.u_dot * s_dot + tau * s_ddot
    return dataclasses.replace(
        rates, angular_velocity=rates.angular_velocity + twist * t,
        angular_acceleration=rates.angular_acceleration + twist_rate * t
        + twist * rates.tangent_rate)
