"""
Shared plumbing of the model-based laws and the task-space inverse dynamics they build on.

:class:`ModelBasedController` owns a robot model, its gains (a :class:`Gains` dataclass,
assignable live), a local-frame tracker, the input checks and the torque limits.
:class:`TaskSpaceController` adds the task-space inverse dynamics
``tau = M J^-1 (a_cmd - J-dot v) + h(q, v)`` (as ``M a + h``) and the orientation task;
subclasses choose the linear acceleration command, in a compiled step kernel that ends
with :func:`~sr4c_contour.core.control.task_space_kernels.task_space_tail`, and each law's
kernel runs inside one compiled control step with the local frame, its rates and the torque
limits (:func:`~sr4c_contour.core.control.task_space_kernels.task_space_step`). Both split
the requested torque into its terms
(:class:`~sr4c_contour.core.control.references.TorqueTerms`) and add the joint-space
compensation they are given before the limits, so the saturation flag (which freezes integral
action) sees the whole command.

Conventions (shared with :mod:`sr4c_contour.core.geometry.local_frame`): e = X - X_d (actual
minus desired, the paper's Section 3); T has rows (b, n, t) and eps = T e = (eps_b, eps_n,
eps_t); the contour error vector is the part of e orthogonal to t. The orientation error is
``e_R = log3(R_d R^T)`` in world axes: it points from the actual to the desired orientation,
so it enters the command with a plus sign.
"""

from typing import Any, Callable, Optional

import numpy as np
import pinocchio as pin

from sr4c_contour.core.control.damped_inverse import (
    damped_inverse_solve, DampedInverse, mass_matrix)
from sr4c_contour.core.control.frame_rates import frame_rates_row
from sr4c_contour.core.control.gains import Gains
from sr4c_contour.core.control.kernels import (
    limit_into, MAX_DAMPING, SINGULAR_VALUE_THRESHOLD)
from sr4c_contour.core.control.redundancy import (
    joint_torques, PostureTask, redundant_terms, task_output)
from sr4c_contour.core.control.references import (
    Compensation, ControlOutput, TaskReference, ZERO6)
from sr4c_contour.core.control.task_space_kernels import (
    bound_step, FRENET_CODE, LawInputs, OUT_SIZE, OUT_TAU, OUT_TAU_REQUESTED, RobotState)
from sr4c_contour.core.control.validation import (
    as_array, as_scalar, ControllerInputError, GainError, omega_of)
from sr4c_contour.core.geometry.local_frame import LocalFrame, LocalFrameError
from sr4c_contour.core.geometry.local_frame_rules import FRAME_OK
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.model import RobotModel

__all__ = ['DampedInverse', 'damped_inverse_solve', 'mass_matrix', 'MAX_DAMPING',
           'ModelBasedController', 'SINGULAR_VALUE_THRESHOLD', 'TaskSpaceController']

