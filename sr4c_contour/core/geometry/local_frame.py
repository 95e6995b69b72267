"""
The local task frame (t, n, b) at the desired point D of a path (paper Section 2.2).

Conventions used throughout the package:

- The tracking error is e = X - X_d, actual minus desired (the paper's Section 3; Section 2.1
  writes X_d - X). A positive eps_n therefore means the robot is on the +n side of the path.
- T is the 3x3 matrix whose rows are b, n, t (Eq. 21), and eps = T e = (eps_b, eps_n, eps_t).
  T is orthonormal, so e = T^T eps: the paper's Eq. 11 (T^-1 = T^T) holds for the 3-D frame,
  whereas T^T = T holds only for the symmetric planar matrix of Eq. 10. Because the rows are
  ordered (b, n, t), an odd permutation of the right-handed (t, n, b), det T = -1: T is an
  orthogonal change of components, not a rotation. Use the columns (t, n, b) where a proper
  rotation matrix (e.g. a quaternion) is wanted.
- (t, n, b) is right-handed: t x n = b, n = b x t, b = t x n.
- The contour error vector is the part of e orthogonal to t, eps_b b + eps_n n.

The paper's Frenet frame (Eqs. 16-18) is undefined where r' x r'' = 0 (straight segments,
inflection points such as the crossing of the lemniscate) and its normal and binormal flip sign
through an inflection. It is also undefined where r' = 0 (rest-to-rest quintic segments stop at
every via point). The rules implemented here keep the frame defined and continuous:

- Tangent: t = r'/|r'|. Where |r'| vanishes, the direction of the first non-vanishing higher
  derivative r'' or r''' (r''' is the direction of motion on both sides of a rest point, such as
  the via points of a rest-to-rest quintic; r'' is the direction of departure from rest, and is
  turned to agree with the previous tangent if there is one). If all vanish the previous tangent
  is kept; without a previous frame :class:`DegenerateTangentError` is raised.
  "Vanishes" is relative: evaluating r' or r'' at a rest point leaves rounding noise of order
  eps |r'''| l^2 or eps |r'''| l (l the parameter length of the polynomial piece), far above any
  fixed absolute threshold when the parameter is normalised (at u = 1 of the paper's
  rest-to-rest path |r''| ~ 4e-11 while |r'''| ~ 4e6). So r' counts as zero when
  |r'| <= tol (|r''| l + |r'''| l^2) and r'' when |r''| <= tol |r'''| l, with
  l = ``parameter_scale_u`` (default 1: the package's paths run on u in [0, 1]) and
  tol = ``zero_derivative_tol`` (default 1e-12: 270 times that noise even when l is the piece
  length, 1e5 times with l = 1 on that path).
- Planar paths (``plane_normal`` given): b is the plane normal with its fixed sign, made
  orthogonal to t, and n = b x t. This frame never flips and is defined at zero curvature.
- General paths: the Frenet binormal b = r' x r'' / |r' x r''| while the curvature is above a
  floor, with its sign turned to agree with the previous binormal (so through an inflection of a
  planar curve b stays put and n does not jump). Below the floor the previous binormal is kept,
  re-orthogonalised to t; with no previous frame, a deterministic binormal orthogonal to t is
  chosen (from the world axis least aligned with t).

The curvature stored in the frame is signed: kappa = (r' x r'') . b / |r'|^3, which is the
component of the curvature vector along n, so the centre of curvature is D + n / kappa for
either sign. Its magnitude is |r' x r''| / |r'|^3 whenever b is the (possibly flipped) Frenet
binormal or the plane normal of a planar path. It is 0 when the tangent came from a fallback,
and when r' x r'' is at rounding level (sine of the angle between r' and r'' below 1e-10): on
a straight segment close to a rest point, noise / |r'|^3 would otherwise be a sizeable fake
curvature.
"""

from dataclasses import dataclass, field
import math
from typing import Optional, Sequence

