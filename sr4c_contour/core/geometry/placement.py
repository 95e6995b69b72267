"""
A path defined in its own frame, placed in the robot's base frame by a rigid transform.

Every path has a frame of its own: a G-code program its program coordinates (the G17 plane is
the frame's xy plane, program +Z the frame's z), a point list the frame it was measured in, the
lemniscate the plane it is drawn in (:func:`~sr4c_contour.core.geometry.lemniscate.
lemniscate_plane_nurbs`). A :class:`Placement` puts that frame into the base frame:

- ``normal``: the frame's z axis in the base frame, the path plane's normal. It follows the
  machining convention of G-code: program +Z points out of the workpiece, towards the tool, so
  with zero tilt the tool axis (z of the tcp frame, the approach direction) is ``-normal``;
- ``x_axis``: the frame's x axis in the base frame (orthogonal to ``normal``); the frame's y
  axis is ``normal x x_axis``;
- ``center_m``: where the path's anchor lands in the base frame (the anchor is a point of the
  path's own frame: its centre, or its origin; see :func:`place_nurbs`).

The tool's orientation is given relative to the path frame (:func:`tool_rotation`): at zero
angles the tool axis is ``-normal`` and the tcp frame's x axis is the path frame's +y; the
pitch tilts the tool axis towards the path frame's +y about its x axis. The SR4C's defaults
(:func:`sr4c_placement`: normal -x, x axis -y, the lemniscate's centre at x = 420 mm,
z = 715 mm) give today's lemniscate and today's tool orientation
(:func:`~sr4c_contour.core.robot.tool_orientation.tool_orientation`) bit for bit: both
rotations are signed permutations, whose products are exact.

A NURBS curve is placed exactly by placing its control points (a rigid transform is affine,
and a rational B-spline is affinely invariant): :func:`place_nurbs` is the one place that does
it.
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.nurbs import NurbsCurve

#: Largest |cos| of the angle between ``normal`` and ``x_axis`` accepted as orthogonal.
ORTHOGONALITY_TOLERANCE = 1e-9

#: Tool orientation in the path frame at zero pitch, yaw and spin (columns: the tcp frame's
#: x, y, z axes): tool axis -z (into the workpiece), tcp x along the path frame's +y.
TOOL_IN_PATH_FRAME = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
TOOL_IN_PATH_FRAME.setflags(write=False)

#: The SR4C's path plane (the paper's plane x = const): program +Z towards the robot (-x),
#: program +X along -y (to the right as seen from the tool), so program +Y is +z (up).
SR4C_NORMAL = (-1.0, 0.0, 0.0)
SR4C_X_AXIS = (0.0, -1.0, 0.0)
#: The lemniscate's crossing on the SR4C: x = 420 mm, y = 0, z = 715 mm.
SR4C_CENTER_M = (0.420, 0.0, 0.715)


class PlacementError(GeometryError):
    """A placement (centre, plane normal, in-plane axis) or tool orientation is invalid."""


def _vector(name: str, value) -> 'tuple[float, float, float]':
    """
    Return three finite floats, or raise naming the value.

    :param name: name of the argument, for the message.
    :param value: array-like of 3 numbers.
    :return: (x, y, z).
    :raises PlacementError: for another shape or a NaN/inf entry.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlacementError(f'{name} must be 3 numbers, got {value!r:.80}') from error
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise PlacementError(f'{name} must be 3 finite numbers, got {value!r:.80}')
    x, y, z = array.tolist()
    return x, y, z


def _unit(name: str, value: 'tuple[float, float, float]') -> np.ndarray:
    """Return value / |value| (a unit vector of 0s and 1s stays exact), or raise for zero."""
    vector = np.array(value)
    length = float(np.linalg.norm(vector))
    if not length > 0.0:
        raise PlacementError(f'{name} must be non-zero, got {list(value)}')
    return vector / length


