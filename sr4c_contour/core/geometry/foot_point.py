"""
What a foot-point projection returns (the point, how it was found) and the error it raises.

The search itself is :mod:`sr4c_contour.core.geometry.projection`; following a moving point
along one branch is :mod:`sr4c_contour.core.geometry.foot_point_tracker`.
"""

from dataclasses import dataclass
import enum

import numpy as np

from sr4c_contour.core.errors import GeometryError


class ProjectionError(GeometryError):
    """Invalid input to a foot-point projection (point, guess, window, tolerances)."""


class FootPointOutcome(enum.StrEnum):
    """How a foot point was found (a ``str``: members compare equal to their values)."""

    #: interior stationary point found by safeguarded Newton
    NEWTON = 'newton'
    #: Newton did not converge: dense sampling + Brent refinement
    FALLBACK = 'fallback'
    #: the closest point is an end of an open curve
    END_POINT = 'end_point'
    #: the minimum over the search window sits on its edge, not at a curve end: the true foot
    #: point probably lies outside the window
    WINDOW_EDGE = 'window_edge'
    #: FootPointTracker only: the windowed result was too far, a global search replaced it
    RESEED = 'reseed'


@dataclass(frozen=True)
class FootPoint:
    """Result of a foot-point projection; ``converged_by`` says how (:class:`FootPointOutcome`)."""

    u: float
    point_m: np.ndarray
    distance_m: float
    iterations: int
    converged_by: FootPointOutcome
