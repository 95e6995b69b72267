"""Independent joint PD with gravity compensation, tracking the IK of the setpoint."""

from typing import Any, Callable, Optional

import numpy as np
import pinocchio as pin

from sr4c_contour.core.control.gains import joint_pd_gains, JointPdGains
from sr4c_contour.core.control.references import (
    Compensation, ControlOutput, TaskReference, TorqueTerms)
from sr4c_contour.core.control.task_space import damped_inverse_solve, ModelBasedController
from sr4c_contour.core.control.validation import as_array, ControllerInputError
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.inverse_kinematics import (
    DEFAULT_SEED_Q, InverseKinematicsError, KinematicsInputError, solve_ik)
from sr4c_contour.core.robot.model import RobotModel


class JointPdGravityController(ModelBasedController):
    """
    Independent joint PD with gravity compensation (``joint_pd``).

    Each period: ``q_d = IK(X_d, R_d)`` warm-started from the previous q_d (from q0 after
    :meth:`reset`), ``v_d = J(q_d)^-1 [X_d'; w_d]`` and
    ``tau = g(q) + K_p (q_d - q) + K_d (v_d - v)``, diagonal K_p, K_d from the diagonal of M
    at the gain configuration (:func:`joint_pd_gains`). There is no acceleration
    feed-forward, so the tracking error grows with the path acceleration: the weakest
    baseline, as in industrial practice.

    :param model: the controller's own robot model.
    :param gains: :class:`JointPdGains`; defaults when None.
    :param gain_configuration_rad: configuration (6,) at which the bandwidth is turned into
        per-joint gains; None to use q0 of every :meth:`reset` (before the first reset: the IK
        seed :data:`DEFAULT_SEED_Q`).
    :param frame_tracker_factory: ``factory(plane_normal) -> tracker`` (the frame only serves
        the reported eps).
    :raises GainError: on gains out of range.
    """

    name = 'joint_pd'
    gains_type = JointPdGains
    options = ('gain_configuration_rad', 'frame_tracker_factory')

    def __init__(self, model: RobotModel, gains: Optional[JointPdGains] = None, *,
                 gain_configuration_rad: Optional[np.ndarray] = None,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self._follow_q0 = gain_configuration_rad is None
        # until the first reset: the SR4C's IK seed, another arm's middle of its joint ranges
        start = (DEFAULT_SEED_Q if model.nv == 6
                 else 0.5 * (model.lower_limits_rad + model.upper_limits_rad))
        self._gain_q = (np.array(start, dtype=float) if gain_configuration_rad is None
                        else as_array(gain_configuration_rad, (model.nv,),
                                      'gain_configuration_rad'))
        self.gains = JointPdGains() if gains is None else gains
        self._q_seed: Optional[np.ndarray] = None

    def _apply_gains(self, gains: JointPdGains) -> None:
        self._kp, self._kd = joint_pd_gains(self.model, self._gain_q, gains)

    @property
    def stiffness_nm_per_rad(self) -> np.ndarray:
        """Return the per-joint K_p in use (6,), N m/rad."""
        return self._kp.copy()

    @property
    def damping_nm_s_per_rad(self) -> np.ndarray:
        """Return the per-joint K_d in use (6,), N m s/rad."""
        return self._kd.copy()

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Warm-start the IK from q0 and, without a fixed gain configuration, derive gains at q0.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        :raises ControllerInputError: on a malformed q0 or t0.
        """
        q0 = self._reset_common(q0, t0)
        self._q_seed = q0.copy()
        if self._follow_q0:
            self._gain_q = q0.copy()
            self._apply_gains(self.gains)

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
        :param tau_applied_nm: unused.
        :param compensation: joint torques added before the limits.
        :param learned_acceleration_m_s2: not supported by a joint-space law: must be None.
        :return: the command and diagnostics (``q_desired_rad`` is the IK solution).
        :raises ControllerInputError: on malformed input or an unreachable setpoint.
        """
        q, v, dt_s = self._check_inputs(q, v, reference, dt_s)
        if learned_acceleration_m_s2 is not None:
            raise ControllerInputError('joint_pd takes no learned task-space feed-forward')
        if self._q_seed is None:
            self.reset(q, reference.t_s)
        frame = self._frame(reference)
        try:
            q_d = solve_ik(self.model, reference.position_m, reference.rotation, self._q_seed,
                           joint_limits='ignore').q
        except (InverseKinematicsError, KinematicsInputError) as error:
            raise ControllerInputError(f'the setpoint at t = {reference.t_s} s cannot be '
                                       f'mapped to joint space: {error}') from error
        self._q_seed = q_d
        jacobian_d = self.model.tcp_jacobian(q_d)
        twist_d = np.concatenate([reference.velocity_m_s, reference.angular_velocity_rad_s])
        if self.model.nv == 6:
            v_d, _ = damped_inverse_solve(jacobian_d, twist_d)
        else:  # the least-norm joint velocity, as the IK's least-norm steps move q_d
            v_d = np.linalg.lstsq(jacobian_d, twist_d, rcond=None)[0]
        state = self.model.tcp_state(q, v)
        gravity = self.model.gravity(q)
        feedback = self._kp * (q_d - q) + self._kd * (v_d - v)
        tau_requested = self._with_compensation(gravity + feedback, compensation)
        tau, saturated = self._limit(tau_requested)
        e = state.position_m - reference.position_m
        s_min = float(np.linalg.svd(state.jacobian, compute_uv=False)[-1])
        terms = TorqueTerms(
            feedback_nm=feedback, feedforward_nm=gravity,
            friction_nm=self._zero_joints if compensation is None else compensation.friction_nm,
            disturbance_nm=(self._zero_joints if compensation is None
                            else compensation.disturbance_nm))
        return ControlOutput(
            tau_nm=tau, tau_requested_nm=tau_requested, saturated=saturated,
            tracking_error_m=e, contour_components_m=frame.matrix @ e, frame=frame,
            orientation_error_rad=pin.log3(reference.rotation @ state.rotation.T),
            task_acceleration_cmd=np.zeros(6), contour_integral_m_s=np.zeros(3),
            min_singular_value=s_min, q_desired_rad=q_d.copy(), terms=terms)
