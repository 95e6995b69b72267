"""The paper's modified cross-coupled control in the local task frame (``local_frame_ccc``)."""

from typing import Any, Callable, Optional

import numpy as np

from sr4c_contour.core.control.gains import LocalFrameGains
from sr4c_contour.core.control.kernels import (
    ANGULAR_ACCELERATION, ANGULAR_VELOCITY, contour_integral_step, cross_into,
    tangent_integral_step)
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.control.task_space_kernels import (
    OUT_INTEGRAL, OUT_TRACKING_ERROR, REF_ACCELERATION, task_space_tail, tracking_errors)
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.jit import kernel
from sr4c_contour.core.robot.model import RobotModel

# Entries of the law's gain row (LocalFrameCrossCoupledController._gain_row).
(_KP_O, _KD_O, _KP_C, _KD_C, _KP_T, _KD_T, _KI_C, _KI_T, _LIMIT,
 _FRAME_RATE_TERMS, _GAIN_ROW_SIZE) = range(11)


@kernel
def local_frame_ccc_step(gains, ref, frame_matrix, rates, position, rotation, twist, jacobian,
                         bias, mass_upper, nonlinear, compensation, learned, has_learned,
                         state, freeze, dt, out):
    """
    One step of the local-frame CCC law (the formulas of the class docstring).

    :param gains: the gain row (``_KP_O`` ... ``_FRAME_RATE_TERMS``).
    :param ref: packed setpoint.
    :param frame_matrix: T (3, 3), rows b, n, t.
    :param rates: (5, 3) frame rates (:func:`~sr4c_contour.core.control.kernels.frame_rates`).
    :param position: TCP position (3,).
    :param rotation: TCP rotation (3, 3).
    :param twist: TCP twist (6,).
    :param jacobian: TCP Jacobian (6, 6).
    :param bias: J-dot v (6,).
    :param mass_upper: M, upper triangle (6, 6).
    :param nonlinear: h (6,).
    :param compensation: joint torques added before the limits (6,) (friction feed-forward
        plus disturbance compensation).
    :param learned: learned linear feed-forward (3,).
    :param has_learned: whether ``learned`` is used.
    :param state: (4,) integral state z (world, 3) and z_t, updated in place.
    :param freeze: the previous command saturated (the integrals hold).
    :param dt: control period, s.
    :param out: the output row (:mod:`~sr4c_contour.core.control.task_space_kernels`).
    :return: the SVD's Jacobi sweeps (-1: no convergence).
    """
    e_dot = np.empty(3)
    tracking_errors(ref, frame_matrix, position, twist, out, e_dot)
    e = out[OUT_TRACKING_ERROR[0]:OUT_TRACKING_ERROR[1]]
    t = frame_matrix[2]
    with_rates = gains[_FRAME_RATE_TERMS] != 0.0
    w = rates[ANGULAR_VELOCITY]
    w_x_e, e_rel = np.empty(3), np.empty(3)
    cross_into(w, e, w_x_e)
    for i in range(3):
        e_rel[i] = e_dot[i] - w_x_e[i] if with_rates else e_dot[i]
    # T^T K T x = k_c x + (k_t - k_c) (t . x) t
    kd_c, kp_c, ki_c = gains[_KD_C], gains[_KP_C], gains[_KI_C]
    along_d = (gains[_KD_T] - kd_c) * (t[0] * e_rel[0] + t[1] * e_rel[1] + t[2] * e_rel[2])
    along_e = t[0] * e[0] + t[1] * e[1] + t[2] * e[2]
    along_p = (gains[_KP_T] - kp_c) * along_e
    feedback = np.empty(3)
    for i in range(3):
        feedback[i] = -(kd_c * e_rel[i] + along_d * t[i] + kp_c * e[i] + along_p * t[i])
    if with_rates:
        # + w' x e + 2 w x e' - w x (w x e)
        a, b, c = np.empty(3), np.empty(3), np.empty(3)
        cross_into(rates[ANGULAR_ACCELERATION], e, a)
        cross_into(w, e_dot, b)
        cross_into(w, w_x_e, c)
        for i in range(3):
            feedback[i] = feedback[i] + (a[i] + 2.0 * b[i] - c[i])
    z = state[0:3]
    contour_integral_step(z, e, t, dt, freeze, ki_c, gains[_LIMIT])
    ki_t = gains[_KI_T]
    linear = np.empty(3)
    for i in range(3):
        linear[i] = ref[REF_ACCELERATION[0] + i] + feedback[i] - kp_c * ki_c * z[i]
        out[OUT_INTEGRAL[0] + i] = z[i]
    if ki_t != 0.0:
        state[3] = tangent_integral_step(state[3], along_e, dt, freeze, ki_t, gains[_LIMIT])
        push = gains[_KP_T] * ki_t * state[3]
        for i in range(3):
            linear[i] = linear[i] - push * t[i]
    return task_space_tail(linear, ref, rotation, twist, jacobian, bias, mass_upper, nonlinear,
                           gains[_KP_O], gains[_KD_O], learned, has_learned, compensation, out)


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
        self._frame_rate_terms = bool(frame_rate_terms)
        # z (world, 3) and z_t, the states of the contour and tangent integrals.
        self._state = np.zeros(4)
        self.gains = LocalFrameGains() if gains is None else gains

    @property
    def frame_rate_terms(self) -> bool:
        """
        Tell whether the frame-rate terms are included (assignable; from the next step on).

        :return: the switch.
        """
        return self._frame_rate_terms

    @frame_rate_terms.setter
    def frame_rate_terms(self, value: bool) -> None:
        self._frame_rate_terms = bool(value)
        self._gain_row[_FRAME_RATE_TERMS] = 1.0 if self._frame_rate_terms else 0.0

    _step_kernel = staticmethod(local_frame_ccc_step)

    def _apply_gains(self, gains: LocalFrameGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        row = np.zeros(_GAIN_ROW_SIZE)
        row[_KP_O], row[_KD_O] = self._kp_o, self._kd_o
        row[_KP_C], row[_KD_C] = gains.contour_kp_per_s2, gains.contour_kd_per_s
        row[_KP_T], row[_KD_T] = gains.tangent_kp_per_s2, gains.tangent_kd_per_s
        row[_KI_C] = gains.contour_integral_gain_per_s
        row[_KI_T] = gains.tangent_integral_gain_per_s
        row[_LIMIT] = gains.integral_limit_m
        row[_FRAME_RATE_TERMS] = 1.0 if self._frame_rate_terms else 0.0
        self._gain_row = row
        if row[_KI_C] == 0.0:
            self._state[:3] = 0.0
        if row[_KI_T] == 0.0:
            self._state[3] = 0.0

    def _reset_state(self) -> None:
        self._state[:] = 0.0

    @property
    def tangent_integral_m_s(self) -> float:
        """Return z_t, the integral of the tangential error, m s."""
        return float(self._state[3])
