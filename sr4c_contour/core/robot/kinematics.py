"""
Inverse kinematics of the SR4C tool centre point and the feasibility check of a whole path.

The paper controls the TCP position only; a 6-axis arm also needs an orientation task, so every
pose here is a position plus a fixed (or per-point) tool orientation, by default
:func:`tool_orientation`. The pose error is ``e = [p_d - p; log3(R_d R^T)]`` in world axes (SI:
m, rad), and all Jacobians are the model's ``LOCAL_WORLD_ALIGNED`` ones.

:func:`check_path_feasibility` solves IK along a sampled path, warm-started from the previous
solution (so it follows one continuous branch), and raises :class:`PathInfeasibleError` before
anything moves if a point is unreachable, a joint leaves its limits minus a margin, or the
Jacobian's smallest singular value drops below a threshold. The singular values are those of the
6x6 mixed-unit Jacobian (linear rows in m/rad, angular rows in rad/rad), so thresholds on them
are tied to that scaling.
"""

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.robot.model import RobotModel

#: IK seed of PAPER-NOTES.md: the home pose q = 0 is a wrist singularity (joints 4 and 6
#: aligned) and a bad seed; bending joint 5 by 0.6 rad puts the seed on the wrist-up branch.
DEFAULT_SEED_Q = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])

#: TCP orientation at q = 0 (world_R_tcp): the tool axis, z of the tcp frame, is along +x.
HOME_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

#: Default margin kept from every joint limit by :func:`check_path_feasibility`.
DEFAULT_JOINT_MARGIN_RAD = math.radians(5.0)

#: Default lower bound on the smallest singular value of the TCP Jacobian. The default
#: orientation keeps it above 0.156 along the paper's lemniscate, the tool-normal orientation
#: drops to 2.3e-4 near the crossing; 0.02 (cond(J) of about 90) separates them with room on
#: both sides.
DEFAULT_MIN_SINGULAR_VALUE = 0.02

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


class PathInfeasibleError(RobotError):
    """
    A sampled path cannot be executed: the message says where along the path and why.

    Attributes: ``index`` (first offending sample), ``parameter`` (its path parameter or time,
    or ``None``), ``point_m`` (3,), ``reason`` (``'unreachable'``, ``'joint_limit'`` or
    ``'singular'``) and ``offending_indices`` (every sample that fails the same test; only the
    first for ``'unreachable'``, since the warm-started chain stops there).
    """

    def __init__(self, message: str, *, index: int, parameter: float | None,
                 point_m: np.ndarray, reason: str, offending_indices: np.ndarray) -> None:
        """
        Build the error with its location.

        :param message: human-readable description (where and why).
        :param index: first offending sample.
        :param parameter: path parameter or time of that sample, if known.
        :param point_m: Cartesian point of that sample in m.
        :param reason: ``'unreachable'``, ``'joint_limit'`` or ``'singular'``.
        :param offending_indices: all samples failing the same test.
        """
        super().__init__(message)
        self.index = int(index)
        self.parameter = parameter
        self.point_m = np.array(point_m, dtype=float)
        self.reason = reason
        self.offending_indices = np.array(offending_indices, dtype=int)


@dataclass(frozen=True)
class IkResult:
    """Solution of :func:`solve_ik`."""

    q: np.ndarray                 # (6,) rad
    iterations: int               # Jacobian evaluations (accepted or rejected LM steps)
    position_error_m: float       # |p_d - p| at q
    orientation_error_rad: float  # |log3(R_d R^T)| at q


