"""The plane a path lies in, from its points (for the planar rule of the local frame)."""

from typing import Optional, Sequence

import numpy as np

from sr4c_contour.core.geometry.local_frame import LocalFrameError, readonly_vector

DEFAULT_PLANARITY_TOLERANCE_M = 1e-9


def plane_normal_of(points: 'Sequence | np.ndarray',
                    tolerance_m: float = DEFAULT_PLANARITY_TOLERANCE_M) -> Optional[np.ndarray]:
    """
    Return the unit normal of the plane the points lie in, or None if they are not planar.

    The plane is the least-squares plane through the centroid (SVD). The points count as planar
    when every point is within ``tolerance_m`` of it. None is also returned when the plane is
    not unique (fewer than 3 points, or all points on one line within the tolerance). The sign
    is deterministic: the component of largest magnitude is positive.

    :param points: array-like (N, 3), metres (e.g. the control points of a NURBS, which lies in
        the plane of its control points).
    :param tolerance_m: largest accepted distance of a point from the plane, metres.
    :return: unit normal (3,), or None.
    :raises LocalFrameError: if points is not (N, 3) and finite or the tolerance is negative.
    """
    pts = np.array(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise LocalFrameError(f'points must have shape (N, 3), got shape {pts.shape}')
    if not np.all(np.isfinite(pts)):
        raise LocalFrameError('points must be finite')
    if not (np.isfinite(tolerance_m) and tolerance_m >= 0.0):
        raise LocalFrameError(f'tolerance_m must be finite and >= 0, got {tolerance_m}')
    if pts.shape[0] < 3:
        return None
    centred = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    normal = vt[2]
    if np.max(np.abs(centred @ normal)) > tolerance_m:
        return None
    # Collinear points: the spread along the second principal direction is also within the
    # tolerance, so any plane through the line would do.
    if np.max(np.abs(centred @ vt[1])) <= tolerance_m:
        return None
    k = int(np.argmax(np.abs(normal)))
    if normal[k] < 0.0:
        normal = -normal
    return readonly_vector(normal / np.linalg.norm(normal))
