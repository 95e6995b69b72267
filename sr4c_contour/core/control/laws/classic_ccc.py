"""Koren's classic cross-coupled control on per-axis Cartesian PD loops (``classic_ccc``)."""

from typing import Any, Callable, Optional

import numpy as np

from sr4c_contour.core.control.gains import ClassicCccGains
from sr4c_contour.core.control.kernels import TANGENT_RATE
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.control.task_space_kernels import (
    OUT_INTEGRAL, OUT_TRACKING_ERROR, REF_ACCELERATION, task_space_tail, tracking_errors)
from sr4c_contour.core.control.validation import omega_of
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.jit import kernel
from sr4c_contour.core.robot.model import RobotModel


@kernel
def classic_ccc_step(gains, ref, frame_matrix, rates, position, rotation, twist, jacobian,
                     bias, mass_upper, nonlinear, compensation, learned, has_learned, state,
                     freeze, dt, out):
    """
    One step of classic CCC: ``X_d'' - K_d e' - K_p e - W_c (K_p,c eps_c + K_d,c eps_c')``.

    ``eps_c = e - (t . e) t``, ``eps_c' = e' - (t . e') t - t' (t . e) - t (t' . e)``. The
    arguments are those of
    :func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step`; the gain row
    is (k_p,o, k_d,o, k_p, k_d, W_c k_p,c, W_c k_d,c); no state.

    :return: the SVD's Jacobi sweeps (-1: no convergence).
    """
    e_dot = np.empty(3)
    tracking_errors(ref, frame_matrix, position, twist, out, e_dot)
    e = out[OUT_TRACKING_ERROR[0]:OUT_TRACKING_ERROR[1]]
    t, t_dot = frame_matrix[2], rates[TANGENT_RATE]
    kp, kd, kp_c, kd_c = gains[2], gains[3], gains[4], gains[5]
    t_e = t[0] * e[0] + t[1] * e[1] + t[2] * e[2]
    t_e_dot = t[0] * e_dot[0] + t[1] * e_dot[1] + t[2] * e_dot[2]
    t_dot_e = t_dot[0] * e[0] + t_dot[1] * e[1] + t_dot[2] * e[2]
    linear = np.empty(3)
    for i in range(3):
        eps_c = e[i] - t_e * t[i]
        eps_c_dot = e_dot[i] - t_e_dot * t[i] - t_dot[i] * t_e - t[i] * t_dot_e
        linear[i] = (ref[REF_ACCELERATION[0] + i] - kd * e_dot[i] - kp * e[i]
                     - kp_c * eps_c - kd_c * eps_c_dot)
        out[OUT_INTEGRAL[0] + i] = 0.0
    return task_space_tail(linear, ref, rotation, twist, jacobian, bias, mass_upper, nonlinear,
                           gains[0], gains[1], learned, has_learned, compensation, out)


class ClassicCrossCoupledController(TaskSpaceController):
    """
    Koren's classic cross-coupled control on top of per-axis Cartesian PD loops.

    The contour error estimate is the Eq. 7 vector, the part of e orthogonal to the tangent,
    ``eps_c = Q e`` with ``Q = I - t t^T``; its rate ``eps_c' = Q e' + Q' e`` with
    ``Q' = -(t' t^T + t t'^T)``. It is fed back through the coupling gain W_c and the
    compensator ``C_c = K_p,c + K_d,c s`` and distributed over the axes (the vector form of
    Koren's coupling gains C_x = -sin(theta), C_y = cos(theta))::

        a_cmd = X_d'' - K_d e' - K_p e - W_c (K_p,c eps_c + K_d,c eps_c')

    then the same task-space inverse dynamics and orientation task as the other task-space
    controllers.

    :param model: the controller's own robot model.
    :param gains: :class:`ClassicCccGains`; default gains when None.
    :param frame_tracker_factory: as for :class:`LocalFrameCrossCoupledController`.
    """

    name = 'classic_ccc'
    gains_type = ClassicCccGains

    def __init__(self, model: RobotModel, gains: Optional[ClassicCccGains] = None, *,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.gains = ClassicCccGains() if gains is None else gains

    def _apply_gains(self, gains: ClassicCccGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        omega_a, omega_c = omega_of(gains.axis_bandwidth_hz), omega_of(gains.coupling_bandwidth_hz)
        self._gain_row = np.array([
            self._kp_o, self._kd_o, omega_a ** 2, 2.0 * gains.damping_ratio * omega_a,
            gains.coupling_gain * omega_c ** 2,
            gains.coupling_gain * 2.0 * gains.coupling_damping_ratio * omega_c])

    _step_kernel = staticmethod(classic_ccc_step)
