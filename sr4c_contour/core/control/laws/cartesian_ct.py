"""Cartesian computed torque with isotropic gains (``cartesian_ct``): no cross-coupling."""

from typing import Any, Callable, Optional

from sr4c_contour.core.control.gains import CartesianGains
from sr4c_contour.core.control.references import ZERO3
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.control.validation import omega_of
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.model import RobotModel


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
        self._kp, self._kd = omega ** 2, 2.0 * gains.damping_ratio * omega

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        return reference.acceleration_m_s2 - self._kd * e_dot - self._kp * e, ZERO3
