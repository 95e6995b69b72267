"""
Lines, circular arcs and conic blends: the pieces a G-code path is made of.

Each primitive knows its exact geometry (length, point and tangent at an arc length, the
distance of a point to it, a sub-piece) and writes itself as rational quadratic Bezier pieces
(:class:`BezierPiece`: end weights 1, middle weight ``w``), which
:mod:`~sr4c_contour.core.geometry.nurbs_join` joins into one NURBS:

- a line A -> B is the degree-1 segment raised to degree 2: control points A, (A + B) / 2, B,
  all weights 1 (a uniform-speed parametrisation);
- a circular arc of sweep theta about a unit axis is split into ceil(theta / 90 deg) equal
  pieces; a piece of sweep phi has its ends on the circle, its middle control point where the
  end tangents meet (at r / cos(phi / 2) from the centre) and w = cos(phi / 2): the exact
  circle (Piegl & Tiller, The NURBS Book, section 7.5), as ``NurbsCurve.circle``;
- a conic blend is one such piece with any middle point and weight (a corner rounding,
  :mod:`~sr4c_contour.core.geometry.corner_blend`).

Lines and arcs are written by hand because they are the exact closed forms; scipy has no
rational curves.
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.errors import GeometryError

#: Largest sweep of one rational quadratic piece of an arc (a quarter circle).
MAX_PIECE_SWEEP_RAD = 0.5 * math.pi
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(24)


class PrimitiveError(GeometryError):
    """A line, arc or blend is degenerate (zero length, zero radius, bad axis or sweep)."""


@dataclass(frozen=True, eq=False)
class BezierPiece:
    """
    A rational quadratic Bezier piece: control points p0, p1, p2 (m), weights 1, w, 1.

    :param p0: start point (3,).
    :param p1: middle control point (3,).
    :param p2: end point (3,).
    :param w: middle weight, > 0 (1: a parabola, < 1: an ellipse, e.g. a circular arc).
    """

    p0: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    w: float

    def points(self, t: np.ndarray) -> np.ndarray:
        """
        Evaluate the piece at its own parameters t in [0, 1].

        :param t: (m,) parameters.
        :return: (m, 3) points, m.
        """
        t = np.asarray(t, dtype=float)[:, None]
        b0, b1, b2 = (1.0 - t) ** 2, 2.0 * self.w * t * (1.0 - t), t ** 2
        return (b0 * self.p0 + b1 * self.p1 + b2 * self.p2) / (b0 + b1 + b2)

    def derivatives(self, t: np.ndarray) -> 'tuple[np.ndarray, np.ndarray]':
        """
        Return d r / dt and d2 r / dt2 of the piece at its parameters t (quotient rule).

        :param t: (m,) parameters in [0, 1].
        :return: two (m, 3) arrays.
        """
        t = np.asarray(t, dtype=float)[:, None]
        b0, b1, b2 = (1.0 - t) ** 2, 2.0 * self.w * t * (1.0 - t), t ** 2
        d0, d1, d2 = -2.0 * (1.0 - t), 2.0 * self.w * (1.0 - 2.0 * t), 2.0 * t
        numerator = b0 * self.p0 + b1 * self.p1 + b2 * self.p2
        weight = b0 + b1 + b2
        d_numerator = d0 * self.p0 + d1 * self.p1 + d2 * self.p2
        d_weight = d0 + d1 + d2
        dd_numerator = 2.0 * (self.p0 - 2.0 * self.w * self.p1 + self.p2)
        dd_weight = 4.0 * (1.0 - self.w)
        first = (d_numerator * weight - numerator * d_weight) / weight ** 2
        second = (dd_numerator - 2.0 * d_weight * first - dd_weight * numerator / weight) / weight
        return first, second

    @property
    def length_m(self) -> float:
        """Return the arc length of the piece (24-point Gauss-Legendre quadrature), m."""
        t = 0.5 * (_GAUSS_NODES + 1.0)
        speed = np.linalg.norm(self.derivatives(t)[0], axis=1)
        return float(0.5 * speed @ _GAUSS_WEIGHTS)


def _point(value, name: str) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise PrimitiveError(f'{name} must be 3 finite coordinates, got {value!r}')
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Line:
    """
    A straight segment from ``start`` to ``end`` (m).

    :raises PrimitiveError: for a zero-length segment.
    """

    start: np.ndarray
    end: np.ndarray

    def __post_init__(self) -> None:
        """Check the end points."""
        object.__setattr__(self, 'start', _point(self.start, 'Line.start'))
        object.__setattr__(self, 'end', _point(self.end, 'Line.end'))
        if not self.length_m > 0.0:
            raise PrimitiveError(f'a line needs two distinct end points, got {self.start} twice')

    @property
    def length_m(self) -> float:
        """Return the length, m."""
        return float(np.linalg.norm(self.end - self.start))

    def point_at(self, s_m: float) -> np.ndarray:
        """Return the point at arc length s_m from the start (the end point exactly at s = L)."""
        if s_m >= self.length_m:
            return self.end
        return self.start + (s_m / self.length_m) * (self.end - self.start)

    def tangent_at(self, s_m: float) -> np.ndarray:
        """Return the unit tangent (the same everywhere)."""
        return (self.end - self.start) / self.length_m

    def distance_to(self, points_m: np.ndarray) -> np.ndarray:
        """
        Return the distances of points to the segment.

        :param points_m: (m, 3) points, m.
        :return: (m,) distances, m.
        """
        direction = self.end - self.start
        fraction = np.clip((points_m - self.start) @ direction / (direction @ direction), 0.0,
                           1.0)
        return np.linalg.norm(points_m - (self.start + fraction[:, None] * direction), axis=1)

    def trimmed(self, s0_m: float, s1_m: float) -> 'Line':
        """Return the sub-segment between arc lengths s0_m < s1_m."""
        return Line(self.point_at(s0_m) if s0_m > 0.0 else self.start, self.point_at(s1_m))

    def bezier_pieces(self) -> 'list[BezierPiece]':
        """Return the segment as one degree-raised piece."""
        return [BezierPiece(self.start, 0.5 * (self.start + self.end), self.end, 1.0)]


@dataclass(frozen=True, eq=False)
class Arc:
    """
    A circular arc: counter-clockwise about the unit ``axis`` by ``sweep_rad`` from ``start``.

    ``end`` is stored so that the arc ends exactly on the point it was programmed to (its
    distance from the centre equals the radius up to rounding); a full circle has
    ``end == start`` and sweep 2 pi.

    :param center: centre (3,), m.
    :param start: start point (3,), m.
    :param end: end point (3,), m.
    :param axis: unit axis (3,), orthogonal to start - center.
    :param sweep_rad: in (0, 2 pi].
    :raises PrimitiveError: for a zero radius, a sweep outside (0, 2 pi] or a bad axis.
    """

    center: np.ndarray
    start: np.ndarray
    end: np.ndarray
    axis: np.ndarray
    sweep_rad: float

    def __post_init__(self) -> None:
        """Check the arc."""
        for name in ('center', 'start', 'end', 'axis'):
            object.__setattr__(self, name, _point(getattr(self, name), f'Arc.{name}'))
        if not self.radius_m > 0.0:
            raise PrimitiveError(f'an arc needs a radius > 0, got start {self.start} at its '
                                 f'centre')
        if abs(float(np.linalg.norm(self.axis)) - 1.0) > 1e-12 or abs(
                float(self.axis @ (self.start - self.center))) > 1e-9 * self.radius_m:
            raise PrimitiveError(f'Arc.axis {self.axis} must be a unit vector orthogonal to '
                                 f'start - center')
        if not 0.0 < self.sweep_rad <= 2.0 * math.pi:
            raise PrimitiveError(f'Arc.sweep_rad must be in (0, 2 pi], got {self.sweep_rad!r}')

    @property
    def radius_m(self) -> float:
        """Return the radius, m."""
        return float(np.linalg.norm(self.start - self.center))

    @property
    def length_m(self) -> float:
        """Return the length r theta, m."""
        return self.radius_m * self.sweep_rad

    def _basis(self) -> 'tuple[np.ndarray, np.ndarray]':
        e1 = (self.start - self.center) / self.radius_m
        return e1, np.cross(self.axis, e1)

    def point_at(self, s_m: float) -> np.ndarray:
        """Return the point at arc length s_m (the stored end point exactly at s = L)."""
        if s_m >= self.length_m:
            return self.end
        if s_m <= 0.0:
            return self.start
        e1, e2 = self._basis()
        angle = s_m / self.radius_m
        return self.center + self.radius_m * (math.cos(angle) * e1 + math.sin(angle) * e2)

    def tangent_at(self, s_m: float) -> np.ndarray:
        """Return the unit tangent at arc length s_m (the direction of motion)."""
        e1, e2 = self._basis()
        angle = min(max(s_m, 0.0), self.length_m) / self.radius_m
        return -math.sin(angle) * e1 + math.cos(angle) * e2

    def distance_to(self, points_m: np.ndarray) -> np.ndarray:
        """
        Return the distances of points to the arc (to its nearer end beside its sweep).

        :param points_m: (m, 3) points, m.
        :return: (m,) distances, m.
        """
        e1, e2 = self._basis()
        relative = points_m - self.center
        x, y = relative @ e1, relative @ e2
        angle = np.arctan2(y, x) % (2.0 * math.pi)
        in_plane = np.hypot(x, y)
        along = relative @ self.axis
        on_circle = np.sqrt((in_plane - self.radius_m) ** 2 + along ** 2)
        to_ends = np.minimum(np.linalg.norm(points_m - self.start, axis=1),
                             np.linalg.norm(points_m - self.end, axis=1))
        return np.where(angle <= self.sweep_rad, on_circle, to_ends)

    def trimmed(self, s0_m: float, s1_m: float) -> 'Arc':
        """Return the sub-arc between arc lengths s0_m < s1_m."""
        start = self.point_at(s0_m) if s0_m > 0.0 else self.start
        return Arc(self.center, start, self.point_at(s1_m), self.axis,
                   (min(s1_m, self.length_m) - max(s0_m, 0.0)) / self.radius_m)

    def bezier_pieces(self) -> 'list[BezierPiece]':
        """Return the arc as ceil(sweep / 90 deg) exact rational quadratic pieces."""
        count = max(1, math.ceil(self.sweep_rad / MAX_PIECE_SWEEP_RAD - 1e-9))
        phi = self.sweep_rad / count
        e1, e2 = self._basis()
        r = self.radius_m
        ends = [self.start]
        for i in range(1, count):
            angle = i * phi
            ends.append(self.center + r * (math.cos(angle) * e1 + math.sin(angle) * e2))
        ends.append(self.end)
        pieces = []
        for i in range(count):
            middle = (i + 0.5) * phi
            direction = math.cos(middle) * e1 + math.sin(middle) * e2
            p1 = self.center + (r / math.cos(0.5 * phi)) * direction
            pieces.append(BezierPiece(ends[i], p1, ends[i + 1], math.cos(0.5 * phi)))
        return pieces


@dataclass(frozen=True, eq=False)
class Conic:
    """
    A conic blend: one rational quadratic piece from p0 to p2, tangent to p1 - p0 and p2 - p1.

    :param piece: the Bezier piece.
    """

    piece: BezierPiece

    @property
    def start(self) -> np.ndarray:
        """Return the start point."""
        return self.piece.p0

    @property
    def end(self) -> np.ndarray:
        """Return the end point."""
        return self.piece.p2

    @property
    def length_m(self) -> float:
        """Return the length, m."""
        return self.piece.length_m

    def tangent_at(self, s_m: float) -> np.ndarray:
        """Return the unit tangent at the start (s <= 0) or at the end."""
        direction = self.piece.p1 - self.piece.p0 if s_m <= 0.0 else self.piece.p2 - self.piece.p1
        return direction / np.linalg.norm(direction)

    def max_curvature_per_m(self, samples: int = 257) -> float:
        """Return the largest curvature |r' x r''| / |r'|^3 over samples of the piece, 1/m."""
        d1, d2 = self.piece.derivatives(np.linspace(0.0, 1.0, samples))
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        return float(np.max(cross / np.linalg.norm(d1, axis=1) ** 3))

    def bezier_pieces(self) -> 'list[BezierPiece]':
        """Return the blend's one piece."""
        return [self.piece]


Primitive = Line | Arc | Conic


def curvature_per_m(primitive: Primitive) -> float:
    """
    Return the largest curvature of a primitive: 0 for a line, 1 / r for an arc.

    :param primitive: the piece.
    :return: curvature, 1/m.
    """
    if isinstance(primitive, Line):
        return 0.0
    if isinstance(primitive, Arc):
        return 1.0 / primitive.radius_m
    return primitive.max_curvature_per_m()
