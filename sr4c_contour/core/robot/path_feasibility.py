"""
The feasibility check of a whole path: IK along its samples, joint margins, singularity margin.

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

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.robot.inverse_kinematics import (check_rotation, check_vector,
                                                        DEFAULT_SEED_Q, InverseKinematicsError,
                                                        KinematicsInputError, solve_ik)
from sr4c_contour.core.robot.model import RobotModel

#: Default margin kept from every joint limit by :func:`check_path_feasibility`.
DEFAULT_JOINT_MARGIN_RAD = math.radians(5.0)

#: Default lower bound on the smallest singular value of the TCP Jacobian. The default
#: orientation keeps it above 0.156 along the paper's lemniscate, the tool-normal orientation
#: drops to 2.3e-4 near the crossing; 0.02 (cond(J) of about 90) separates them with room on
#: both sides.
DEFAULT_MIN_SINGULAR_VALUE = 0.02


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


def _where(index: int, point_m: np.ndarray, parameters: np.ndarray | None,
           parameter_name: str) -> str:
    where = f'index {index}'
    if parameters is not None:
        where += f' ({parameter_name} = {parameters[index]:.6g})'
    return where + f', point {np.round(point_m * 1e3, 3).tolist()} mm'


def _infeasible(index: int, positions_m: np.ndarray, parameters: np.ndarray | None,
                parameter_name: str, reason: str, detail: str,
                offending_indices) -> PathInfeasibleError:
    """Build the error for sample index: where (index, parameter, point in mm), then why."""
    return PathInfeasibleError(
        f'path infeasible at {_where(index, positions_m[index], parameters, parameter_name)}: '
        f'{detail}', index=index,
        parameter=None if parameters is None else parameters[index],
        point_m=positions_m[index], reason=reason, offending_indices=offending_indices)


def _rotations_for(rotation: np.ndarray, count: int) -> np.ndarray:
    array = np.asarray(rotation, dtype=float)
    if array.shape == (3, 3):
        check_rotation(array)
        return np.broadcast_to(array, (count, 3, 3))
    if array.shape != (count, 3, 3):
        raise KinematicsInputError(
            f'rotation must have shape (3, 3) or ({count}, 3, 3), got {array.shape}')
    for index in range(count):
        check_rotation(array[index], f'rotation[{index}]')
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
    q = check_vector(q_seed, model.nv, 'q_seed')

    q_path = np.empty((count, model.nv))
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
            raise _infeasible(
                index, positions_m, parameters, parameter_name, 'unreachable',
                f'unreachable, IK did not '
                f'converge ({error.position_error_m * 1e3:.4g} mm and '
                f'{math.degrees(error.orientation_error_rad):.4g} deg left after '
                f'{error.iterations} iterations, warm-started from the previous point)',
                [index]) from error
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
        raise _infeasible(
            index, positions_m, parameters, parameter_name, 'joint_limit',
            f'{why} (q{joint + 1} = {math.degrees(q_path[index, joint]):.4g} deg, limit '
            f'{math.degrees(limit):.4g} deg); {bad.size} of {count} samples violate the '
            f'limits minus margin, the worst at index {worst_flat // 6} (joint '
            f'{worst_flat % 6 + 1}, {math.degrees(margins.flat[worst_flat]):.4g} deg from its '
            f'limit)', bad)

    smallest = singular[:, -1]
    bad = np.flatnonzero(smallest < min_singular_value)
    if bad.size:
        index = int(bad[0])
        worst = int(np.argmin(smallest))
        raise _infeasible(
            index, positions_m, parameters, parameter_name, 'singular',
            f'near a singularity, smallest singular value of the TCP Jacobian '
            f'{smallest[index]:.3g} below the margin {min_singular_value:.3g} (cond(J) = '
            f'{singular[index, 0] / smallest[index]:.3g}); {bad.size} of {count} samples are '
            f'below it, the worst at index {worst} ({smallest[worst]:.3g})', bad)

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
