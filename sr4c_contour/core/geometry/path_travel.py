"""
Refuse a path that does not move the tool: zero length, or every point at its start.

A NURBS whose control points all coincide is a valid curve of length zero: the constant-feed
time law could not be built for it, the linear law ran until the controller found no tangent
at the first step (a traceback offline, a graph waiting into its time-out). Contour error is
not defined along such a path. :func:`check_tool_travel` samples the curve uniformly in its
parameter and refuses it, before anything runs, when no sample is at least
:data:`MIN_TRAVEL_M` from the start point: below that the tool would move less than the
encoders resolve at the tool (17-bit encoders behind 50:1 gears give 9.6e-7 rad at a joint,
about 0.5 um at half a metre of reach), so the run would measure nothing but noise.
"""

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.path_errors import PathError

MIN_TRAVEL_M = 1e-6
"""Least distance some point of a path must have from its start point (m)."""
TRAVEL_SAMPLES = 1025
"""Samples of the curve, uniform in its parameter (ends included)."""


class DegeneratePathError(PathError):
    """A path that does not move the tool: every point within MIN_TRAVEL_M of its start."""


def tool_travel_m(curve: ParametricCurve, samples: int = TRAVEL_SAMPLES) -> float:
    """
    Return the largest distance of a sampled point of a curve from its start point.

    :param curve: the path.
    :param samples: points sampled uniformly in u, ends included (>= 2).
    :return: the distance, m (0 for a curve whose points all coincide).
    """
    u = np.linspace(curve.u_start, curve.u_end, max(int(samples), 2))
    points = curve.derivatives(u, 0)[0]
    return float(np.max(np.linalg.norm(points - points[0], axis=1)))


def check_tool_travel(curve: ParametricCurve, min_travel_m: float = MIN_TRAVEL_M) -> float:
    """
    Refuse a path whose points all lie within min_travel_m of its start point.

    :param curve: the path.
    :param min_travel_m: the least travel accepted, m.
    :return: the travel (see :func:`tool_travel_m`), m.
    :raises DegeneratePathError: for a path that does not move the tool, or one whose points
        are not finite.
    """
    travel = tool_travel_m(curve)
    if not np.isfinite(travel):
        raise DegeneratePathError('the path has points that are not finite; expected a curve '
                                  'in metres')
    if travel < min_travel_m:
        start = (np.round(curve.derivatives(curve.u_start, 0)[0] * 1e3, 6) + 0.0).tolist()
        raise DegeneratePathError(
            f'the path does not move the tool: every point lies within {travel * 1e6:.3g} um '
            f'of its start {start} mm (expected at least {min_travel_m * 1e6:g} um; a NURBS '
            'whose control points coincide has length zero)')
    return travel
