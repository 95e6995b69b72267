"""Koren's classic cross-coupled control on per-axis Cartesian PD loops (``classic_ccc``)."""

from typing import Any, Callable, Optional

from sr4c_contour.core.control.gains import ClassicCccGains
from sr4c_contour.core.control.references import ZERO3
from sr4c_contour.core.control.task_space import TaskSpaceController
from sr4c_contour.core.control.validation import omega_of
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.model import RobotModel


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
        self._kp, self._kd = omega_a ** 2, 2.0 * gains.damping_ratio * omega_a
        self._kp_c = gains.coupling_gain * omega_c ** 2
        self._kd_c = gains.coupling_gain * 2.0 * gains.coupling_damping_ratio * omega_c

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        t, t_dot = frame.tangent, rates.tangent_rate
        eps_c = e - float(t @ e) * t
        eps_c_dot = (e_dot - float(t @ e_dot) * t
                     - t_dot * float(t @ e) - t * float(t_dot @ e))
        linear = (reference.acceleration_m_s2 - self._kd * e_dot - self._kp * e
                  - self._kp_c * eps_c - self._kd_c * eps_c_dot)
        return linear, ZERO3
