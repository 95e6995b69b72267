"""
Shared plumbing of the model-based laws and the task-space inverse dynamics they build on.

:class:`ModelBasedController` owns a robot model, its gains (a :class:`Gains` dataclass,
assignable live), a local-frame tracker, the input checks and the torque limits.
:class:`TaskSpaceController` adds the task-space inverse dynamics
``tau = M J^-1 (a_cmd - J-dot v) + h(q, v)`` (by RNEA) and the orientation task; subclasses
choose the linear acceleration command. Both split the requested torque into its terms
(:class:`TorqueTerms`) and add the joint-space compensation they are given before the limits,
so the saturation flag (which freezes integral action) sees the whole command.

Conventions (shared with :mod:`sr4c_contour.core.geometry.local_frame`): e = X - X_d (actual
minus desired, the paper's Section 3); T has rows (b, n, t) and eps = T e = (eps_b, eps_n,
eps_t); the contour error vector is the part of e orthogonal to t. The orientation error is
``e_R = log3(R_d R^T)`` in world axes: it points from the actual to the desired orientation,
so it enters the command with a plus sign.
"""

from typing import Any, Callable, Optional

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack as _lapack

from sr4c_contour.core.control.frame_rates import (
    frame_kinematics, FrameKinematics, with_frenet_twist)
from sr4c_contour.core.control.gains import Gains
from sr4c_contour.core.control.references import (
    Compensation, ControlOutput, TaskReference, TorqueTerms, ZERO6)
from sr4c_contour.core.control.validation import (
    as_array, as_scalar, ControllerInputError, GainError, omega_of)
from sr4c_contour.core.geometry.local_frame import LocalFrame, LocalFrameError, SOURCE_FRENET
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.model import RobotModel

#: Below this smallest singular value of the (mixed-unit) TCP Jacobian the task-space
#: controllers switch from the exact inverse to a damped least-squares inverse. Along the
#: paper's lemniscate with the default tool pitch the smallest singular value stays above
#: 0.156 (see :mod:`sr4c_contour.core.robot.kinematics`), so the damping never acts there.
SINGULAR_VALUE_THRESHOLD = 0.01
#: Largest damping of the damped least-squares inverse, reached at an exact singularity.
MAX_DAMPING = 0.01


class DampedInverse:
    """
    Solve J x = rhs, with damped least squares near a singularity (one SVD, many solves).

    With the SVD ``J = U diag(s) V^T``, ``x = V diag(s / (s^2 + l^2)) U^T rhs`` where
    ``l^2 = (1 - (s_min / s0)^2) l_max^2`` below the threshold s0 and 0 above it, so away from
    singularities this is the exact inverse.

    :param jacobian: (6, 6).
    :raises ControllerInputError: when LAPACK fails.
    """

    def __init__(self, jacobian: np.ndarray) -> None:
        """Decompose J."""
        u, s, vt, info = _lapack.dgesdd(jacobian)
        if info != 0:
            raise ControllerInputError(
                f'the SVD of the TCP Jacobian failed (LAPACK info {info})')
        self._u_t, self._s, self._v = u.T, s, vt.T
        self.s_min = float(s[-1])
        self._damping2 = (0.0 if self.s_min >= SINGULAR_VALUE_THRESHOLD else
                          (1.0 - (self.s_min / SINGULAR_VALUE_THRESHOLD) ** 2)
                          * MAX_DAMPING ** 2)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """
        Return x with J x = rhs (damped near a singularity).

        :param rhs: (6,).
        :return: x (6,).
        """
        s = self._s
        if self._damping2 == 0.0:
            return self._v @ ((self._u_t @ rhs) / s)
        return self._v @ ((self._u_t @ rhs) * s / (s * s + self._damping2))


