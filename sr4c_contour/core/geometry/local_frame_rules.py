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
                                                    readonly_vector, SOURCE_ARBITRARY,
                                                    SOURCE_FRENET, SOURCE_PLANE,
                                                    SOURCE_PREVIOUS, Vec3)
from sr4c_contour.core.jit import kernel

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


# The rules run as one compiled call per frame (:func:`frame_kernel`): a frame is a few dozen
# float operations, far less than the per-call overhead of numpy on 3-vectors or of Python
# arithmetic on tuples. Powers are math.pow(x, 3.0), the C pow of Python's x ** 3 (numba's own
# x ** 3 multiplies, which differs in the last bit).

FRAME_OK = 0
FRAME_DEGENERATE = 1
FRAME_OFF_PLANE = 2
FRAME_NOT_FINITE = 3
#: Binormal sources by the code :func:`frame_kernel` returns.
SOURCES = (SOURCE_FRENET, SOURCE_PLANE, SOURCE_PREVIOUS, SOURCE_ARBITRARY)


@kernel
def _unit(x, y, z, tol):
    """Return (ok, v / |v|): ok is False when |v| <= tol (then the vector is zero)."""
    norm = math.sqrt(x * x + y * y + z * z)
    if not norm > tol:
        return False, 0.0, 0.0, 0.0
    return True, x / norm, y / norm, z / norm


@kernel
def _orthogonal_unit(vx, vy, vz, tx, ty, tz):
    """Return (ok, unit part of v orthogonal to the unit t); ok False when it is negligible."""
    along = vx * tx + vy * ty + vz * tz
    return _unit(vx - along * tx, vy - along * ty, vz - along * tz,
                 _MIN_ORTHOGONAL_PART * math.sqrt(vx * vx + vy * vy + vz * vz))