_LWA = pin.LOCAL_WORLD_ALIGNED
# Inputs of the step kernels when a law gets no learning or compensation (never written).
_NO_LEARNING = np.zeros(3)
_NO_COMPENSATION = np.zeros(6)
# The torque limits of a redundant arm's task-space step (the joints' are applied after it).
_NO_LIMITS = np.full(6, np.inf)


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
        self._plane_seen: Optional[np.ndarray] = None
        self._saturated = False
        self._t0 = 0.0
        self._data_views: Optional[tuple] = None
        #: The null-space posture task of an arm of more than six joints
        #: (:mod:`~sr4c_contour.core.control.redundancy`), read at each reset; None: towards
        #: q0 of the reset, with the default gains.
        self.posture: Optional[PostureTask] = None
        self._posture: Optional[PostureTask] = None
        self._zero_joints = ZERO6 if model.nv == 6 else np.zeros(model.nv)

    def __getstate__(self) -> dict:
        """Return the state to copy or pickle, without the views of the model's Data."""
        state = self.__dict__.copy()
        state['_data_views'] = None  # a copy's views must be of its own Data
        return state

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
        q0 = as_array(q0, (self.model.nv,), 'q0')
        if self.model.nv != 6:
            self._posture = self.posture or PostureTask(tuple(q0.tolist()))
        self._t0 = as_scalar(t0, 't0')
        self._tracker = None
        self._update_rows = None
        self._kernel_arguments = None
        self._plane_key = None
        self._plane_values = None
        self._plane_seen = None
        self._saturated = False
        return q0

    def _check_inputs(self, q: Any, v: Any, reference: Any, dt_s: Any
                      ) -> tuple[np.ndarray, np.ndarray, float]:
        q = as_array(q, (self.model.nv,), 'q')
        v = as_array(v, (self.model.nv,), 'v')
        dt_s = as_scalar(dt_s, 'dt_s')
        if not dt_s > 0.0:
            raise ControllerInputError(f'dt_s must be positive, got {dt_s!r}')
        if not isinstance(reference, TaskReference):
            raise ControllerInputError(f'reference must be a TaskReference, got '
                                       f'{type(reference).__name__}')
        return q, v, dt_s

    def _frame(self, reference: TaskReference) -> LocalFrame:
        """Update the owned frame tracker, rebuilding it when the plane normal changes."""
        self._check_plane(reference.plane_normal)
        try:
            if self._update_rows is not None:
                return self._update_rows(reference.path_derivatives)
            r1, r2, r3 = reference.path_derivatives
            return self._tracker.update(r1, r2, r3)
        except LocalFrameError as error:
            raise ControllerInputError(f'reference.path_derivatives at u = '
                                       f'{reference.path_u}: {error}') from error

    def _check_plane(self, normal: Optional[np.ndarray]) -> None:
        """Rebuild the frame tracker when the plane normal's values changed."""
        if self._tracker is not None and normal is self._plane_seen:
            return  # the same array object as at the last step: the same values (read-only)
        values = None if normal is None else normal.tolist()
        if self._tracker is None or values != self._plane_values:
            # The rounded unit normal decides whether the tracker must restart; the same
            # values give the same key, so it is only recomputed when they change.
            key = None if normal is None else tuple(
                np.round(normal / np.linalg.norm(normal), 12))
            if self._tracker is None or key != self._plane_key:
                self._tracker = self._tracker_factory(normal)
                # LocalFrameTracker takes the rows as they are; a tracker from another
                # factory gets its update(r1, r2, r3).
                self._update_rows = getattr(self._tracker, 'update_rows', None)
                # LocalFrameTracker lets a compiled step run its rules (TaskSpaceController)
                # on a planar path; the frames of any other are Frenet frames, whose rates
                # get the torsion twist in Python.
                self._kernel_arguments = (
                    getattr(self._tracker, 'kernel_arguments', None)
                    if getattr(self._tracker, 'plane_normal', None) is not None else None)
                self._plane_key = key
            self._plane_values = values
        self._plane_seen = normal

    @staticmethod
    def _with_compensation(tau: np.ndarray, compensation: Optional[Compensation]
                           ) -> np.ndarray:
        if compensation is None:
            return tau
        return tau + compensation.friction_nm + compensation.disturbance_nm

    def _limit(self, tau: np.ndarray) -> tuple[np.ndarray, bool]:
        """Clip to the effort limits; the flag freezes integral action at the next step."""
        clipped = np.empty(self.model.nv)
        saturated = limit_into(tau, self.model.effort_limits_nm, clipped)
        self._saturated = saturated
        return clipped, saturated


