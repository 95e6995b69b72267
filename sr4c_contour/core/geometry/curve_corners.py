"""
Corners of a curve (interior parameters where its tangent jumps) and foot points across them.

A G-code path whose corners are kept sharp is only C0 at them. For a point inside such a corner
the squared distance to the curve has two local minima, one on each side of the corner: a
foot-point search that continues from the previous foot point (the tracker) would stay on the
incoming side while the arm moves along the outgoing one, and report the distance to the
incoming line's extension. :func:`nearest_across_corners` also solves on the far side of every
corner in the search window and keeps the nearer foot point, so the contour error at a corner
is the distance to the path.

Only interior knots of full multiplicity (the degree: where a B-spline can lose tangent
continuity) whose two one-sided tangents differ by more than :data:`MIN_CORNER_TURN_RAD`
count. Below that turn the two minima are within d sin(turn) of each other for a point at d from
the corner (under 0.02 um at 10 um), and the seam of a closed curve is not a corner: the path
starts and ends at rest there (the paper's lemniscate NURBS has a 3.4 deg seam kink and no
interior corner, so its foot points are untouched).
"""

import math

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome
from sr4c_contour.core.geometry.projection_newton import safeguarded_newton
from sr4c_contour.core.geometry.projection_problem import ProjectionProblem

#: Tangent breaks above this turn are corners.
MIN_CORNER_TURN_RAD = math.radians(0.1)
NO_CORNERS = np.zeros(0)
NO_CORNERS.setflags(write=False)


def corner_parameters(curve: ParametricCurve) -> np.ndarray:
    """
    Return the interior parameters where the curve's tangent turns by more than 0.1 deg.

    :param curve: any curve; one without ``knots`` and ``degree`` has no corners.
    :return: sorted read-only array (empty for a smooth curve).
    """
    knots, degree = getattr(curve, 'knots', None), getattr(curve, 'degree', None)
    if knots is None or degree is None:
        return NO_CORNERS
    values, counts = np.unique(np.asarray(knots, dtype=float), return_counts=True)
    candidates = values[(counts >= degree) & (values > curve.u_start) & (values < curve.u_end)]
    corners = []
    for u in candidates.tolist():
        left = curve.derivatives(np.nextafter(u, -math.inf), 1)[1]
        right = curve.derivatives(u, 1)[1]
        turn = math.atan2(float(np.linalg.norm(np.cross(left, right))), float(left @ right))
        if turn > MIN_CORNER_TURN_RAD:
            corners.append(u)
    if not corners:
        return NO_CORNERS
    result = np.array(corners)
    result.setflags(write=False)
    return result


def corners_in(corners: np.ndarray, lo: float, hi: float, period: float,
               closed: bool) -> 'list[float]':
    """
    Return the corners inside [lo, hi] (unwrapped: shifted by whole periods on a closed curve).

    :param corners: sorted corner parameters.
    :param lo: lower bound of the window.
    :param hi: upper bound.
    :param period: u_end - u_start.
    :param closed: whether the curve is periodic.
    :return: the corners as unwrapped parameters in the window.
    """
    if not corners.size:
        return []
    shifts = (-1, 0, 1) if closed else (0,)
    return [c + k * period for k in shifts for c in corners.tolist()
            if lo <= c + k * period <= hi]


def nearest_across_corners(problem: ProjectionProblem, foot: FootPoint, corners: 'list[float]',
                           lo: float, hi: float, tol_u: float,
                           max_iterations: int) -> FootPoint:
    """
    Return the nearest of a foot point and the foot points on both sides of each corner.

    :param problem: the curve and the point.
    :param foot: the foot point found in the window.
    :param corners: the corners inside the window (unwrapped).
    :param lo: lower bound of the window (unwrapped).
    :param hi: upper bound.
    :param tol_u: Newton tolerance on the parameter.
    :param max_iterations: Newton iterations per side.
    :return: ``foot``, or the nearer foot point found on a side of a corner.
    """
    best, iterations = foot, foot.iterations
    for corner in corners:
        for side_lo, side_hi, start in ((lo, corner, np.nextafter(corner, -math.inf)),
                                        (corner, hi, corner)):
            if side_hi <= side_lo:
                continue
            it, used, _ = safeguarded_newton(problem, start, side_lo, side_hi, tol_u,
                                             max_iterations)
            iterations += used
            distance = math.sqrt(it.g)
            if distance < best.distance_m:
                point = np.array(it.r)
                point.setflags(write=False)
                best = FootPoint(problem.wrap(it.s), point, distance, 0, FootPointOutcome.NEWTON)
    return FootPoint(best.u, best.point_m, best.distance_m, iterations, best.converged_by)