@dataclass(frozen=True)
class Placement:
    """
    A rigid transform from a path's own frame to the base frame.

    :param center_m: where the path's anchor lands, 3 coordinates in the base frame, m.
    :param normal: the path frame's z axis in the base frame (any non-zero length).
    :param x_axis: the path frame's x axis in the base frame (any non-zero length,
        orthogonal to ``normal`` within 1e-9 in the cosine).
    :raises PlacementError: for non-finite or wrongly shaped vectors, a zero axis, or axes
        that are not orthogonal.
    """

    center_m: 'tuple[float, float, float]' = SR4C_CENTER_M
    normal: 'tuple[float, float, float]' = SR4C_NORMAL
    x_axis: 'tuple[float, float, float]' = SR4C_X_AXIS

    def __post_init__(self) -> None:
        """Check the vectors and store them as float tuples."""
        for name in ('center_m', 'normal', 'x_axis'):
            object.__setattr__(self, name, _vector(f'Placement.{name}', getattr(self, name)))
        n = _unit('Placement.normal', self.normal)
        x = _unit('Placement.x_axis', self.x_axis)
        cosine = float(n @ x)
        if abs(cosine) > ORTHOGONALITY_TOLERANCE:
            angle_deg = math.degrees(math.acos(max(-1.0, min(1.0, cosine))))
            raise PlacementError(
                f'Placement.x_axis {list(self.x_axis)} must be orthogonal to the normal '
                f'{list(self.normal)}: they are {angle_deg:.6g} deg apart')

    @property
    def rotation(self) -> np.ndarray:
        """Return base_R_path: columns the path frame's x, y, z axes in the base frame."""
        n = _unit('Placement.normal', self.normal)
        x = _unit('Placement.x_axis', self.x_axis)
        return np.column_stack((x, np.cross(n, x), n))


def sr4c_placement(center_m=SR4C_CENTER_M) -> Placement:
    """
    Return the SR4C's placement of a path plane: the paper's plane x = const.

    :param center_m: where the anchor lands (default the lemniscate's crossing, m).
    :return: the placement with normal -x and x axis -y.
    """
    return Placement(center_m, SR4C_NORMAL, SR4C_X_AXIS)


def _anchor(anchor_m) -> np.ndarray:
    return np.array(_vector('anchor_m', anchor_m))