import numpy as np

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.curve import ParametricCurve

#: Binormal sources recorded in :attr:`LocalFrame.source`.
SOURCE_FRENET = 'frenet'
SOURCE_PLANE = 'plane'
SOURCE_PREVIOUS = 'previous'
SOURCE_ARBITRARY = 'arbitrary'

DEFAULT_CURVATURE_FLOOR_PER_M = 1e-6
DEFAULT_ZERO_DERIVATIVE_TOL = 1e-12
DEFAULT_PARAMETER_SCALE_U = 1.0
DEFAULT_PLANE_TOLERANCE_RAD = 1e-4
DEFAULT_PLANARITY_TOLERANCE_M = 1e-9

# Below this sine of the angle between r' and r'' the direction of r' x r'' is dominated by
# rounding (its error is ~1e-16 |r'| |r''|), whatever the units of the parameter.
_MIN_SINE_R1_R2 = 1e-10
# A previous vector whose component orthogonal to the new tangent is shorter than this is
# (nearly) parallel to the tangent and cannot be re-orthogonalised reliably.
_MIN_ORTHOGONAL_PART = 1e-6


Vec3 = tuple[float, float, float]


class LocalFrameError(GeometryError):
    """Bad input to the local-frame computation."""


class DegenerateTangentError(LocalFrameError):
    """r', r'' and r''' all vanish and there is no previous frame to take the tangent from."""


class PlaneNormalError(LocalFrameError):
    """The plane normal is zero, not finite, or not orthogonal to the path tangent."""


