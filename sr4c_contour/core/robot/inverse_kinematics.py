"""
Inverse kinematics of the SR4C tool centre point, by damped least squares on the pose.

The paper controls the TCP position only; a 6-axis arm also needs an orientation task, so every
pose here is a position plus a fixed (or per-point) tool orientation, by default
:func:`~sr4c_contour.core.robot.tool_orientation.tool_orientation`. The pose error is
``e = [p_d - p; log3(R_d R^T)]`` in world axes (SI: m, rad), and all Jacobians are the model's
``LOCAL_WORLD_ALIGNED`` ones. IK along a whole path is
:mod:`~sr4c_contour.core.robot.path_feasibility`.
"""

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from sr4c_contour.core.checks import finite_array
from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.robot.model import RobotModel

#: IK seed of PAPER-NOTES.md: the home pose q = 0 is a wrist singularity (joints 4 and 6
#: aligned) and a bad seed; bending joint 5 by 0.6 rad puts the seed on the wrist-up branch.
DEFAULT_SEED_Q = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])

_ROTATION_TOLERANCE = 1e-9
_MAX_DAMPING = 1e10
_MIN_DAMPING = 1e-14
_LIMIT_MODES = ('reject', 'clip', 'ignore')


class KinematicsInputError(RobotError):
    """An argument of a kinematics function has the wrong shape or an invalid value."""


class InverseKinematicsError(RobotError):
    """
    Inverse kinematics failed: the pose is unreachable from the seed, or beyond a joint limit.

    Attributes: ``reason`` (``'unreachable'`` or ``'joint_limit'``), ``q`` (last iterate),
    ``position_error_m``, ``orientation_error_rad``, ``iterations`` and, for a joint-limit
    failure, ``joint`` (1-based) and ``excess_rad``.
    """

    def __init__(self, message: str, *, reason: str, q: np.ndarray, position_error_m: float,
                 orientation_error_rad: float, iterations: int, joint: int | None = None,
                 excess_rad: float = 0.0) -> None:
        """
        Build the error with its diagnostics.

        :param message: human-readable description.
        :param reason: ``'unreachable'`` or ``'joint_limit'``.
        :param q: last iterate (6,) in rad.
        :param position_error_m: remaining position error.
        :param orientation_error_rad: remaining orientation error.
        :param iterations: iterations used.
        :param joint: offending joint (1-based) for a joint-limit failure.
        :param excess_rad: how far that joint is beyond its limit.
        """
        super().__init__(message)
        self.reason = reason
        self.q = np.array(q, dtype=float)
        self.position_error_m = float(position_error_m)
        self.orientation_error_rad = float(orientation_error_rad)
        self.iterations = int(iterations)
        self.joint = joint
        self.excess_rad = float(excess_rad)


@dataclass(frozen=True)
class IkResult:
    """Solution of :func:`solve_ik`."""

    q: np.ndarray                 # (6,) rad
    iterations: int               # Jacobian evaluations (accepted or rejected LM steps)
    position_error_m: float       # |p_d - p| at q
    orientation_error_rad: float  # |log3(R_d R^T)| at q


def check_rotation(rotation: np.ndarray, name: str = 'rotation') -> np.ndarray:
    """Return rotation as a float (3, 3) array; raise KinematicsInputError unless it is one."""
    array = np.asarray(rotation, dtype=float)
    if array.shape != (3, 3):
        raise KinematicsInputError(f'{name} must have shape (3, 3), got {array.shape}')
    deviation = np.abs(array.T @ array - np.eye(3)).max() if np.all(np.isfinite(array)) else np.inf
    if deviation > _ROTATION_TOLERANCE or np.linalg.det(array) <= 0.0:
        raise KinematicsInputError(
            f'{name} must be a rotation matrix (R^T R = I within {_ROTATION_TOLERANCE:g}, '
            f'det = +1), got deviation {deviation:.3g} and det {np.linalg.det(array):.6g}')
    return array


def check_vector(value: np.ndarray, size: int, name: str) -> np.ndarray:
    """Return value as a finite float (size,) array; raise KinematicsInputError otherwise."""
    return finite_array(value, (size,), name, KinematicsInputError)