def damped_inverse_solve(jacobian: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    """
    Solve J x = rhs once (:class:`DampedInverse`).

    :param jacobian: (6, 6).
    :param rhs: (6,).
    :return: (x, smallest singular value).
    """
    inverse = DampedInverse(jacobian)
    return inverse.solve(rhs), inverse.s_min


def mass_matrix(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """
    Return M(q) of a model, symmetric (CRBA fills the upper triangle).

    :param model: the robot model.
    :param q: joint positions (6,), rad.
    :return: (6, 6) mass matrix, kg m^2.
    """
    mass = pin.crba(model.model, model.data, q)
    return np.triu(mass) + np.triu(mass, 1).T


class ModelBasedController:
    """Shared plumbing: model, gains, frame tracker, input checks, torque limits."""

    name = 'abstract'
    gains_type: type = Gains
    #: Keyword options of the constructor that are not gains (for :func:`build_controller`).
    options: tuple[str, ...] = ('frame_tracker_factory',)

    def __init__(self, model: RobotModel,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        if not isinstance(model, RobotModel):
            raise ControllerInputError(f'model must be a RobotModel, got {type(model).__name__}')
        self.model = model
        self._gains: Any = None
        self._tracker_factory = frame_tracker_factory
        self._tracker: Any = None
        self._plane_key: Optional[tuple[float, ...]] = None
        self._plane_values: Optional[list[float]] = None
        self._saturated = False
        self._t0 = 0.0

    @property
    def gains(self) -> Any:
        """
        Return the gains in use (a frozen dataclass).

        Assigning new gains takes effect at the next :meth:`compute`; integral and frame
        state are kept (live retuning).

        :return: the gains.
        """
        return self._gains

    @gains.setter
    def gains(self, gains: Any) -> None:
        if not isinstance(gains, self.gains_type):
            raise GainError(f'gains of {self.name} must be {self.gains_type.__name__}, got '
                            f'{type(gains).__name__}')
        self._gains = gains
        self._apply_gains(gains)

    def _apply_gains(self, gains: Any) -> None:
        """Derive the cached gain values from the gains dataclass."""

    def _reset_common(self, q0: np.ndarray, t0: float) -> np.ndarray:
        q0 = as_array(q0, (6,), 'q0')
        self._t0 = as_scalar(t0, 't0')
        self._tracker = None
        self._plane_key = None
        self._plane_values = None
        self._saturated = False
        return q0

    def _check_inputs(self, q: Any, v: Any, reference: Any, dt_s: Any
                      ) -> tuple[np.ndarray, np.ndarray, float]:
        q = as_array(q, (6,), 'q')
        v = as_array(v, (6,), 'v')
        dt_s = as_scalar(dt_s, 'dt_s')
        if not dt_s > 0.0:
            raise ControllerInputError(f'dt_s must be positive, got {dt_s!r}')
        if not isinstance(reference, TaskReference):
            raise ControllerInputError(f'reference must be a TaskReference, got '
                                       f'{type(reference).__name__}')
        return q, v, dt_s

    def _frame(self, reference: TaskReference) -> LocalFrame:
        """Update the owned frame tracker, rebuilding it when the plane normal changes."""
        normal = reference.plane_normal
        values = None if normal is None else normal.tolist()
        if self._tracker is None or values != self._plane_values:
            # The rounded unit normal decides whether the tracker must restart; the same
            # values give the same key, so it is only recomputed when they change.
            key = None if normal is None else tuple(
                np.round(normal / np.linalg.norm(normal), 12))
            if self._tracker is None or key != self._plane_key:
                self._tracker = self._tracker_factory(normal)
                self._plane_key = key
            self._plane_values = values
        r1, r2, r3 = reference.path_derivatives
        try:
            return self._tracker.update(r1, r2, r3)
        except LocalFrameError as error:
            raise ControllerInputError(f'reference.path_derivatives at u = '
                                       f'{reference.path_u}: {error}') from error

    @staticmethod
    def _with_compensation(tau: np.ndarray, compensation: Optional[Compensation]
                           ) -> np.ndarray:
        if compensation is None:
            return tau
        return tau + compensation.friction_nm + compensation.disturbance_nm

    def _limit(self, tau: np.ndarray) -> tuple[np.ndarray, bool]:
        limits = self.model.effort_limits_nm
        # np.minimum/np.maximum: np.clip's Python wrapper costs more than both on 6 values.
        clipped = np.minimum(np.maximum(tau, -limits), limits)
        saturated = bool((np.abs(tau) > limits).any())
        self._saturated = saturated
        return clipped, saturated


class TaskSpaceController(ModelBasedController):
    """
    Task-space inverse dynamics: tau = M J^-1 (a_cmd - J-dot v) + h(q, v), by RNEA.

    Subclasses choose the linear acceleration command; the orientation command is shared.
    """

    def _set_orientation_gains(self, bandwidth_hz: float, damping_ratio: float) -> None:
        omega = omega_of(bandwidth_hz)
        self._kp_o = omega ** 2
        self._kd_o = 2.0 * damping_ratio * omega

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Forget the frame history and the integral state.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        :raises ControllerInputError: on a malformed q0 or t0.
        """
        self._reset_common(q0, t0)
        self._reset_state()

    def _reset_state(self) -> None:
        """Reset controller-specific state (integrals)."""

    def _linear_command(self, e: np.ndarray, e_dot: np.ndarray, reference: TaskReference,
                        frame: LocalFrame, rates: FrameKinematics, dt_s: float
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Return (X'' command (3,), integral state fed back (3,))."""
        raise NotImplementedError

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference, dt_s: float, *,
                tau_applied_nm: Optional[np.ndarray] = None,
                compensation: Optional[Compensation] = None,
                learned_acceleration_m_s2: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Compute the torques of one control period (see :class:`Controller`).

        :param q: measured joint positions (6,), rad.
        :param v: joint velocities (6,), rad/s.
        :param reference: setpoint of this period.
        :param dt_s: control period, s.
        :param tau_applied_nm: torque applied over the last period (unused by these laws).
        :param compensation: joint torques added before the limits.
        :param learned_acceleration_m_s2: learned linear acceleration feed-forward (3,).
        :return: the command, its terms and diagnostics.
        :raises ControllerInputError: on malformed input.
        """
        q, v, dt_s = self._check_inputs(q, v, reference, dt_s)
        frame = self._frame(reference)
        state = self.model.tcp_state(q, v)
        e = state.position_m - reference.position_m
        e_dot = state.linear_velocity_m_s - reference.velocity_m_s
        rates = frame_kinematics(reference.path_derivatives, reference.velocity_m_s,
                                 reference.acceleration_m_s2)
        if frame.source == SOURCE_FRENET:
            # A non-planar path's Frenet frame also twists about t (torsion).
            rates = with_frenet_twist(rates, reference.path_derivatives)
        linear, integral = self._linear_command(e, e_dot, reference, frame, rates, dt_s)
        orientation_error = pin.log3(reference.rotation @ state.rotation.T)
        angular = (reference.angular_acceleration_rad_s2 + self._kp_o * orientation_error
                   + self._kd_o * (reference.angular_velocity_rad_s
                                   - state.angular_velocity_rad_s))
        if learned_acceleration_m_s2 is not None:
            learned = as_array(learned_acceleration_m_s2, (3,), 'learned_acceleration_m_s2')
            linear = linear + learned
        task_cmd = np.concatenate([linear, angular])
        inverse = DampedInverse(state.jacobian)
        a = inverse.solve(task_cmd - state.bias_acceleration)
        tau_law = self.model.inverse_dynamics(q, v, a)
        # The terms: tau_law = M a + h is affine in a_cmd, so the feedback part is M J^-1 of
        # the feedback acceleration; what remains of tau_law is the feed-forward.
        mass = mass_matrix(self.model, q)
        feedback_acceleration = np.concatenate([
            linear - reference.acceleration_m_s2, angular - reference.angular_acceleration_rad_s2])
        tau_learned = ZERO6
        if learned_acceleration_m_s2 is not None:
            feedback_acceleration[:3] -= learned
            tau_learned = mass @ inverse.solve(np.concatenate([learned, np.zeros(3)]))
        tau_feedback = mass @ inverse.solve(feedback_acceleration)
        tau_requested = self._with_compensation(tau_law, compensation)
        tau, saturated = self._limit(tau_requested)
        terms = TorqueTerms(
            feedback_nm=tau_feedback, feedforward_nm=tau_law - tau_feedback - tau_learned,
            friction_nm=ZERO6 if compensation is None else compensation.friction_nm,
            disturbance_nm=ZERO6 if compensation is None else compensation.disturbance_nm,
            learned_nm=tau_learned)
        return ControlOutput(
            tau_nm=tau, tau_requested_nm=tau_requested, saturated=saturated,
            tracking_error_m=e, contour_components_m=frame.matrix @ e, frame=frame,
            orientation_error_rad=orientation_error, task_acceleration_cmd=task_cmd,
            contour_integral_m_s=np.array(integral), min_singular_value=inverse.s_min,
            terms=terms)