def _vector3(value, name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float 3-vector.

    :param value: array-like of shape (3,).
    :param name: name used in the error message.
    :return: a new float64 array of shape (3,).
    :raises LocalFrameError: if the shape is not (3,) or an entry is not finite.
    """
    vec = np.array(value, dtype=float)
    if vec.shape != (3,):
        raise LocalFrameError(f'{name} must have shape (3,), got shape {vec.shape}')
    if not np.all(np.isfinite(vec)):
        raise LocalFrameError(f'{name} must be finite, got {vec}')
    return vec


def _xyz(value, name: str) -> Vec3:
    """
    Return ``value`` as three finite Python floats (the checks of :func:`_vector3`).

    :param value: array-like of shape (3,).
    :param name: name used in the error message.
    :return: (x, y, z).
    :raises LocalFrameError: if the shape is not (3,) or an entry is not finite.
    """
    vec = np.asarray(value, dtype=float)
    if vec.shape != (3,):
        raise LocalFrameError(f'{name} must have shape (3,), got shape {vec.shape}')
    x, y, z = vec.tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise LocalFrameError(f'{name} must be finite, got {vec}')
    return x, y, z


def _readonly(vec: np.ndarray) -> np.ndarray:
    """Return a read-only float copy of ``vec``."""
    out = np.array(vec, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class LocalFrame:
    """
    Orthonormal right-handed local task frame at the desired point.

    :param tangent: unit tangent t (3,).
    :param normal: unit normal n = b x t (3,).
    :param binormal: unit binormal b (3,).
    :param curvature_per_m: signed curvature, component of the curvature vector along n
        (centre of curvature D + n / kappa); 0 when the tangent came from a fallback or
        r' x r'' is at rounding level.
    :param source: where b came from: 'frenet', 'plane', 'previous' or 'arbitrary'.
    :param tangent_order: derivative order the tangent came from (1 regular, 2 or 3 fallback,
        0 when the previous tangent was kept).
    """

    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    curvature_per_m: float
    source: str
    tangent_order: int = 1
    _matrix: np.ndarray = field(init=False, repr=False)
    # (t, n, b) as Python floats, for the next frame's continuity tests without numpy.
    _vectors: tuple = field(init=False, repr=False)

    def __post_init__(self):
        """Freeze the vectors and build T once."""
        object.__setattr__(self, 'tangent', _readonly(self.tangent))
        object.__setattr__(self, 'normal', _readonly(self.normal))
        object.__setattr__(self, 'binormal', _readonly(self.binormal))
        object.__setattr__(self, 'curvature_per_m', float(self.curvature_per_m))
        object.__setattr__(self, '_matrix',
                           _readonly(np.vstack((self.binormal, self.normal, self.tangent))))
        object.__setattr__(self, '_vectors', (tuple(self.tangent.tolist()),
                                              tuple(self.normal.tolist()),
                                              tuple(self.binormal.tolist())))

    @classmethod
    def _from_floats(cls, t: 'Vec3', n: 'Vec3', b: 'Vec3', curvature_per_m: float,
                     source: str, tangent_order: int) -> 'LocalFrame':
        """
        Build a frame from unit vectors given as floats, without the copies of ``__init__``.

        The three vectors are the read-only rows of the read-only T (one array, not four).

        :param t: unit tangent.
        :param n: unit normal.
        :param b: unit binormal.
        :param curvature_per_m: signed curvature (a float).
        :param source: binormal source.
        :param tangent_order: derivative order of the tangent.
        :return: the frame.
        """
        frame = object.__new__(cls)
        matrix = np.array((b, n, t))
        matrix.setflags(write=False)
        set_field = object.__setattr__
        set_field(frame, 'tangent', matrix[2])
        set_field(frame, 'normal', matrix[1])
        set_field(frame, 'binormal', matrix[0])
        set_field(frame, 'curvature_per_m', curvature_per_m)
        set_field(frame, 'source', source)
        set_field(frame, 'tangent_order', tangent_order)
        set_field(frame, '_matrix', matrix)
        set_field(frame, '_vectors', (t, n, b))
        return frame

    @property
    def matrix(self) -> np.ndarray:
        """
        Return T (Eq. 21), rows b, n, t; world to local.

        :return: read-only array (3, 3).
        """
        return self._matrix

    def to_local(self, e) -> np.ndarray:
        """
        Transform world vectors into the frame: eps = T e = (eps_b, eps_n, eps_t).

        :param e: vector(s) of shape (..., 3), world frame.
        :return: array (..., 3) of components along b, n, t.
        """
        return np.asarray(e, dtype=float) @ self._matrix.T

    def to_world(self, eps) -> np.ndarray:
        """
        Transform local components back into the world frame: e = T^T eps.

        :param eps: components (..., 3) along b, n, t.
        :return: array (..., 3), world frame.
        """
        return np.asarray(eps, dtype=float) @ self._matrix


# The frame is computed on Python floats: numpy's per-call overhead on a 3-vector (and
# np.cross's) is far more than the arithmetic (bench/README.md).


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit_or_none(vec: Vec3, tol: float) -> Optional[Vec3]:
    """Return vec / |vec|, or None when |vec| <= tol."""
    norm = _norm(vec)
    if not norm > tol:
        return None
    return vec[0] / norm, vec[1] / norm, vec[2] / norm


def _tangent(d1: Vec3, d2: Vec3, d3: Optional[Vec3], n2: float,
             previous: Optional[LocalFrame], tol: float, scale: float):
    """
    Choose the unit tangent and the derivative order it came from.

    :param n2: |d2|.
    :return: (tangent, order); order 0 means the previous tangent was kept.
    :raises DegenerateTangentError: if every derivative vanishes and there is no previous frame.
    """
    n3 = 0.0 if d3 is None else _norm(d3)
    t = _unit_or_none(d1, tol * (n2 * scale + n3 * scale * scale))
    if t is not None:
        return t, 1
    t = _unit_or_none(d2, tol * n3 * scale)
    if t is not None:
        # Near a rest point r' ~ r'' (u - u0): r'' is the direction of departure but points
        # backwards when arriving at rest; the previous tangent, if any, disambiguates.
        if previous is not None and _dot(t, previous._vectors[0]) < 0.0:
            t = (-t[0], -t[1], -t[2])
        return t, 2
    if d3 is not None:
        t = _unit_or_none(d3, 0.0)
        if t is not None:
            # r ~ r''' (u - u0)^3 / 6 is monotone: r''' is the direction of motion on both sides.
            return t, 3
    if previous is not None:
        return previous._vectors[0], 0
    shown = [None if d is None else np.array(d) for d in (d1, d2, d3)]
    raise DegenerateTangentError(
        f"r' = {shown[0]}, r'' = {shown[1]} and r''' = {shown[2]} all vanish "
        f'(zero_derivative_tol = {tol}, parameter_scale_u = {scale}): the tangent is undefined '
        'and there is no previous frame to keep it from')


def _orthogonal_unit(vec: Vec3, t: Vec3) -> Optional[Vec3]:
    """Return the unit part of ``vec`` orthogonal to the unit ``t``, or None if negligible."""
    along = _dot(vec, t)
    return _unit_or_none((vec[0] - along * t[0], vec[1] - along * t[1], vec[2] - along * t[2]),
                         _MIN_ORTHOGONAL_PART * _norm(vec))


def _arbitrary_binormal(t: Vec3) -> Vec3:
    """Pick a binormal orthogonal to t deterministically (from the axis least aligned with t)."""
    axis = [0.0, 0.0, 0.0]
    axis[min(range(3), key=lambda i: abs(t[i]))] = 1.0
    return _orthogonal_unit(tuple(axis), t)


def _check_options(curvature_floor_per_m: float, zero_derivative_tol: float,
                   parameter_scale_u: float, plane_tolerance_rad: float) -> None:
    """Raise LocalFrameError unless every tolerance is finite and >= 0."""
    for name, value in (('curvature_floor_per_m', curvature_floor_per_m),
                        ('zero_derivative_tol', zero_derivative_tol),
                        ('parameter_scale_u', parameter_scale_u),
                        ('plane_tolerance_rad', plane_tolerance_rad)):
        if not (math.isfinite(value) and value >= 0.0):
            raise LocalFrameError(f'{name} must be finite and >= 0, got {value}')


def _unit_plane_normal(plane_normal) -> Vec3:
    """Validate a plane normal and return it normalised, as floats."""
    pn = _xyz(plane_normal, 'plane_normal')
    pn_norm = _norm(pn)
    if not pn_norm > 0.0:
        raise PlaneNormalError(f'plane_normal must be non-zero, got {plane_normal}')
    return pn[0] / pn_norm, pn[1] / pn_norm, pn[2] / pn_norm


def local_frame(d1, d2, d3=None, *, plane_normal=None, previous: Optional[LocalFrame] = None,
                curvature_floor_per_m: float = DEFAULT_CURVATURE_FLOOR_PER_M,
                zero_derivative_tol: float = DEFAULT_ZERO_DERIVATIVE_TOL,
                parameter_scale_u: float = DEFAULT_PARAMETER_SCALE_U,
                plane_tolerance_rad: float = DEFAULT_PLANE_TOLERANCE_RAD) -> LocalFrame:
    """
    Build the local task frame from the parametric derivatives at the desired point D.

    See the module docstring for the rules (tangent fallback, plane normal, Frenet with sign
    continuity, binormal kept below the curvature floor).

    :param d1: r'(u) (3,), metres per unit parameter.
    :param d2: r''(u) (3,).
    :param d3: r'''(u) (3,) or None; only used when r' and r'' vanish.
    :param plane_normal: unit normal of the path plane for planar paths (used as b, sign kept),
        or None for the Frenet rules.
    :param previous: the frame at the previous sample, for continuity; None at the start.
    :param curvature_floor_per_m: below this curvature (1/m) the Frenet binormal is not used.
    :param zero_derivative_tol: relative tolerance (dimensionless) below which r' or r''
        counts as zero compared with the higher derivatives (see the module docstring).
    :param parameter_scale_u: characteristic parameter length l (units of u) used to compare
        derivatives of different orders, e.g. the parameter length of one polynomial piece.
    :param plane_tolerance_rad: largest angle between the tangent and the plane accepted.
    :return: the frame.
    :raises LocalFrameError: on malformed input (shape, non-finite values, negative tolerances).
    :raises DegenerateTangentError: if all derivatives vanish and there is no previous frame.
    :raises PlaneNormalError: if the plane normal is zero or not orthogonal to the tangent.
    """
    v1 = _xyz(d1, "r' (d1)")
    v2 = _xyz(d2, "r'' (d2)")
    v3 = None if d3 is None else _xyz(d3, "r''' (d3)")
    _check_options(curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                   plane_tolerance_rad)
    pn = None if plane_normal is None else _unit_plane_normal(plane_normal)
    return _frame_from_floats(v1, v2, v3, pn, previous, curvature_floor_per_m,
                              zero_derivative_tol, parameter_scale_u, plane_tolerance_rad)


def _frame_from_floats(d1: Vec3, d2: Vec3, d3: Optional[Vec3], pn: Optional[Vec3],
                       previous: Optional[LocalFrame], curvature_floor_per_m: float,
                       zero_derivative_tol: float, parameter_scale_u: float,
                       plane_tolerance_rad: float) -> LocalFrame:
    """
    Compute :func:`local_frame` from validated floats.

    :param d1: r'.
    :param d2: r''.
    :param d3: r''' or None.
    :param pn: unit plane normal or None.
    :param previous: previous frame or None.
    :param curvature_floor_per_m: see :func:`local_frame`.
    :param zero_derivative_tol: see :func:`local_frame`.
    :param parameter_scale_u: see :func:`local_frame`.
    :param plane_tolerance_rad: see :func:`local_frame`.
    :return: the frame.
    :raises DegenerateTangentError: if all derivatives vanish and there is no previous frame.
    :raises PlaneNormalError: if the tangent leaves the plane.
    """
    n2 = _norm(d2)
    t, order = _tangent(d1, d2, d3, n2, previous, zero_derivative_tol, parameter_scale_u)
    speed = _norm(d1)
    cross = _cross(d1, d2)
    cross_norm = _norm(cross)
    # r' x r'' carries rounding ~1e-16 |r'| |r''|: below the guard its direction and size are
    # noise (straight segments, the inflection, near rest points): no usable curvature there.
    curved = order == 1 and cross_norm > _MIN_SINE_R1_R2 * speed * n2

    if pn is not None:
        out_of_plane = abs(_dot(pn, t))
        if out_of_plane > math.sin(plane_tolerance_rad):
            raise PlaneNormalError(
                f'tangent {np.array(t)} leaves the plane with normal {np.array(pn)} by '
                f'{np.degrees(np.arcsin(min(out_of_plane, 1.0))):.6g} deg, more than '
                f'plane_tolerance_rad = {plane_tolerance_rad}: the path is not in that plane')
        b = _orthogonal_unit(pn, t)
        source = SOURCE_PLANE
    else:
        b = None
        if curved and cross_norm / speed ** 3 >= curvature_floor_per_m:
            b = (cross[0] / cross_norm, cross[1] / cross_norm, cross[2] / cross_norm)
            source = SOURCE_FRENET
            if previous is not None and _dot(b, previous._vectors[2]) < 0.0:
                b = (-b[0], -b[1], -b[2])
        if b is None and previous is not None:
            b = _orthogonal_unit(previous._vectors[2], t)
            source = SOURCE_PREVIOUS
            if b is None:
                # The tangent turned onto the previous binormal (an out-of-plane corner): keep
                # the previous normal, which is then orthogonal to t, and complete the triad.
                b = _cross(t, _orthogonal_unit(previous._vectors[1], t))
        if b is None:
            b = _arbitrary_binormal(t)
            source = SOURCE_ARBITRARY

    n = _cross(b, t)
    # b and t are unit and orthogonal to rounding; one more cross product restores |b| = 1 and
    # b = t x n to the last bit.
    n_norm = _norm(n)
    n = (n[0] / n_norm, n[1] / n_norm, n[2] / n_norm)
    b = _cross(t, n)
    curvature = _dot(cross, b) / speed ** 3 if curved else 0.0
    return LocalFrame._from_floats(t, n, b, curvature, source, order)


class LocalFrameTracker:
    """
    Stateful local frame along a path: remembers the previous frame for continuity.

    :param plane_normal: plane normal for planar paths (see :func:`plane_normal_of`), or None.
    :param curvature_floor_per_m: see :func:`local_frame`.
    :param zero_derivative_tol: see :func:`local_frame`.
    :param parameter_scale_u: see :func:`local_frame`.
    :param plane_tolerance_rad: see :func:`local_frame`.
    """

    def __init__(self, plane_normal=None, *,
                 curvature_floor_per_m: float = DEFAULT_CURVATURE_FLOOR_PER_M,
                 zero_derivative_tol: float = DEFAULT_ZERO_DERIVATIVE_TOL,
                 parameter_scale_u: float = DEFAULT_PARAMETER_SCALE_U,
                 plane_tolerance_rad: float = DEFAULT_PLANE_TOLERANCE_RAD):
        """Store the options; the first update starts without a previous frame."""
        if plane_normal is not None:
            pn = _vector3(plane_normal, 'plane_normal')
            norm = float(np.linalg.norm(pn))
            if not norm > 0.0:
                raise PlaneNormalError(f'plane_normal must be non-zero, got {plane_normal}')
            plane_normal = _readonly(pn / norm)
        self._plane_normal = plane_normal
        # What local_frame would make of the stored normal on every call, computed once.
        self._plane_floats = None if plane_normal is None else _unit_plane_normal(plane_normal)
        self._options = (curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                         plane_tolerance_rad)
        # Checked at the first update (as local_frame would), then known to be valid.
        self._options_checked = False
        self._frame: Optional[LocalFrame] = None

    @property
    def plane_normal(self) -> Optional[np.ndarray]:
        """Return the unit plane normal in use, or None for the Frenet rules."""
        return self._plane_normal

    @property
    def frame(self) -> Optional[LocalFrame]:
        """Return the most recent frame, or None before the first update."""
        return self._frame

    def reset(self) -> None:
        """Forget the previous frame (e.g. when a new path starts)."""
        self._frame = None

    def update(self, d1, d2, d3=None) -> LocalFrame:
        """
        Compute the frame at the next sample, continuous with the previous one.

        :param d1: r'(u) (3,).
        :param d2: r''(u) (3,).
        :param d3: r'''(u) (3,) or None.
        :return: the new frame (also kept as :attr:`frame`).
        :raises LocalFrameError: see :func:`local_frame`.
        """
        v1 = _xyz(d1, "r' (d1)")
        v2 = _xyz(d2, "r'' (d2)")
        v3 = None if d3 is None else _xyz(d3, "r''' (d3)")
        if not self._options_checked:
            _check_options(*self._options)
            self._options_checked = True
        self._frame = _frame_from_floats(v1, v2, v3, self._plane_floats, self._frame,
                                         *self._options)
        return self._frame

    def update_from_curve(self, curve: ParametricCurve, u: float) -> LocalFrame:
        """
        Evaluate r', r'', r''' of ``curve`` at ``u`` and update.

        :param curve: any :class:`ParametricCurve`.
        :param u: parameter of the desired point.
        :return: the new frame.
        :raises LocalFrameError: see :func:`local_frame`.
        """
        derivs = np.asarray(curve.derivatives(float(u), 3))
        return self.update(derivs[1], derivs[2], derivs[3])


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
    return _readonly(normal / np.linalg.norm(normal))
