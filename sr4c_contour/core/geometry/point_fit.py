"""
A NURBS path fitted through a list of points by scipy: ``path.type: points``.

The fit is a cubic B-spline (a NURBS with unit weights) parametrised by chord length, made by
scipy's FITPACK (``scipy.interpolate.make_splprep``, ``make_interp_spline``):

- tolerance 0: interpolation through every point (``make_interp_spline``; periodic, C2 at the
  seam, for a closed list);
- tolerance > 0: a smoothing spline, the smoothest that stays within the tolerance of every
  point: FITPACK's smoothing factor s (the sum of squared residuals it may leave) is searched
  by bisection, in log scale below m tol^2 (m points), for the largest s whose largest residual
  |g(u_i) - p_i| is within the tolerance. Noise of a measurement is then not followed into the
  path (a path that follows noise has curvature the arm must follow).

Closed or open: a list is closed when its last point is within twice the median spacing of
its first (a measured contour that goes round once), unless told. A closed list's last point,
if it repeats the first (closer than half the median spacing), is dropped before the fit.

The fit error returned (:class:`FitReport`) is the distance of every point to the curve, from
its foot point (:func:`~sr4c_contour.core.geometry.projection.project_point`, warm-started at
the point's own parameter): its maximum and RMS, for the run's table.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.interpolate import make_interp_spline, make_splprep

from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.point_list import PointListError
from sr4c_contour.core.geometry.projection import project_point

DEGREE = 3
#: A list is closed when its end gap is at most this many median spacings.
CLOSED_GAP_SPACINGS = 2.0
_SEARCH_STEPS = 40
_SMALLEST_SMOOTHING = 1e-8


@dataclass(frozen=True)
class FitReport:
    """
    How well a fitted curve follows its points.

    :param points: number of points fitted (after dropping a repeated closing point).
    :param closed: whether the curve was fitted closed (periodic).
    :param tolerance_m: the tolerance asked for, m (0: interpolation).
    :param smoothing: FITPACK's smoothing factor s used, m^2 (0: interpolation).
    :param control_points: control points of the fitted curve.
    :param max_distance_m: largest distance of a point to the curve, m.
    :param rms_distance_m: RMS distance of the points to the curve, m.
    """

    points: int
    closed: bool
    tolerance_m: float
    smoothing: float
    control_points: int
    max_distance_m: float
    rms_distance_m: float


def _checked(points_m) -> np.ndarray:
    points = np.array(points_m, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise PointListError(f'points must be a finite (N, 3) array, got shape {points.shape}')
    if len(points) < DEGREE + 2:
        raise PointListError(f'a fit needs at least {DEGREE + 2} points, got {len(points)}')
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if not np.all(steps > 0.0):
        index = int(np.argmin(steps > 0.0))
        raise PointListError(f'points {index} and {index + 1} are the same point '
                             f'{points[index].tolist()}: remove the repetition')
    return points


def is_closed_list(points_m: np.ndarray) -> bool:
    """
    Tell whether a point list goes round: its end gap is at most 2 median spacings.

    :param points_m: (N, 3) points, m.
    :return: whether it is closed.
    """
    spacing = float(np.median(np.linalg.norm(np.diff(points_m, axis=0), axis=1)))
    return float(np.linalg.norm(points_m[-1] - points_m[0])) <= CLOSED_GAP_SPACINGS * spacing


def _spline(data: np.ndarray, closed: bool, smoothing: float):
    """Return (BSpline, parameters of the data) of the fit with one smoothing factor."""
    if smoothing == 0.0:
        _, u = make_splprep(data.T, s=0.0, k=DEGREE)
        return make_interp_spline(u, data, k=DEGREE,
                                  bc_type='periodic' if closed else None), u
    return make_splprep(data.T, s=smoothing, k=DEGREE, bc_type='periodic' if closed else None)


def _largest_residual(spline, u: np.ndarray, data: np.ndarray) -> float:
    values = np.asarray(spline(u))
    # make_splprep's spline returns (3, m), make_interp_spline's (m, 3)
    if values.shape != data.shape:
        values = values.T
    return float(np.max(np.linalg.norm(values - data, axis=1)))


def fit_points(points_m, tolerance_m: float = 0.0,
               closed: 'bool | None' = None) -> 'tuple[NurbsCurve, FitReport]':
    """
    Fit a cubic NURBS path through points, within a tolerance.

    :param points_m: (N, 3) points, m, in path order.
    :param tolerance_m: largest distance a point may keep from the curve, m; 0 interpolates.
    :param closed: fit a closed (periodic) curve; None: detected (:func:`is_closed_list`).
    :return: (the curve on u in [0, 1], the fit report).
    :raises PointListError: for too few points, a repeated point, a negative tolerance.
    """
    if isinstance(tolerance_m, bool) or not isinstance(tolerance_m, (int, float)) or not (
            math.isfinite(tolerance_m) and tolerance_m >= 0.0):
        raise PointListError(f'tolerance_m must be a finite number >= 0, got {tolerance_m!r}')
    points = _checked(points_m)
    if closed is None:
        closed = is_closed_list(points)
    if closed:
        spacing = float(np.median(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        if np.linalg.norm(points[-1] - points[0]) < 0.5 * spacing:
            points = points[:-1]
        data = np.vstack((points, points[:1]))
    else:
        data = points
    smoothing = 0.0
    spline, u = _spline(data, closed, 0.0)
    if tolerance_m > 0.0:
        ceiling = len(data) * tolerance_m ** 2
        candidate, parameters = _spline(data, closed, ceiling)
        if _largest_residual(candidate, parameters, data) <= tolerance_m:
            smoothing, spline, u = ceiling, candidate, parameters
        else:
            low, high = math.log(_SMALLEST_SMOOTHING), 0.0
            for _ in range(_SEARCH_STEPS):
                middle = 0.5 * (low + high)
                candidate, parameters = _spline(data, closed, ceiling * math.exp(middle))
                if _largest_residual(candidate, parameters, data) <= tolerance_m:
                    low = middle
                    smoothing, spline, u = ceiling * math.exp(middle), candidate, parameters
                else:
                    high = middle
    coefficients = np.asarray(spline.c)
    curve = NurbsCurve(DEGREE, spline.t, coefficients[:len(spline.t) - DEGREE - 1])
    distances = np.array([project_point(curve, p, float(ui), search_window=0.05).distance_m
                          for p, ui in zip(points, u[:len(points)])])
    report = FitReport(len(points), bool(closed), float(tolerance_m), float(smoothing),
                       curve.control_points.shape[0], float(distances.max()),
                       float(np.sqrt(np.mean(distances ** 2))))
    return curve, report