@kernel
def frame_kernel(d, has_d3, pn, has_pn, previous, has_previous, curvature_floor_per_m,
                 zero_derivative_tol, parameter_scale_u, sin_plane_tolerance, out):
    """
    Apply the rules of the module docstring to the path derivatives at one point.

    :param d: (>= 2, 3) rows r', r'' and r''' (the third read only with ``has_d3``).
    :param has_d3: whether the third derivative is given.
    :param pn: (3,) unit plane normal (read only with ``has_pn``).
    :param has_pn: whether the path is planar (the plane rules).
    :param previous: (3, 3) rows b, n, t of the previous frame (read only with
        ``has_previous``).
    :param has_previous: whether there is a previous frame.
    :param curvature_floor_per_m: see :func:`local_frame`.
    :param zero_derivative_tol: see :func:`local_frame`.
    :param parameter_scale_u: see :func:`local_frame`.
    :param sin_plane_tolerance: sine of ``plane_tolerance_rad``.
    :param out: (3, 3) written: rows b, n, t (with FRAME_OFF_PLANE: row 2 is the tangent).
    :return: (status FRAME_*, signed curvature, source index into :data:`SOURCES`, tangent
        order, |pn . t|).
    """
    for i in range(3 if has_d3 else 2):
        for j in range(3):
            if not math.isfinite(d[i, j]):
                return FRAME_NOT_FINITE, 0.0, 0, 0, 0.0
    tol, scale = zero_derivative_tol, parameter_scale_u
    x1, y1, z1 = d[0, 0], d[0, 1], d[0, 2]
    x2, y2, z2 = d[1, 0], d[1, 1], d[1, 2]
    x3, y3, z3 = 0.0, 0.0, 0.0
    if has_d3:
        x3, y3, z3 = d[2, 0], d[2, 1], d[2, 2]
    n2 = math.sqrt(x2 * x2 + y2 * y2 + z2 * z2)
    n3 = math.sqrt(x3 * x3 + y3 * y3 + z3 * z3) if has_d3 else 0.0
    # Tangent: r', else r'' (turned to agree with the previous tangent), else r''', else the
    # previous tangent.
    order = 1
    ok, tx, ty, tz = _unit(x1, y1, z1, tol * (n2 * scale + n3 * scale * scale))
    if not ok:
        order = 2
        ok, tx, ty, tz = _unit(x2, y2, z2, tol * n3 * scale)
        if ok:
            if has_previous and (tx * previous[2, 0] + ty * previous[2, 1]
                                 + tz * previous[2, 2]) < 0.0:
                tx, ty, tz = -tx, -ty, -tz
        elif has_d3:
            order = 3
            ok, tx, ty, tz = _unit(x3, y3, z3, 0.0)
        if not ok:
            if not has_previous:
                return FRAME_DEGENERATE, 0.0, 0, 0, 0.0
            order = 0
            tx, ty, tz = previous[2, 0], previous[2, 1], previous[2, 2]
    speed = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    cx, cy, cz = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    cross_norm = math.sqrt(cx * cx + cy * cy + cz * cz)
    # r' x r'' carries rounding ~1e-16 |r'| |r''|: below the guard its direction and size are
    # noise (straight segments, the inflection, near rest points): no usable curvature there.
    curved = order == 1 and cross_norm > _MIN_SINE_R1_R2 * speed * n2

    out_of_plane = 0.0
    if has_pn:
        out_of_plane = abs(pn[0] * tx + pn[1] * ty + pn[2] * tz)
        if out_of_plane > sin_plane_tolerance:
            out[2, 0], out[2, 1], out[2, 2] = tx, ty, tz
            return FRAME_OFF_PLANE, 0.0, 0, order, out_of_plane
        ok, bx, by, bz = _orthogonal_unit(pn[0], pn[1], pn[2], tx, ty, tz)
        if not ok:
            # Only with a plane tolerance near 90 deg: the tangent runs along the normal.
            out[2, 0], out[2, 1], out[2, 2] = tx, ty, tz
            return FRAME_OFF_PLANE, 0.0, 0, order, out_of_plane
        source = 1
    else:
        ok, bx, by, bz = False, 0.0, 0.0, 0.0
        source = 0
        if curved and cross_norm / math.pow(speed, 3.0) >= curvature_floor_per_m:
            ok, bx, by, bz = True, cx / cross_norm, cy / cross_norm, cz / cross_norm
            if has_previous and (bx * previous[0, 0] + by * previous[0, 1]
                                 + bz * previous[0, 2]) < 0.0:
                bx, by, bz = -bx, -by, -bz
        if not ok and has_previous:
            source = 2
            ok, bx, by, bz = _orthogonal_unit(previous[0, 0], previous[0, 1], previous[0, 2],
                                              tx, ty, tz)
            if not ok:
                # The tangent turned onto the previous binormal (an out-of-plane corner): keep
                # the previous normal, which is then orthogonal to t, and complete the triad.
                ok, mx, my, mz = _orthogonal_unit(previous[1, 0], previous[1, 1],
                                                  previous[1, 2], tx, ty, tz)
                # (If that fails too, t is along neither and the arbitrary binormal follows.)
                bx, by, bz = ty * mz - tz * my, tz * mx - tx * mz, tx * my - ty * mx
        if not ok:
            # A binormal orthogonal to t from the world axis least aligned with t (the first
            # of equals).
            source = 3
            ax, ay, az = abs(tx), abs(ty), abs(tz)
            if ax <= ay and ax <= az:
                ok, bx, by, bz = _orthogonal_unit(1.0, 0.0, 0.0, tx, ty, tz)
            elif ay <= az:
                ok, bx, by, bz = _orthogonal_unit(0.0, 1.0, 0.0, tx, ty, tz)
            else:
                ok, bx, by, bz = _orthogonal_unit(0.0, 0.0, 1.0, tx, ty, tz)

    nx, ny, nz = by * tz - bz * ty, bz * tx - bx * tz, bx * ty - by * tx
    # b and t are unit and orthogonal to rounding; one more cross product restores |b| = 1 and
    # b = t x n to the last bit.
    n_norm = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / n_norm, ny / n_norm, nz / n_norm
    bx, by, bz = ty * nz - tz * ny, tz * nx - tx * nz, tx * ny - ty * nx
    curvature = ((cx * bx + cy * by + cz * bz) / math.pow(speed, 3.0)) if curved else 0.0
    out[0, 0], out[0, 1], out[0, 2] = bx, by, bz
    out[1, 0], out[1, 1], out[1, 2] = nx, ny, nz
    out[2, 0], out[2, 1], out[2, 2] = tx, ty, tz
    return FRAME_OK, curvature, source, order, out_of_plane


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
    pn_norm = math.sqrt(pn[0] * pn[0] + pn[1] * pn[1] + pn[2] * pn[2])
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
    pn = None if plane_normal is None else readonly_vector(unit_plane_normal(plane_normal))
    return frame_from_rows(np.array((v1, v2) if v3 is None else (v1, v2, v3)), pn, previous,
                           curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                           plane_tolerance_rad)