@dataclass(frozen=True)
class FeasibilityReport:
    """IK along a path and the margins it keeps; produced by :func:`check_path_feasibility`."""

    q: np.ndarray                      # (N, 6) rad
    min_singular_values: np.ndarray    # (N,) smallest singular value of the TCP Jacobian
    condition_numbers: np.ndarray      # (N,) sigma_max / sigma_min
    joint_margins_rad: np.ndarray      # (N, 6) distance to the nearer limit, > 0 inside
    iterations: np.ndarray             # (N,) IK iterations per point
    position_errors_m: np.ndarray      # (N,) IK residual
    orientation_errors_rad: np.ndarray  # (N,) IK residual
    worst_singular_index: int          # argmin of min_singular_values
    worst_margin_index: int            # sample with the smallest joint margin
    worst_margin_joint: int            # 1-based joint with the smallest margin
    max_joint_step_rad: float          # largest |q[k] - q[k-1]| (a branch switch shows here)

    @property
    def min_singular_value(self) -> float:
        """Return the smallest singular value along the path."""
        return float(self.min_singular_values.min())

    @property
    def max_condition_number(self) -> float:
        """Return the largest condition number of the TCP Jacobian along the path."""
        return float(self.condition_numbers.max())

    @property
    def min_joint_margin_rad(self) -> float:
        """Return the smallest distance of any joint to its limit along the path."""
        return float(self.joint_margins_rad.min())

    def joint_range_rad(self, joint: int) -> tuple[float, float]:
        """
        Return the range a joint covers along the path.

        :param joint: 1-based joint number.
        :return: (min, max) in rad.
        :raises KinematicsInputError: for a joint number outside 1..6.
        """
        if joint not in range(1, 7):
            raise KinematicsInputError(f'joint must be 1..6, got {joint!r}')
        column = self.q[:, joint - 1]
        return float(column.min()), float(column.max())


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tool_orientation(pitch_rad: float = math.pi / 4.0) -> np.ndarray:
    """
    Return the default fixed tool orientation: the home orientation pitched up about world y.

    At q = 0 the tool axis (z of the tcp frame) points along +x, normal to the paper's path
    plane x = 420 mm; holding that orientation puts the wrist into a singularity at the
    lemniscate's crossing. This returns ``Ry(-pitch_rad) @ HOME_ROTATION``: a positive pitch
    tilts the tool axis *up*, to ``(cos pitch, 0, sin pitch)`` (a right-handed rotation about
    +y by a positive angle would tilt +x down, hence the minus sign).

    Measured along the lemniscate of PAPER-NOTES.md (x = 420 mm, z0 = 715 mm, a = 100 mm, 316
    points) with seed :data:`DEFAULT_SEED_Q`: pitch +45 deg (this default, tool axis up) gives
    cond(J) <= 11.7, smallest singular value 0.156 and joint 5 in [48.1, 61.0] deg, matching the
    notes' claim. Pitch -45 deg (tool axis down) is not the notes' orientation: from the same
    seed IK lands on the flipped wrist, joint 5 near -57 deg, beyond its -30 deg lower limit.
    Tested in test/core/test_kinematics.py.

    :param pitch_rad: upward tilt of the tool axis from +x, in rad.
    :return: world_R_tcp, a 3x3 rotation matrix.
    :raises KinematicsInputError: when the pitch is not finite.
    """
    if not math.isfinite(pitch_rad):
        raise KinematicsInputError(f'pitch_rad must be finite, got {pitch_rad!r}')
    return _rot_y(-pitch_rad) @ HOME_ROTATION


def _check_rotation(rotation: np.ndarray, name: str = 'rotation') -> np.ndarray:
    array = np.asarray(rotation, dtype=float)
    if array.shape != (3, 3):
        raise KinematicsInputError(f'{name} must have shape (3, 3), got {array.shape}')
    deviation = np.abs(array.T @ array - np.eye(3)).max() if np.all(np.isfinite(array)) else np.inf
    if deviation > _ROTATION_TOLERANCE or np.linalg.det(array) <= 0.0:
        raise KinematicsInputError(
            f'{name} must be a rotation matrix (R^T R = I within {_ROTATION_TOLERANCE:g}, '
            f'det = +1), got deviation {deviation:.3g} and det {np.linalg.det(array):.6g}')
    return array


