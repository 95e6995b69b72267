"""Cartesian computed torque with isotropic gains (``cartesian_ct``): no cross-coupling."""

from typing import Any, Callable, Optional

import numpy as np

from sr4c_contour.core.control.gains import CartesianGains
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.control.task_space_kernels import (
    OUT_INTEGRAL, OUT_TRACKING_ERROR, REF_ACCELERATION, task_space_tail, tracking_errors)
from sr4c_contour.core.control.validation import omega_of
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.jit import kernel
from sr4c_contour.core.robot.model import RobotModel


@kernel
def cartesian_ct_step(gains, ref, frame_matrix, rates, position, rotation, twist, jacobian,
                      bias, mass_upper, nonlinear, compensation, learned, has_learned, state,
                      freeze, dt, out):
    """
    One step of Cartesian computed torque: ``a_cmd = X_d'' - k_d e' - k_p e``.

    The arguments are those of
    :func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step`; the gain row
    is (k_p,o, k_d,o, k_p, k_d); no state.

    :return: the SVD's Jacobi sweeps (-1: no convergence).
    """
    e_dot = np.empty(3)
    tracking_errors(ref, frame_matrix, position, twist, out, e_dot)
    e = out[OUT_TRACKING_ERROR[0]:OUT_TRACKING_ERROR[1]]
    kp, kd = gains[2], gains[3]
    linear = np.empty(3)
    for i in range(3):
        linear[i] = ref[REF_ACCELERATION[0] + i] - kd * e_dot[i] - kp * e[i]
        out[OUT_INTEGRAL[0] + i] = 0.0
    return task_space_tail(linear, ref, rotation, twist, jacobian, bias, mass_upper, nonlinear,
                           gains[0], gains[1], learned, has_learned, compensation, out)


class CartesianComputedTorqueController(TaskSpaceController):
    """
    Cartesian computed torque with isotropic gains: the baseline without cross-coupling.

    The same task-space inverse dynamics as :class:`LocalFrameCrossCoupledController`, with
    ``a_cmd = X_d'' - k_d e' - k_p e`` on every world axis (k_t = k_n = k_b), no integral and
    no frame-rate terms. The local frame is still tracked, for the reported eps.

    :param model: the controller's own robot model.
    :param gains: :class:`CartesianGains`; default gains when None.
    :param frame_tracker_factory: as for :class:`LocalFrameCrossCoupledController`.
    """

    name = 'cartesian_ct'
    gains_type = CartesianGains

    def __init__(self, model: RobotModel, gains: Optional[CartesianGains] = None, *,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.gains = CartesianGains() if gains is None else gains

    def _apply_gains(self, gains: CartesianGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        omega = omega_of(gains.bandwidth_hz)
        self._set_axis_gains(omega ** 2, 2.0 * gains.damping_ratio * omega)

    def _set_axis_gains(self, kp_per_s2: float, kd_per_s: float) -> None:
        """Set k_p and k_d of every axis (after the orientation gains) into the gain row."""
        self._gain_row = np.array([self._kp_o, self._kd_o, kp_per_s2, kd_per_s])

    _step_kernel = staticmethod(cartesian_ct_step)