#: Stands for "no plane normal" in :func:`frame_kernel` (read-only, as a real normal is: one
#: compiled variant).
NO_VECTOR = np.zeros(3)
NO_VECTOR.setflags(write=False)
#: Stands for "no previous frame" (read-only, as a frame's matrix is).
NO_FRAME = np.zeros((3, 3))
NO_FRAME.setflags(write=False)


def kernel_rules(curvature_floor_per_m: float, zero_derivative_tol: float,
                 parameter_scale_u: float, plane_tolerance_rad: float) -> np.ndarray:
    """
    Return the options of :func:`local_frame` as the last scalars :func:`frame_kernel` takes.

    :param curvature_floor_per_m: see :func:`local_frame`.
    :param zero_derivative_tol: see :func:`local_frame`.
    :param parameter_scale_u: see :func:`local_frame`.
    :param plane_tolerance_rad: see :func:`local_frame`.
    :return: read-only (4,): the first three, then the sine of the plane tolerance.
    """
    rules = np.array([curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                      math.sin(plane_tolerance_rad)], dtype=float)
    rules.setflags(write=False)
    return rules


DERIVATIVE_NAMES = ("r' (d1)", "r'' (d2)", "r''' (d3)")


def frame_from_rows(d: np.ndarray, pn: Optional[np.ndarray], previous: Optional[LocalFrame],
                    curvature_floor_per_m: float, zero_derivative_tol: float,
                    parameter_scale_u: float, plane_tolerance_rad: float) -> LocalFrame:
    """
    Compute :func:`local_frame` from float rows, in one compiled call (:func:`frame_kernel`).

    :param d: (2, 3) or (3, 3) float array, rows r', r'' and r''' if given.
    :param pn: read-only (3,) unit plane normal (float array) or None.
    :param previous: previous frame or None.
    :param curvature_floor_per_m: see :func:`local_frame`.
    :param zero_derivative_tol: see :func:`local_frame`.
    :param parameter_scale_u: see :func:`local_frame`.
    :param plane_tolerance_rad: see :func:`local_frame`.
    :return: the frame.
    :raises LocalFrameError: if an entry of ``d`` is not finite (naming the derivative).
    :raises DegenerateTangentError: if all derivatives vanish and there is no previous frame.
    :raises PlaneNormalError: if the tangent leaves the plane.
    """
    out = np.empty((3, 3))
    has_d3 = d.shape[0] > 2
    status, curvature, source, order, out_of_plane = frame_kernel(
        d, has_d3, NO_VECTOR if pn is None else pn, pn is not None,
        NO_FRAME if previous is None else previous.matrix, previous is not None,
        curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
        math.sin(plane_tolerance_rad), out)
    if status == FRAME_OK:
        return LocalFrame.from_matrix(out, curvature, SOURCES[source], order)
    if status == FRAME_NOT_FINITE:
        for row, name in zip(d, DERIVATIVE_NAMES):
            xyz_floats(row, name)
    if status == FRAME_DEGENERATE:
        shown = [np.array(row) for row in d] + [None] * (3 - len(d))
        raise DegenerateTangentError(
            f"r' = {shown[0]}, r'' = {shown[1]} and r''' = {shown[2]} all vanish "
            f'(zero_derivative_tol = {zero_derivative_tol}, parameter_scale_u = '
            f'{parameter_scale_u}): the tangent is undefined and there is no previous frame '
            'to keep it from')
    raise PlaneNormalError(
        f'tangent {out[2]} leaves the plane with normal {pn} by '
        f'{np.degrees(np.arcsin(min(out_of_plane, 1.0))):.6g} deg, more than '
        f'plane_tolerance_rad = {plane_tolerance_rad}: the path is not in that plane')