class TaskSpaceController(ModelBasedController):
    """
    Task-space inverse dynamics: tau = M J^-1 (a_cmd - J-dot v) + h(q, v), as M a + h.

    Subclasses choose the linear acceleration command: they set ``_step_kernel`` (a compiled
    function with the arguments of
    :func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step` that computes
    the command and returns ``task_space_tail(...)``) and, in ``_apply_gains``, ``_gain_row``
    (the float array that kernel reads; the orientation gains first). The orientation command
    is shared.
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

    #: The law's compiled step (arguments of
    #: :func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step`).
    _step_kernel: Callable[..., int]
    #: The law's gains as the row its step kernel reads (set by ``_apply_gains``).
    _gain_row: np.ndarray
    #: The law's state that its kernel updates in place (integrals), if any.
    _state: np.ndarray = np.zeros(0)
    #: ``task_space_step`` compiled with the law's ``_step_kernel`` (one per law class).
    _task_space_step: Callable[..., tuple]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Bind the one compiled control step to a law that brings its own step kernel."""
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get('_step_kernel')
        if own is not None:
            cls._task_space_step = staticmethod(bound_step(own.__func__))

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference, dt_s: float, *,
                tau_applied_nm: Optional[np.ndarray] = None,
                compensation: Optional[Compensation] = None,
                learned_acceleration_m_s2: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Compute the torques of one control period (see :class:`Controller`).

        Python reads the inputs and asks Pinocchio for the TCP kinematics and the joint-space
        dynamics at (q, v) (``computeAllTerms``: M, h and the joint Jacobians in one pass);
        one compiled call does the rest: the local frame with the tracker's rules, its rates,
        the law's step kernel and the torque limits
        (:func:`~sr4c_contour.core.control.task_space_kernels.task_space_step`). A tracker of
        another kind, a Frenet frame (its rates get the torsion twist in Python) or a point
        the frame rules refuse take the same pieces one call at a time.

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
        self._check_plane(reference.plane_normal)
        robot = self._robot_state(q, v)
        # Writable float arrays only, of one layout each: every other combination of array
        # types would be one more compiled specialisation of the kernel.
        if learned_acceleration_m_s2 is None:
            learned, has_learned = _NO_LEARNING, False
        else:
            learned = np.array(as_array(learned_acceleration_m_s2, (3,),
                                        'learned_acceleration_m_s2'))
            has_learned = True
        if compensation is None:
            friction = disturbance = self._zero_joints
            joint_terms = _NO_COMPENSATION if self.model.nv == 6 else np.zeros(self.model.nv)
        else:
            friction, disturbance = compensation.friction_nm, compensation.disturbance_nm
            joint_terms = np.add(friction, disturbance, dtype=float)
        law = LawInputs(compensation=joint_terms, learned=learned, has_learned=has_learned,
                        state=self._state, freeze=self._saturated, dt=dt_s)
        if self.model.nv != 6:
            return self._redundant_step(q, v, reference, robot, law, friction, disturbance)
        out = np.empty(OUT_SIZE)
        frame, sweeps, saturated = self._compiled_step(reference, robot, law, out)
        if frame is None:
            frame, sweeps, saturated = self._step_by_parts(reference, robot, law, out)
        if sweeps < 0:
            raise ControllerInputError(f'the SVD of the TCP Jacobian did not converge at q = '
                                       f'{q.tolist()}')
        self._saturated = saturated
        return ControlOutput.from_row(out, frame, saturated, friction, disturbance, has_learned)

    def _redundant_step(self, q: np.ndarray, v: np.ndarray, reference: TaskReference,
                        robot: RobotState, law: LawInputs, friction: np.ndarray,
                        disturbance: np.ndarray) -> ControlOutput:
        """
        Take the step of an arm of more than six joints (:mod:`..redundancy`).

        The law's compiled step runs in task space (J = I, M = Lambda, h = 0, no limits): its
        torque row is the task-space force ``Lambda (a_cmd - J-dot v)`` and its terms; J^T
        maps them to the joints, h, the projected posture torque and the compensation are
        added, then the effort limits.
        """
        mass = np.triu(robot.mass_upper) + np.triu(robot.mass_upper, 1).T
        jacobian = np.array(robot.jacobian)
        terms = redundant_terms(jacobian, mass, q, v, self._posture)
        task = robot._replace(jacobian=np.eye(6), mass_upper=terms.lam, nonlinear=np.zeros(6))
        task_law = law._replace(compensation=np.zeros(6))
        out = np.empty(OUT_SIZE)
        frame, sweeps, _ = self._compiled_step(reference, task, task_law, out, _NO_LIMITS)
        if frame is None:
            frame, sweeps, _ = self._step_by_parts(reference, task, task_law, out, _NO_LIMITS)
        tau_requested, tau_terms = joint_torques(out, jacobian, robot.nonlinear, terms,
                                                 law.compensation, friction, disturbance,
                                                 law.has_learned)
        tau, saturated = self._limit(tau_requested)
        return task_output(out, frame, tau, tau_requested, saturated, terms.s_min, tau_terms)

    def _robot_state(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """Ask Pinocchio for the TCP kinematics and the dynamics at (q, v), in one pass."""
        model, data, frame_id = self.model.model, self.model.data, self.model.tcp_frame_id
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacement(model, data, frame_id)
        if self._data_views is None or self._data_views[0] is not data:
            # Views of the Data that the calls above write in place (M, h, the TCP
            # placement): taken once, not converted anew at every step.
            placement = data.oMf[frame_id]
            self._data_views = (data, data.M, data.nle, placement.translation,
                                placement.rotation)
        _, mass, nonlinear, translation, rotation = self._data_views
        return RobotState(
            position=translation, rotation=rotation,
            twist=pin.getFrameVelocity(model, data, frame_id, _LWA).vector,
            jacobian=pin.getFrameJacobian(model, data, frame_id, _LWA),
            bias=pin.getFrameClassicalAcceleration(model, data, frame_id, _LWA).vector,
            mass_upper=mass, nonlinear=nonlinear)

    def _compiled_step(self, reference: TaskReference, robot: RobotState, law: LawInputs,
                       out: np.ndarray, limits: Optional[np.ndarray] = None
                       ) -> tuple[Optional[LocalFrame], int, bool]:
        """
        Run the frame, its rates, the law and the limits in one compiled call, if it can.

        :return: (the frame, or None when the general path must take the step: another
            tracker, a Frenet frame, a point the frame rules refuse; the SVD's sweeps;
            saturated).
        """
        if self._kernel_arguments is None:
            return None, 0, False
        try:
            tracker = self._kernel_arguments()
        except LocalFrameError:
            return None, 0, False  # invalid tracker options: the general path raises, saying which
        matrix = np.empty((3, 3))
        status, sweeps, saturated, curvature, source, order = self._task_space_step(
            self._gain_row, reference.packed, *tracker, matrix, np.empty((5, 3)), *robot, *law,
            self.model.effort_limits_nm if limits is None else limits, out)
        if status != FRAME_OK or source == FRENET_CODE:
            return None, sweeps, saturated
        return self._tracker.accept(matrix, curvature, source, order), sweeps, saturated

    def _step_by_parts(self, reference: TaskReference, robot: RobotState, law: LawInputs,
                       out: np.ndarray, limits: Optional[np.ndarray] = None
                       ) -> tuple[LocalFrame, int, bool]:
        """
        Take the step one piece at a time: the tracker's frame, its rates, the law, the limits.

        Another tracker, a Frenet frame (its rates get the torsion twist in Python) or a
        point the frame rules refuse (the tracker raises, saying why).

        :return: (the frame, the SVD's sweeps, saturated).
        """
        frame = self._frame(reference)
        sweeps = self._step_kernel(self._gain_row, reference.packed, frame.matrix,
                                   frame_rates_row(reference, frame), *robot, *law, out)
        saturated = limit_into(out[OUT_TAU_REQUESTED[0]:OUT_TAU_REQUESTED[1]],
                               self.model.effort_limits_nm if limits is None else limits,
                               out[OUT_TAU[0]:OUT_TAU[1]])
        return frame, sweeps, saturated
