"""The paper's modified cross-coupled control in the local task frame (``local_frame_ccc``)."""

from typing import Any, Callable, Optional

import numpy as np

from sr4c_contour.core.control.frame_rates import fcross, fdot
from sr4c_contour.core.control.gains import INTEGRAL_LIMIT_RANGE_M, LocalFrameGains
from sr4c_contour.core.control.integral import ContourIntegrator, TangentIntegrator
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.model import RobotModel


class LocalFrameCrossCoupledController(TaskSpaceController):
    """
    The paper's modified cross-coupled control in the local task frame (Section 3).

    Task-space inverse dynamics with the full 6x6 TCP Jacobian (position and tool
    orientation): ``tau = M(q) J^-1 (a_cmd - J-dot v) + h(q, v)`` (computed by RNEA). For a
    square invertible J this is algebraically Eqs. 25/28, ``tau = J^T F`` with
    ``F = M_X a_cmd + C_X X' + G_X``, ``M_X = J^-T M J^-1``,
    ``C_X X' = J^-T (C - M J^-1 J-dot) J^-1 X'`` and ``G_X = J^-T G``: multiplying out gives
    ``M J^-1 a_cmd - M J^-1 J-dot q' + C q' + G``. Near a singularity J^-1 becomes a damped
    least-squares inverse (:data:`SINGULAR_VALUE_THRESHOLD`), which the paper's pseudo-inverse
    of Eq. 27 also hints at.

    Linear command, with e = X - X_d, T rows (b, n, t) from the owned frame tracker and
    K = diag(k_b, k_n, k_t), k_b = k_n = the contour gains::

        a_cmd = X_d'' - T^T (K_d T e' + K_p T e) - k_p,c k_i,c z - k_p,t k_i,t z_t t
                (+ frame-rate terms)

    The gain matrix ``T^T K T = k_c I + (k_t - k_c) t t^T`` couples the world axes through the
    path geometry: that is the cross-coupling. It depends on t only, so the flip of n and b at
    an inflection point does not reach the torque. z is the world-frame contour-error integral
    of :class:`ContourIntegrator` (see there for why it is not the integral of eps_n), z_t the
    integral of the tangential error (:class:`TangentIntegrator`); both freeze while the
    previous command saturated (anti-windup) and are clamped to ``integral_limit_m``.

    Frame-rate terms: the paper's error dynamics (Eqs. 30-33, corrected: e = T^T eps,
    e' = T'^T eps + T^T eps', e'' = T''^T eps + 2 T'^T eps' + T^T eps'') contain the rotation
    of the frame. With the frame's angular velocity w (:func:`frame_kinematics`; T' = -T [w]x)
    the command that makes ``eps'' + K_d eps' + K_p eps = 0`` hold exactly in the frame is::

        e''_cmd = -T^T K_d T (e' - w x e) - T^T K_p T e + w' x e + 2 w x e' - w x (w x e)

    The added terms are O(kappa |v| |e'|, kappa |v| k_d |e|, (kappa |v|)^2 |e|): on the paper's
    lemniscate at 100 mm/s, kappa |v| <= 3.4 rad/s against k_d of hundreds, i.e. a few percent
    of the feedback, and zero on the path (e = e' = 0). ``frame_rate_terms=True`` (default)
    includes them, so eps_n and eps_t decay exactly at their own bandwidths on a curved path;
    ``False`` gives the plain world-frame law ``-T^T K_d T e' - T^T K_p T e``.

    Orientation task: ``e_R = log3(R_d R^T)`` (world), ``alpha = w_d' + k_p,o e_R +
    k_d,o (w_d - w)``.

    :param model: the controller's own robot model (may differ from the plant's).
    :param gains: :class:`LocalFrameGains`; default gains when None.
    :param frame_rate_terms: include the frame-rate terms above.
    :param frame_tracker_factory: ``factory(plane_normal) -> tracker`` with
        ``update(d1, d2, d3) -> LocalFrame``; default :class:`LocalFrameTracker`.
    """

    name = 'local_frame_ccc'
    gains_type = LocalFrameGains
    options = ('frame_rate_terms', 'frame_tracker_factory')

    def __init__(self, model: RobotModel, gains: Optional[LocalFrameGains] = None, *,
                 frame_rate_terms: bool = True,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.frame_rate_terms = bool(frame_rate_terms)
        self._integrator = ContourIntegrator(0.0, INTEGRAL_LIMIT_RANGE_M[1])
        self._tangent_integrator = TangentIntegrator(0.0, INTEGRAL_LIMIT_RANGE_M[1])
        self.gains = LocalFrameGains() if gains is None else gains

    def _apply_gains(self, gains: LocalFrameGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        self._kp_c, self._kd_c = gains.contour_kp_per_s2, gains.contour_kd_per_s
        self._kp_t, self._kd_t = gains.tangent_kp_per_s2, gains.tangent_kd_per_s
        self._ki = gains.contour_integral_gain_per_s
        self._integrator.gain_per_s = gains.contour_integral_gain_per_s
        self._integrator.limit_m = gains.integral_limit_m
        if self._ki == 0.0:
            self._integrator.reset()
        self._ki_t = gains.tangent_integral_gain_per_s
        self._tangent_integrator.gain_per_s = self._ki_t
        self._tangent_integrator.limit_m = gains.integral_limit_m
        if self._ki_t == 0.0:
            self._tangent_integrator.reset()

    def _reset_state(self) -> None:
        self._integrator.reset()
        self._tangent_integrator.reset()

    @property
    def tangent_integral_m_s(self) -> float:
        """Return z_t, the integral of the tangential error, m s."""
        return self._tangent_integrator.state_m_s

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        t = frame.tangent.tolist()
        ev, edv = e.tolist(), e_dot.tolist()
        if self.frame_rate_terms:
            w = rates.angular_velocity.tolist()
            w_x_e = fcross(w, ev)
            e_rel = [edv[i] - w_x_e[i] for i in range(3)]
        else:
            e_rel = edv
        # T^T K T x = k_c x + (k_t - k_c) (t . x) t, i.e. the array expression
        # -(kd_c e_rel + (kd_t - kd_c) (t . e_rel) t + kp_c e + (kp_t - kp_c) (t . e) t)
        kd_c, kp_c = self._kd_c, self._kp_c
        along_d = (self._kd_t - kd_c) * fdot(t, e_rel)
        along_e = fdot(t, ev)
        along_p = (self._kp_t - kp_c) * along_e
        feedback = [-(kd_c * e_rel[i] + along_d * t[i] + kp_c * ev[i] + along_p * t[i])
                    for i in range(3)]
        if self.frame_rate_terms:
            # + w' x e + 2 w x e' - w x (w x e)
            a = fcross(rates.angular_acceleration.tolist(), ev)
            b = fcross(w, edv)
            c = fcross(w, w_x_e)
            feedback = [feedback[i] + (a[i] + 2.0 * b[i] - c[i]) for i in range(3)]
        z = self._integrator.update(e, frame.tangent, dt_s, freeze=self._saturated)
        linear = reference.acceleration_m_s2 + np.array(feedback) \
            - self._kp_c * self._ki * z
        if self._ki_t != 0.0:
            z_t = self._tangent_integrator.update(along_e, dt_s, freeze=self._saturated)
            linear = linear - (self._kp_t * self._ki_t * z_t) * frame.tangent
        return linear, z
