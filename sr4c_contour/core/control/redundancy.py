"""
Redundancy resolution of the task-space laws for an arm of more than six joints.

The task (TCP position and orientation) has six coordinates; an arm of ``n > 6`` joints has
``n - 6`` more. The laws keep their task-space command ``a_cmd`` (6,) and the redundancy is
resolved in the null space of the task, in the operational-space form (Khatib 1987):

- ``Lambda = (J M^-1 J^T + l^2 I)^-1``, the task-space inertia, with the damping ``l^2`` of
  :func:`~sr4c_contour.core.control.kernels.damping_squared` at the smallest singular value
  of J (zero above its threshold: the exact inverse there, as for a six-joint arm);
- the task torque ``tau_task = J^T Lambda (a_cmd - J-dot v)``; for a square, invertible J this
  is ``M J^-1 (a_cmd - J-dot v)``, the six-joint law's;
- the dynamically consistent inverse ``J_bar = M^-1 J^T Lambda`` and the null-space projector
  ``N = I - J_bar J``; a joint torque ``N^T tau_0`` with ``N^T = I - J^T J_bar^T`` gives no
  task-space acceleration (``J M^-1 N^T = 0``) and so does not disturb the task;
- the posture task ``tau_0 = M (k_p (q_rest - q) - k_d v)`` towards the rest posture, with
  ``k_p = (2 pi f)^2`` and ``k_d = 2 zeta 2 pi f`` (``controller.null_space.*``). Since
  ``M^-1 N^T M = N``, the joint acceleration it adds is ``N (k_p (q_rest - q) - k_d v)``: a
  damped second-order motion towards the rest posture, projected on the self-motions.

The torque is ``tau = tau_task + h + N^T tau_0`` (+ the joint-space compensation).
:func:`task_space_inertia` and :func:`null_space_transpose` are the formulas; the
controllers call :func:`redundant_terms`.
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.control.kernels import damping_squared
from sr4c_contour.core.control.references import ControlOutput, TorqueTerms
from sr4c_contour.core.control.task_space_kernels import (
    OUT_CONTOUR_COMPONENTS, OUT_FEEDBACK, OUT_INTEGRAL, OUT_LEARNED, OUT_ORIENTATION_ERROR,
    OUT_TASK_COMMAND, OUT_TAU_REQUESTED, OUT_TRACKING_ERROR)
from sr4c_contour.core.control.validation import ControllerInputError
from sr4c_contour.core.geometry.local_frame import LocalFrame


@dataclass(frozen=True)
class PostureTask:
    """
    The null-space posture task of a redundant arm: towards ``rest_rad``, damped.

    :param rest_rad: rest posture (n,), rad.
    :param bandwidth_hz: natural frequency f of the posture motion, Hz (> 0).
    :param damping_ratio: its damping ratio zeta (> 0).
    """

    rest_rad: tuple[float, ...]
    bandwidth_hz: float = 1.0
    damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        """Check the values (finite rest posture, positive gains)."""
        rest = np.asarray(self.rest_rad, float)
        if rest.ndim != 1 or not np.all(np.isfinite(rest)):
            raise ControllerInputError(f'the rest posture must be finite joint angles, got '
                                       f'{self.rest_rad!r}')
        for name in ('bandwidth_hz', 'damping_ratio'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ControllerInputError(f'the posture task {name} must be > 0, got {value!r}')

    @property
    def stiffness(self) -> float:
        """Return k_p = (2 pi f)^2, 1/s^2."""
        return (2.0 * math.pi * self.bandwidth_hz) ** 2

    @property
    def damping(self) -> float:
        """Return k_d = 2 zeta (2 pi f), 1/s."""
        return 2.0 * self.damping_ratio * 2.0 * math.pi * self.bandwidth_hz

    def torque(self, q: np.ndarray, v: np.ndarray, mass: np.ndarray) -> np.ndarray:
        """
        Return the posture torque tau_0 = M (k_p (q_rest - q) - k_d v) before the projection.

        :param q: joint positions (n,), rad.
        :param v: joint velocities (n,), rad/s.
        :param mass: M (n, n).
        :return: (n,), N m.
        """
        rest = np.asarray(self.rest_rad, float)
        if rest.shape != q.shape:
            raise ControllerInputError(f'the rest posture has {rest.size} joints, the arm '
                                       f'{q.size}')
        return mass @ (self.stiffness * (rest - q) - self.damping * v)


def task_space_inertia(jacobian: np.ndarray, mass: np.ndarray, damping2: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """
    Return Lambda = (J M^-1 J^T + l^2 I)^-1 and M^-1 J^T.

    :param jacobian: J (6, n).
    :param mass: M (n, n), symmetric positive definite.
    :param damping2: l^2 (0: the exact task-space inertia).
    :return: (Lambda (6, 6), symmetric; M^-1 J^T (n, 6)).
    """
    factor = np.linalg.cholesky(mass)
    inverse_mass_jt = np.linalg.solve(factor.T, np.linalg.solve(factor, jacobian.T))
    inverse = jacobian @ inverse_mass_jt
    inverse = 0.5 * (inverse + inverse.T) + damping2 * np.eye(jacobian.shape[0])
    lam = np.linalg.inv(inverse)
    return 0.5 * (lam + lam.T), inverse_mass_jt


def null_space_transpose(jacobian: np.ndarray, lam: np.ndarray, inverse_mass_jt: np.ndarray
                         ) -> np.ndarray:
    """
    Return N^T = I - J^T J_bar^T, with J_bar = M^-1 J^T Lambda.

    :param jacobian: J (6, n).
    :param lam: Lambda (6, 6) (:func:`task_space_inertia`).
    :param inverse_mass_jt: M^-1 J^T (n, 6).
    :return: (n, n).
    """
    j_bar_t = lam @ inverse_mass_jt.T
    return np.eye(jacobian.shape[1]) - jacobian.T @ j_bar_t


class WeightedInverse:
    """
    Solve J x = rhs for an arm of more than six joints with the inertia-weighted inverse.

    ``x = J_bar rhs = M^-1 J^T Lambda rhs`` (:func:`task_space_inertia`, damped as the
    controllers' step): the joint velocity of least kinetic energy that gives the task
    velocity ``rhs``, the one the null-space projector leaves the posture task beside.

    :param jacobian: J (6, n).
    :param mass: M (n, n).
    """

    def __init__(self, jacobian: np.ndarray, mass: np.ndarray) -> None:
        """Factor J and M."""
        self.s_min = float(np.linalg.svd(jacobian, compute_uv=False)[-1])
        self._lam, self._inverse_mass_jt = task_space_inertia(
            jacobian, mass, float(damping_squared(self.s_min)))

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """
        Return x = J_bar rhs.

        :param rhs: (6,).
        :return: x (n,).
        """
        return self._inverse_mass_jt @ (self._lam @ rhs)


@dataclass(frozen=True)
class RedundantTerms:
    """
    What a redundant step needs of the arm at (q, v).

    :param lam: the (damped) task-space inertia Lambda (6, 6).
    :param null_torque_nm: N^T tau_0, the projected posture torque (n,).
    :param s_min: the smallest singular value of J.
    :param damping2: the damping l^2 used.
    """

    lam: np.ndarray
    null_torque_nm: np.ndarray
    s_min: float
    damping2: float


def redundant_terms(jacobian: np.ndarray, mass: np.ndarray, q: np.ndarray, v: np.ndarray,
                    posture: PostureTask) -> RedundantTerms:
    """
    Return Lambda and the projected posture torque of one step (module docstring).

    :param jacobian: J (6, n), LOCAL_WORLD_ALIGNED.
    :param mass: M (n, n), symmetric.
    :param q: joint positions (n,), rad.
    :param v: joint velocities (n,), rad/s.
    :param posture: the posture task.
    :return: the terms.
    :raises ControllerInputError: when J or M is not finite, or M not positive definite.
    """
    if posture is None:
        raise ControllerInputError('a redundant arm needs its posture task: reset() first')
    if not (np.all(np.isfinite(jacobian)) and np.all(np.isfinite(mass))):
        raise ControllerInputError(f'non-finite Jacobian or mass matrix at q = {q.tolist()}')
    s_min = float(np.linalg.svd(jacobian, compute_uv=False)[-1])
    damping2 = float(damping_squared(s_min))
    try:
        lam, inverse_mass_jt = task_space_inertia(jacobian, mass, damping2)
    except np.linalg.LinAlgError as error:
        raise ControllerInputError(f'the mass matrix at q = {q.tolist()} is not positive '
                                   f'definite: {error}') from None
    projector_t = null_space_transpose(jacobian, lam, inverse_mass_jt)
    return RedundantTerms(lam, projector_t @ posture.torque(q, v, mass), s_min, damping2)


def _span(row: np.ndarray, span: tuple[int, int]) -> np.ndarray:
    return row[span[0]:span[1]]


def joint_torques(row: np.ndarray, jacobian: np.ndarray, nonlinear: np.ndarray,
                  terms: RedundantTerms, compensation: np.ndarray, friction: np.ndarray,
                  disturbance: np.ndarray, has_learned: bool
                  ) -> tuple[np.ndarray, TorqueTerms]:
    """
    Map a task-space step's row to joint torques: J^T F + h + N^T tau_0 + compensation.

    The row is that of the law's step run with J = I, M = Lambda and h = 0: its torque
    fields are task-space forces. The feedback term is ``J^T F_feedback`` plus the posture
    torque (a feedback on the posture), the learned term ``J^T F_learned``, the feed-forward
    the rest of the law's torque (``h`` and the desired motion's part).

    :param row: the step's output row.
    :param jacobian: J (6, n).
    :param nonlinear: h (n,).
    :param terms: the step's :class:`RedundantTerms`.
    :param compensation: joint-space compensation (n,) (friction + disturbance).
    :param friction: the friction term (n,).
    :param disturbance: the disturbance term (n,).
    :param has_learned: whether the row holds a learned term.
    :return: (the requested torque (n,), its terms).
    """
    transpose = jacobian.T
    law = transpose @ _span(row, OUT_TAU_REQUESTED) + nonlinear + terms.null_torque_nm
    feedback = transpose @ _span(row, OUT_FEEDBACK) + terms.null_torque_nm
    learned = (transpose @ _span(row, OUT_LEARNED) if has_learned
               else np.zeros(jacobian.shape[1]))
    split = TorqueTerms(feedback_nm=feedback, feedforward_nm=law - feedback - learned,
                        friction_nm=friction, disturbance_nm=disturbance, learned_nm=learned)
    return law + compensation, split


def task_output(row: np.ndarray, frame: LocalFrame, tau: np.ndarray, tau_requested: np.ndarray,
                saturated: bool, s_min: float, terms: TorqueTerms) -> ControlOutput:
    """
    Return the output of a redundant step: the task fields from the row, the joint torques.

    :param row: the task-space step's output row.
    :param frame: the local frame of the step.
    :param tau: the limited torque (n,).
    :param tau_requested: the torque before the limits (n,).
    :param saturated: whether it was clipped.
    :param s_min: the smallest singular value of J.
    :param terms: the requested torque's terms.
    :return: the output.
    """
    return ControlOutput(
        tau_nm=tau, tau_requested_nm=tau_requested, saturated=saturated,
        tracking_error_m=_span(row, OUT_TRACKING_ERROR).copy(),
        contour_components_m=_span(row, OUT_CONTOUR_COMPONENTS).copy(), frame=frame,
        orientation_error_rad=_span(row, OUT_ORIENTATION_ERROR).copy(),
        task_acceleration_cmd=_span(row, OUT_TASK_COMMAND).copy(),
        contour_integral_m_s=_span(row, OUT_INTEGRAL).copy(), min_singular_value=s_min,
        terms=terms)
