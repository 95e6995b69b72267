"""
Geometry of sampled paths for the path figures: foot points, normal deviations, self-crossing.

Errors are micrometres on a path 200 mm wide, so the path figure
(:func:`sr4c_contour.analysis.plots.plot_paths`) draws deviations from the commanded path
magnified by a power of ten (:func:`auto_exaggeration`), split off with
:func:`path_normal_deviation`, and details around the self-crossing
(:func:`find_self_crossing`). Details are only as fine as the samples given: a chord of length
h on a curve of curvature k deviates from it by h^2 k / 8.
"""

import math
from typing import Optional

import numpy as np
from sr4c_contour.analysis.errors import PlotError

_CHUNK = 256


def check_samples(name: str, value, min_rows: int = 2) -> np.ndarray:
    """
    Validate an (M, 3) array of positions in m.

    :param name: argument name for the message.
    :param value: array-like.
    :param min_rows: minimum M.
    :return: float array.
    :raises PlotError: on a wrong shape or non-finite values.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < min_rows:
        raise PlotError(f'{name} must have shape (M, 3) with M >= {min_rows}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise PlotError(f'{name} must be finite')
    return array


def unit_tangents(samples: np.ndarray) -> np.ndarray:
    """
    Return unit tangents of a polyline by central differences (one-sided at the ends).

    Where a difference vanishes (repeated samples) the nearest valid tangent is used.

    :param samples: (M, d) points.
    :return: (M, d) unit vectors (zero only if every sample is the same point).
    """
    raw = np.gradient(samples, axis=0)
    norm = np.linalg.norm(raw, axis=1)
    valid = norm > 1e-15 * max(float(np.max(np.abs(samples))), 1.0)
    if not np.any(valid):
        return np.zeros_like(samples)
    index = np.arange(samples.shape[0])
    valid_index = index[valid]
    nearest = valid_index[np.clip(np.searchsorted(valid_index, index), 0, valid_index.size - 1)]
    return raw[nearest] / norm[nearest][:, None]


def _nearest_global(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """
    Return the index of the nearest path sample for every point (brute force, in chunks).

    :param points: (K, d).
    :param path: (M, d).
    :return: (K,) indices.
    """
    nearest = np.empty(points.shape[0], dtype=int)
    for start in range(0, points.shape[0], _CHUNK):
        block = points[start:start + _CHUNK]
        distance2 = np.sum((block[:, None, :] - path[None, :, :]) ** 2, axis=2)
        nearest[start:start + _CHUNK] = np.argmin(distance2, axis=1)
    return nearest


def _nearest_sequential(points: np.ndarray, path: np.ndarray, window: int) -> np.ndarray:
    """
    Return nearest path samples, continuing the branch from the previous point.

    The first point is searched globally; every next one only within ``window`` samples of the
    previous foot index (cyclically if the path is closed), so at a self-crossing the search
    stays on the branch being followed.

    :param points: (K, d), in order along the path.
    :param path: (M, d).
    :param window: half width of the search window in samples.
    :return: (K,) indices.
    """
    m = path.shape[0]
    closed = bool(np.linalg.norm(path[0] - path[-1]) <= 2.0 * max_step(path))
    offsets = np.arange(-window, window + 1)
    nearest = np.empty(points.shape[0], dtype=int)
    previous = int(_nearest_global(points[:1], path)[0])
    for k, point in enumerate(points):
        candidates = (previous + offsets) % m if closed else np.unique(
            np.clip(previous + offsets, 0, m - 1))
        distance2 = np.sum((path[candidates] - point) ** 2, axis=1)
        previous = int(candidates[int(np.argmin(distance2))])
        nearest[k] = previous
    return nearest


def path_normal_deviation(points_m, path_samples_m,
                          sequential: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """
    Split points into a foot point on a sampled path and the deviation normal to it.

    For each point the nearest sample is found, the offset is split along the sample's unit
    tangent, and ``foot = sample + tangential part``, ``deviation = offset - tangential part``.
    The normal part is exact up to the chord error h^2 k / 8 (sample spacing h, curvature k)
    plus h^2 / (8 R) from the nearest-sample offset, R the radius of curvature. With
    ``sequential`` (points in order along the path, e.g. a time series) the search continues
    the branch from the previous point within 1/8 of the samples, so the other branch of a
    self-crossing is never taken; otherwise each point is searched globally and near a crossing
    its nearest sample may lie on the other branch.

    :param points_m: (K, 3) points in m.
    :param path_samples_m: (M, 3) path samples in m, in path order, M >= 2.
    :param sequential: continue the branch from point to point.
    :return: (foot_m, deviation_m), both (K, 3).
    :raises PlotError: on wrongly shaped input.
    """
    points = check_samples('points_m', points_m, min_rows=1)
    path = check_samples('path_samples_m', path_samples_m)
    tangents = unit_tangents(path)
    if sequential:
        nearest = _nearest_sequential(points, path, max(2, path.shape[0] // 8))
    else:
        nearest = _nearest_global(points, path)
    offset = points - path[nearest]
    along = np.sum(offset * tangents[nearest], axis=1)[:, None] * tangents[nearest]
    return path[nearest] + along, offset - along


def auto_exaggeration(max_deviation_m: float, extent_m: float, fraction: float = 0.05) -> float:
    """
    Pick a power-of-ten factor that makes the largest deviation about ``fraction`` of the path.

    :param max_deviation_m: largest deviation to show.
    :param extent_m: size of the path (largest side of its bounding box).
    :param fraction: target size of the magnified deviation relative to the path.
    :return: 10**n >= 1, the largest such that max_deviation * factor <= fraction * extent.
    """
    if max_deviation_m <= 0.0 or extent_m <= 0.0:
        return 1.0
    return max(1.0, 10.0 ** math.floor(math.log10(fraction * extent_m / max_deviation_m)))


def _segment_intersection(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray,
                          q2: np.ndarray) -> Optional[np.ndarray]:
    """
    Intersect two 2-D segments.

    :param p1: start of the first segment.
    :param p2: end of the first segment.
    :param q1: start of the second segment.
    :param q2: end of the second segment.
    :return: the intersection point, or None if they do not cross (or are parallel).
    """
    r = p2 - p1
    s = q2 - q1
    denominator = r[0] * s[1] - r[1] * s[0]
    if abs(denominator) <= 1e-300:
        return None
    qp = q1 - p1
    a = (qp[0] * s[1] - qp[1] * s[0]) / denominator
    b = (qp[0] * r[1] - qp[1] * r[0]) / denominator
    if 0.0 <= a <= 1.0 and 0.0 <= b <= 1.0:
        return p1 + a * r
    return None


def find_self_crossing(samples_2d, min_index_gap_fraction: float = 0.125) -> Optional[np.ndarray]:
    """
    Find where a sampled planar curve crosses itself (the lemniscate's double point).

    A coarse search (at most ~800 samples) looks for the closest pair of samples that are at
    least ``min_index_gap_fraction`` of the samples apart (cyclically, so the two ends of a
    closed curve count as neighbours); the segments around that pair are then intersected at
    full resolution. Returns the first crossing found near the closest pair only.

    :param samples_2d: (M, 2) points of the curve, in order.
    :param min_index_gap_fraction: minimum index separation of the two branches.
    :return: the crossing point (2,), or None if the curve does not cross itself.
    :raises PlotError: on a wrong shape or fewer than 8 samples.
    """
    points = np.asarray(samples_2d, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 8:
        raise PlotError(f'samples_2d must have shape (M, 2) with M >= 8, got {points.shape}')
    m = points.shape[0]
    stride = max(1, m // 800)
    coarse_index = np.arange(0, m, stride)
    coarse = points[coarse_index]
    gap = np.abs(coarse_index[:, None] - coarse_index[None, :])
    gap = np.minimum(gap, m - 1 - gap)
    distance = np.linalg.norm(coarse[:, None, :] - coarse[None, :, :], axis=2)
    distance[gap < min_index_gap_fraction * m] = np.inf
    i, j = np.unravel_index(int(np.argmin(distance)), distance.shape)
    step = float(np.max(np.linalg.norm(np.diff(coarse, axis=0), axis=1)))
    if not np.isfinite(distance[i, j]) or distance[i, j] > 2.0 * step:
        return None
    span = 2 * stride + 1
    first = range(max(coarse_index[i] - span, 0), min(coarse_index[i] + span, m - 1))
    second = range(max(coarse_index[j] - span, 0), min(coarse_index[j] + span, m - 1))
    for a in first:
        for b in second:
            hit = _segment_intersection(points[a], points[a + 1], points[b], points[b + 1])
            if hit is not None:
                return hit
    return None


def max_step(points: np.ndarray) -> float:
    """
    Return the largest distance between consecutive points.

    :param points: (K, d).
    :return: the largest step.
    """
    return float(np.max(np.linalg.norm(np.diff(points, axis=0), axis=1)))