def _pose_error(model: RobotModel, q: np.ndarray, position_m: np.ndarray,
                rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return the 6-D error [p_d - p; log3(R_d R^T)] and R_d R^T."""
    position, current = model.tcp_pose(q)
    error_rotation = rotation @ current.T
    return np.concatenate([position_m - position, pin.log3(error_rotation)]), error_rotation


def _limit_violation(model: RobotModel, q: np.ndarray) -> tuple[int, float, str]:
    """Return (0-based joint, excess, side) of the joint furthest beyond a limit."""
    below = model.lower_limits_rad - q
    above = q - model.upper_limits_rad
    excess = np.maximum(below, above)
    joint = int(np.argmax(excess))
    return joint, float(excess[joint]), 'lower' if below[joint] >= above[joint] else 'upper'


def solve_ik(model: RobotModel, position_m: np.ndarray, rotation: np.ndarray,
             q_seed: np.ndarray = DEFAULT_SEED_Q, *, tolerance_m: float = 1e-10,
             tolerance_rad: float = 1e-10, max_iterations: int = 100, damping: float = 1e-3,
             joint_limits: str = 'reject') -> IkResult:
    """
    Solve the TCP pose for q by damped least squares (Levenberg-Marquardt).

    The error is ``e = [p_d - p; log3(R_d R^T)]``; its Jacobian is
    ``-[J_v; Jlog3(R_d R^T) J_w]`` with the LOCAL_WORLD_ALIGNED TCP Jacobian, and each step
    solves ``(A^T A + mu I) dq = A^T e``. The damping ``mu`` adapts (Marquardt): divided by 10
    after a step that lowers ``|e|``, multiplied by 10 and the step retried otherwise. Damping
    changes the path, never the solution, and shrinking it near the solution keeps Gauss-Newton
    convergence even close to a singularity. The solver stays on the branch continuous with the
    seed (no 2 pi wrapping), which is what warm starting along a path needs.

    Joint limits (``joint_limits``): ``'reject'`` solves without limits and raises if the
    solution is outside them (naming the joint and the excess); ``'clip'`` projects every
    iterate onto the limits, so a pose reachable inside the limits is found even when the
    unconstrained path would leave them, and a pose that needs a joint beyond its limit ends as
    a non-converged (unreachable) failure; ``'ignore'`` returns the unconstrained solution.

    :param model: the robot model (its data is used as scratch space).
    :param position_m: desired TCP position (3,) in m, world frame.
    :param rotation: desired world_R_tcp (3, 3).
    :param q_seed: initial guess (6,) in rad.
    :param tolerance_m: convergence bound on |p_d - p|.
    :param tolerance_rad: convergence bound on |log3(R_d R^T)|.
    :param max_iterations: bound on LM iterations (accepted plus rejected steps).
    :param damping: initial LM damping mu (units of the squared Jacobian entries).
    :param joint_limits: ``'reject'``, ``'clip'`` or ``'ignore'`` (see above).
    :return: the solution and its residuals.
    :raises KinematicsInputError: on badly shaped or invalid arguments.
    :raises InverseKinematicsError: when the iteration does not converge (``reason`` is
        ``'unreachable'``) or, with ``'reject'``, the solution violates a limit
        (``'joint_limit'``).
    """
    position_m = check_vector(position_m, 3, 'position_m')
    rotation = check_rotation(rotation)
    q = check_vector(q_seed, model.nv, 'q_seed').copy()
    if joint_limits not in _LIMIT_MODES:
        raise KinematicsInputError(f'joint_limits must be one of {_LIMIT_MODES}, '
                                   f'got {joint_limits!r}')
    for name, value in (('tolerance_m', tolerance_m), ('tolerance_rad', tolerance_rad),
                        ('damping', damping)):
        if not (math.isfinite(value) and value > 0.0):
            raise KinematicsInputError(f'{name} must be positive and finite, got {value!r}')
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise KinematicsInputError(f'max_iterations must be a positive integer, '
                                   f'got {max_iterations!r}')
    lower, upper = model.lower_limits_rad, model.upper_limits_rad
    if joint_limits == 'clip':
        q = np.clip(q, lower, upper)
    error, error_rotation = _pose_error(model, q, position_m, rotation)
    cost = float(error @ error)
    mu = float(damping)
    iterations = 0
    converged = False
    while iterations < max_iterations:
        if (np.linalg.norm(error[:3]) <= tolerance_m
                and np.linalg.norm(error[3:]) <= tolerance_rad):
            converged = True
            break
        if mu > _MAX_DAMPING:
            break  # no step lowers the error: a local minimum of |e| away from the target
        iterations += 1
        jacobian = model.tcp_jacobian(q)
        a_matrix = np.vstack([jacobian[:3], pin.Jlog3(error_rotation) @ jacobian[3:]])
        step = np.linalg.solve(a_matrix.T @ a_matrix + mu * np.eye(model.nv), a_matrix.T @ error)
        candidate = q + step
        if joint_limits == 'clip':
            candidate = np.clip(candidate, lower, upper)
        new_error, new_rotation = _pose_error(model, candidate, position_m, rotation)
        new_cost = float(new_error @ new_error)
        if new_cost < cost:
            q, error, error_rotation, cost = candidate, new_error, new_rotation, new_cost
            mu = max(mu / 10.0, _MIN_DAMPING)
        else:
            mu *= 10.0
    else:
        converged = (np.linalg.norm(error[:3]) <= tolerance_m
                     and np.linalg.norm(error[3:]) <= tolerance_rad)
    position_error = float(np.linalg.norm(error[:3]))
    orientation_error = float(np.linalg.norm(error[3:]))
    if not converged:
        raise InverseKinematicsError(
            f'IK did not converge after {iterations} iterations: the pose is unreachable from '
            f'the seed; {position_error * 1e3:.4g} mm and {math.degrees(orientation_error):.4g}'
            f' deg left (target {np.round(position_m * 1e3, 3).tolist()} mm)',
            reason='unreachable', q=q, position_error_m=position_error,
            orientation_error_rad=orientation_error, iterations=iterations)
    if joint_limits == 'reject':
        joint, excess, side = _limit_violation(model, q)
        if excess > 0.0:
            limit = (lower if side == 'lower' else upper)[joint]
            raise InverseKinematicsError(
                f'IK solution has joint {joint + 1} beyond its {side} limit by '
                f'{math.degrees(excess):.4g} deg (q{joint + 1} = {math.degrees(q[joint]):.4g} '
                f'deg, limit {math.degrees(limit):.4g} deg)',
                reason='joint_limit', q=q, position_error_m=position_error,
                orientation_error_rad=orientation_error, iterations=iterations,
                joint=joint + 1, excess_rad=excess)
    return IkResult(q, iterations, position_error, orientation_error)
