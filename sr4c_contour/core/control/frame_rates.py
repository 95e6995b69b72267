"""
Rates of the desired path's unit tangent: the motion of the local frame.

:func:`frame_kinematics` differentiates the tangent of the commanded path with respect to
time from r', r'', r''' and the time law; the task-space laws use its angular velocity and
acceleration for the frame-rate terms of the error dynamics.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from sr4c_contour.core.control.kernels import (
    ANGULAR_ACCELERATION, ANGULAR_VELOCITY, frame_rates, TANGENT, TANGENT_ACCELERATION,
    TANGENT_RATE)
from sr4c_contour.core.geometry.frenet_rates import torsion_and_rate
from sr4c_contour.core.geometry.local_frame import SOURCE_FRENET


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


def _kinematics(rates: np.ndarray, u_dot: float, u_ddot: float) -> FrameKinematics:
    """Return the rates row of :func:`frame_rates` as :class:`FrameKinematics` (copies)."""
    return FrameKinematics(rates[TANGENT].copy(), u_dot, u_ddot, rates[TANGENT_RATE].copy(),
                           rates[TANGENT_ACCELERATION].copy(), rates[ANGULAR_VELOCITY].copy(),
                           rates[ANGULAR_ACCELERATION].copy())


def frame_kinematics(path_derivatives: np.ndarray, velocity_m_s: np.ndarray,
                     acceleration_m_s2: np.ndarray) -> FrameKinematics:
    """
    Differentiate the unit tangent of the desired path with respect to time.

    With ``v_d = r' u'`` and ``a_d = r'' u'^2 + r' u''``: ``u' = v_d . r' / |r'|^2``,
    ``u'' = (a_d - r'' u'^2) . r' / |r'|^2``. With ``Q = I - t t^T`` and ``s = |r'|``,
    ``t_u = Q r'' / s`` and ``t_uu = (Q r''' - t (t_u . r'') - 2 (t . r'') t_u) / s``; then
    ``t' = t_u u'`` and ``t'' = t_uu u'^2 + t_u u''``. (u''' is not needed: it only moves the
    point along t.) Where |r'| vanishes (rest points of rest-to-rest paths) every rate is zero.
    One compiled kernel (:func:`sr4c_contour.core.control.kernels.frame_rates`), which the
    laws' step uses too.

    :param path_derivatives: rows r', r'', r''' (3, 3).
    :param velocity_m_s: X_d' (3,).
    :param acceleration_m_s2: X_d'' (3,).
    :return: the rates.
    """
    rates = np.empty((5, 3))
    u_dot, u_ddot = frame_rates(np.ascontiguousarray(path_derivatives, dtype=float),
                                np.ascontiguousarray(velocity_m_s, dtype=float),
                                np.ascontiguousarray(acceleration_m_s2, dtype=float), rates)
    return _kinematics(rates, u_dot, u_ddot)


def frame_rates_row(reference, frame) -> np.ndarray:
    """
    Return the rates of the local frame of a setpoint as the (5, 3) row the step kernels read.

    Rows t, t', t'', w, w' (:func:`sr4c_contour.core.control.kernels.frame_rates`); when the
    frame is a Frenet frame (a non-planar path) w and w' include its torsion twist
    (:func:`with_frenet_twist`).

    :param reference: the setpoint (a ``TaskReference``).
    :param frame: its local frame.
    :return: (5, 3).
    """
    rates = np.empty((5, 3))
    u_dot, u_ddot = frame_rates(reference.path_derivatives, reference.velocity_m_s,
                                reference.acceleration_m_s2, rates)
    if frame.source == SOURCE_FRENET:
        twisted = with_frenet_twist(_kinematics(rates, u_dot, u_ddot),
                                    reference.path_derivatives)
        rates[ANGULAR_VELOCITY] = twisted.angular_velocity
        rates[ANGULAR_ACCELERATION] = twisted.angular_acceleration
    return rates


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