def _check_vector(value: np.ndarray, size: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,):
        raise KinematicsInputError(f'{name} must have shape ({size},), got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise KinematicsInputError(f'{name} has non-finite entries: {array.tolist()}')
    return array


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
    position_m = _check_vector(position_m, 3, 'position_m')
    rotation = _check_rotation(rotation)
    q = _check_vector(q_seed, 6, 'q_seed').copy()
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
        step = np.linalg.solve(a_matrix.T @ a_matrix + mu * np.eye(6), a_matrix.T @ error)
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


def _where(index: int, point_m: np.ndarray, parameters: np.ndarray | None,
           parameter_name: str) -> str:
    where = f'index {index}'
    if parameters is not None:
        where += f' ({parameter_name} = {parameters[index]:.6g})'
    return where + f', point {np.round(point_m * 1e3, 3).tolist()} mm'


def _rotations_for(rotation: np.ndarray, count: int) -> np.ndarray:
    array = np.asarray(rotation, dtype=float)
    if array.shape == (3, 3):
        _check_rotation(array)
        return np.broadcast_to(array, (count, 3, 3))
    if array.shape != (count, 3, 3):
        raise KinematicsInputError(
            f'rotation must have shape (3, 3) or ({count}, 3, 3), got {array.shape}')
    for index in range(count):
        _check_rotation(array[index], f'rotation[{index}]')
    return array


def check_path_feasibility(model: RobotModel, positions_m: np.ndarray, rotation: np.ndarray,
                           q_seed: np.ndarray = DEFAULT_SEED_Q, *,
                           joint_margin_rad: float = DEFAULT_JOINT_MARGIN_RAD,
                           min_singular_value: float = DEFAULT_MIN_SINGULAR_VALUE,
                           parameters: np.ndarray | None = None, parameter_name: str = 'u',
                           tolerance_m: float = 1e-10, tolerance_rad: float = 1e-10,
                           max_iterations: int = 100) -> FeasibilityReport:
    """
    Solve IK along a sampled path and refuse it before anything moves if it is not executable.

    Each point is solved with :func:`solve_ik` (limits ignored inside the solver, checked here
    with the margin), warm-started from the previous solution, so the joint path is the branch
    continuous with ``q_seed``. The path is rejected when a point is unreachable (IK does not
    converge: reported with the distance left), when a joint comes closer than
    ``joint_margin_rad`` to a limit (or crosses it), or when the smallest singular value of the
    TCP Jacobian falls below ``min_singular_value``. Unreachability is checked first (the chain
    stops there), then limits, then singularity, each reporting the first offending sample.

    :param model: the robot model.
    :param positions_m: TCP positions (N, 3) in m.
    :param rotation: world_R_tcp, one (3, 3) for the whole path or (N, 3, 3).
    :param q_seed: IK seed for the first point (6,) in rad.
    :param joint_margin_rad: distance to keep from every joint limit, rad (>= 0).
    :param min_singular_value: smallest admissible singular value of the TCP Jacobian (>= 0).
    :param parameters: optional (N,) path parameter or time of each sample, for messages.
    :param parameter_name: name of that parameter in messages, e.g. ``'u'`` or ``'t [s]'``.
    :param tolerance_m: IK position tolerance.
    :param tolerance_rad: IK orientation tolerance.
    :param max_iterations: IK iteration bound per point.
    :return: joint solutions and margins along the path.
    :raises KinematicsInputError: on badly shaped or invalid arguments.
    :raises PathInfeasibleError: naming where (index, parameter, point in mm) and why.
    """
    positions_m = np.asarray(positions_m, dtype=float)
    if positions_m.ndim != 2 or positions_m.shape[1] != 3 or positions_m.shape[0] < 1:
        raise KinematicsInputError(f'positions_m must have shape (N, 3) with N >= 1, '
                                   f'got {positions_m.shape}')
    if not np.all(np.isfinite(positions_m)):
        raise KinematicsInputError('positions_m has non-finite entries')
    count = positions_m.shape[0]
    rotations = _rotations_for(rotation, count)
    if parameters is not None:
        parameters = np.asarray(parameters, dtype=float)
        if parameters.shape != (count,):
            raise KinematicsInputError(f'parameters must have shape ({count},), '
                                       f'got {parameters.shape}')
    for name, value in (('joint_margin_rad', joint_margin_rad),
                        ('min_singular_value', min_singular_value)):
        if not (math.isfinite(value) and value >= 0.0):
            raise KinematicsInputError(f'{name} must be finite and >= 0, got {value!r}')
    q = _check_vector(q_seed, 6, 'q_seed')

    q_path = np.empty((count, 6))
    singular = np.empty((count, 6))
    iterations = np.empty(count, dtype=int)
    position_errors = np.empty(count)
    orientation_errors = np.empty(count)
    for index in range(count):
        try:
            result = solve_ik(model, positions_m[index], rotations[index], q,
                              tolerance_m=tolerance_m, tolerance_rad=tolerance_rad,
                              max_iterations=max_iterations, joint_limits='ignore')
        except InverseKinematicsError as error:
            where = _where(index, positions_m[index], parameters, parameter_name)
            raise PathInfeasibleError(
                f'path infeasible at {where}: unreachable, IK did not '
                f'converge ({error.position_error_m * 1e3:.4g} mm and '
                f'{math.degrees(error.orientation_error_rad):.4g} deg left after '
                f'{error.iterations} iterations, warm-started from the previous point)',
                index=index, parameter=None if parameters is None else parameters[index],
                point_m=positions_m[index], reason='unreachable',
                offending_indices=[index]) from error
        q = result.q
        q_path[index] = q
        singular[index] = np.linalg.svd(model.tcp_jacobian(q), compute_uv=False)
        iterations[index] = result.iterations
        position_errors[index] = result.position_error_m
        orientation_errors[index] = result.orientation_error_rad

    lower, upper = model.lower_limits_rad, model.upper_limits_rad
    margins = np.minimum(q_path - lower, upper - q_path)
    bad = np.flatnonzero((margins < joint_margin_rad).any(axis=1))
    if bad.size:
        index = int(bad[0])
        joint = int(np.argmin(margins[index]))
        upper_side = upper[joint] - q_path[index, joint] < q_path[index, joint] - lower[joint]
        limit = upper[joint] if upper_side else lower[joint]
        side = 'upper' if upper_side else 'lower'
        margin = margins[index, joint]
        worst_flat = int(np.argmin(margins))
        if margin < 0.0:
            why = (f'joint {joint + 1} beyond its {side} limit by {math.degrees(-margin):.4g} '
                   f'deg')
        else:
            why = (f'joint {joint + 1} within {math.degrees(margin):.4g} deg of its {side} '
                   f'limit, {math.degrees(joint_margin_rad - margin):.4g} deg inside the '
                   f'{math.degrees(joint_margin_rad):.4g} deg margin')
        raise PathInfeasibleError(
            f'path infeasible at {_where(index, positions_m[index], parameters, parameter_name)}'
            f': {why} (q{joint + 1} = {math.degrees(q_path[index, joint]):.4g} deg, limit '
            f'{math.degrees(limit):.4g} deg); {bad.size} of {count} samples violate the '
            f'limits minus margin, the worst at index {worst_flat // 6} (joint '
            f'{worst_flat % 6 + 1}, {math.degrees(margins.flat[worst_flat]):.4g} deg from its '
            f'limit)',
            index=index, parameter=None if parameters is None else parameters[index],
            point_m=positions_m[index], reason='joint_limit', offending_indices=bad)

    smallest = singular[:, -1]
    bad = np.flatnonzero(smallest < min_singular_value)
    if bad.size:
        index = int(bad[0])
        worst = int(np.argmin(smallest))
        raise PathInfeasibleError(
            f'path infeasible at {_where(index, positions_m[index], parameters, parameter_name)}'
            f': near a singularity, smallest singular value of the TCP Jacobian '
            f'{smallest[index]:.3g} below the margin {min_singular_value:.3g} (cond(J) = '
            f'{singular[index, 0] / smallest[index]:.3g}); {bad.size} of {count} samples are '
            f'below it, the worst at index {worst} ({smallest[worst]:.3g})',
            index=index, parameter=None if parameters is None else parameters[index],
            point_m=positions_m[index], reason='singular', offending_indices=bad)

    with np.errstate(divide='ignore'):
        condition = singular[:, 0] / smallest
    flat = int(np.argmin(margins))
    steps = np.abs(np.diff(q_path, axis=0))
    return FeasibilityReport(
        q=q_path, min_singular_values=smallest, condition_numbers=condition,
        joint_margins_rad=margins, iterations=iterations, position_errors_m=position_errors,
        orientation_errors_rad=orientation_errors,
        worst_singular_index=int(np.argmin(smallest)), worst_margin_index=flat // 6,
        worst_margin_joint=flat % 6 + 1,
        max_joint_step_rad=float(steps.max()) if steps.size else 0.0)