def place_points(points_m, placement: Placement, anchor_m=(0.0, 0.0, 0.0)) -> np.ndarray:
    """
    Map points of a path's own frame to the base frame: R (p - anchor) + center.

    :param points_m: (N, 3) points in the path frame, m.
    :param placement: the placement.
    :param anchor_m: the point of the path frame that lands on ``placement.center_m``.
    :return: (N, 3) points in the base frame, m.
    :raises PlacementError: for points that are not (N, 3) and finite.
    """
    points = np.asarray(points_m, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise PlacementError(f'points_m must be a finite (N, 3) array, got shape {points.shape}')
    return (points - _anchor(anchor_m)) @ placement.rotation.T + np.array(placement.center_m)


def place_nurbs(curve: NurbsCurve, placement: Placement,
                anchor_m=(0.0, 0.0, 0.0)) -> NurbsCurve:
    """
    Place a NURBS curve: the same degree, knots and weights, its control points placed.

    Exact: a rational B-spline is invariant under affine maps of its control points, so every
    point of the placed curve is the placed point of the curve (up to rounding).

    :param curve: the curve in its own frame.
    :param placement: the placement.
    :param anchor_m: the point of the curve's frame that lands on ``placement.center_m``
        (default its origin; :func:`bounding_box_center` for its centre).
    :return: the placed curve.
    """
    return NurbsCurve(curve.degree, curve.knots,
                      place_points(curve.control_points, placement, anchor_m), curve.weights)


def bounding_box_center(curve, samples: int = 4096) -> np.ndarray:
    """
    Return the centre of a curve's axis-aligned bounding box, from samples of the curve.

    The samples are equally spaced in u plus the curve's knots, so that corners and the ends
    of arcs are included; the box is exact to the sampling where an arc's extreme point falls
    between samples (its sagitta at 4096 samples is below 1e-7 of the radius per sweep).

    :param curve: a NurbsCurve (or any curve with u_start, u_end, derivatives).
    :param samples: number of equally spaced samples.
    :return: (3,) the centre of the box in the curve's frame, m.
    """
    u = np.linspace(curve.u_start, curve.u_end, samples)
    knots = getattr(curve, 'knots', None)
    if knots is not None:
        u = np.concatenate((u, np.clip(knots, curve.u_start, curve.u_end)))
    points = curve.derivatives(u, 0)[0]
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def _rotation_about(axis: int, angle_rad: float) -> np.ndarray:
    """Return the rotation about the frame's x (0) or z (2) axis by angle_rad."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tool_rotation(placement: Placement, pitch_rad: float, yaw_rad: float = 0.0,
                  spin_rad: float = 0.0) -> np.ndarray:
    """
    Return the fixed tool orientation base_R_tcp for a placed path.

    ``R_path Rz(yaw) Rx(pitch) T0 Rz(spin)`` with T0 = :data:`TOOL_IN_PATH_FRAME`: the tool
    axis ``-normal`` tilted by ``pitch`` towards the path frame's +y, the tilt direction turned
    by ``yaw`` about the normal, the tool turned by ``spin`` about its own axis. A zero yaw or
    spin multiplies nothing, so the defaults are the SR4C's orientation bit for bit.

    :param placement: the path's placement.
    :param pitch_rad: tilt of the tool axis from -normal, rad (the SR4C default 45 deg).
    :param yaw_rad: direction of the tilt, turned about the normal from the path's +y, rad.
    :param spin_rad: rotation of the tool about its own axis, rad.
    :return: (3, 3) rotation matrix.
    :raises PlacementError: for a non-finite angle.
    """
    for name, value in (('pitch_rad', pitch_rad), ('yaw_rad', yaw_rad),
                        ('spin_rad', spin_rad)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value)):
            raise PlacementError(f'{name} must be a finite angle in rad, got {value!r}')
    rotation = placement.rotation
    if yaw_rad:
        rotation = rotation @ _rotation_about(2, yaw_rad)
    rotation = rotation @ _rotation_about(0, pitch_rad) @ TOOL_IN_PATH_FRAME
    if spin_rad:
        rotation = rotation @ _rotation_about(2, spin_rad)
    return rotation


def candidate_placements(nominal: Placement, step_m: float = 0.05, in_plane: int = 2,
                         along_normal: int = 1) -> 'list[Placement]':
    """
    Return the centres an automatic placement tries: a grid about a nominal one, nearest first.

    The grid spans ``+-in_plane`` steps along the path frame's x and y axes and
    ``+-along_normal`` steps along its normal; every candidate keeps the nominal orientation
    (the plane and the tool relative to it), so only where the path lies changes. The
    nominal centre comes first, then by distance from it (ties in grid order).

    :param nominal: the placement to search about.
    :param step_m: grid spacing, m (> 0).
    :param in_plane: steps each way in the plane (>= 0).
    :param along_normal: steps each way along the normal (>= 0).
    :return: the candidates, (2 in_plane + 1)^2 (2 along_normal + 1) of them.
    :raises PlacementError: for a non-positive step or negative counts.
    """
    if isinstance(step_m, bool) or not isinstance(step_m, (int, float)) or not (
            math.isfinite(step_m) and step_m > 0.0):
        raise PlacementError(f'step_m must be a finite number > 0, got {step_m!r}')
    for name, value in (('in_plane', in_plane), ('along_normal', along_normal)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise PlacementError(f'{name} must be an integer >= 0, got {value!r}')
    axes = nominal.rotation.T
    center = np.array(nominal.center_m)
    offsets = [(i, j, k) for k in range(-along_normal, along_normal + 1)
               for j in range(-in_plane, in_plane + 1) for i in range(-in_plane, in_plane + 1)]
    offsets.sort(key=lambda ijk: ijk[0] ** 2 + ijk[1] ** 2 + ijk[2] ** 2)
    return [Placement(center + step_m * (i * axes[0] + j * axes[1] + k * axes[2]),
                      nominal.normal, nominal.x_axis) for i, j, k in offsets]
