"""
How the local task frame is chosen from the path derivatives r', r'' and r'''.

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

import math
from typing import Optional

import numpy as np

from sr4c_contour.core.geometry.local_frame import (DegenerateTangentError, LocalFrame,
                                                    LocalFrameError, PlaneNormalError,
                                                    SOURCE_ARBITRARY, SOURCE_FRENET,
                                                    SOURCE_PLANE, SOURCE_PREVIOUS, Vec3)

DEFAULT_CURVATURE_FLOOR_PER_M = 1e-6
DEFAULT_ZERO_DERIVATIVE_TOL = 1e-12
DEFAULT_PARAMETER_SCALE_U = 1.0
DEFAULT_PLANE_TOLERANCE_RAD = 1e-4

# Below this sine of the angle between r' and r'' the direction of r' x r'' is dominated by
# rounding (its error is ~1e-16 |r'| |r''|), whatever the units of the parameter.
_MIN_SINE_R1_R2 = 1e-10
# A previous vector whose component orthogonal to the new tangent is shorter than this is
# (nearly) parallel to the tangent and cannot be re-orthogonalised reliably.
_MIN_ORTHOGONAL_PART = 1e-6


def xyz_floats(value, name: str) -> Vec3:
    """
    Return ``value`` as three finite Python floats.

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


def check_options(curvature_floor_per_m: float, zero_derivative_tol: float,
                  parameter_scale_u: float, plane_tolerance_rad: float) -> None:
    """Raise LocalFrameError unless every tolerance is finite and >= 0."""
    for name, value in (('curvature_floor_per_m', curvature_floor_per_m),
                        ('zero_derivative_tol', zero_derivative_tol),
                        ('parameter_scale_u', parameter_scale_u),
                        ('plane_tolerance_rad', plane_tolerance_rad)):
        if not (math.isfinite(value) and value >= 0.0):
            raise LocalFrameError(f'{name} must be finite and >= 0, got {value}')


def unit_plane_normal(plane_normal) -> Vec3:
    """Validate a plane normal and return it normalised, as floats."""
    pn = xyz_floats(plane_normal, 'plane_normal')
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
    v1 = xyz_floats(d1, "r' (d1)")
    v2 = xyz_floats(d2, "r'' (d2)")
    v3 = None if d3 is None else xyz_floats(d3, "r''' (d3)")
    check_options(curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                  plane_tolerance_rad)
    pn = None if plane_normal is None else unit_plane_normal(plane_normal)
    return frame_from_floats(v1, v2, v3, pn, previous, curvature_floor_per_m,
                             zero_derivative_tol, parameter_scale_u, plane_tolerance_rad)


def frame_from_floats(d1: Vec3, d2: Vec3, d3: Optional[Vec3], pn: Optional[Vec3],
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
    return LocalFrame.from_unit_floats(t, n, b, curvature, source, order)
