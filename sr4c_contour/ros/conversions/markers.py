"""
visualization_msgs/MarkerArray: the executed TCP trace coloured by contour error, the foot point.

One place builds the ``visualization_msgs/MarkerArray`` messages, for the live ``trace_markers``
node and for the companion bag that ``analyze --view`` writes (serialised there with rclpy's
serializer), so both show the same thing:

- namespace ``trace`` (id 0): LINE_STRIP of the executed TCP positions, one colour per point
  from :func:`error_colors` (green at zero contour error, yellow at half, red at or above the
  full scale);
- ``tcp`` (0): SPHERE at the latest TCP position, in the colour of its error;
- ``foot_point`` (0): SPHERE at its foot point on the commanded path (white);
- ``label`` (0): TEXT_VIEW_FACING above the path with the latest contour error and the full
  scale of the colours in um.

The path itself is the ``path`` topic (nav_msgs/Path) of the graph; :func:`path_marker_array`
draws the commanded path (and the exact lemniscate) as markers where no Path display exists.
"""

import math
from typing import Optional, Sequence

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
import numpy as np
from sr4c_contour.ros.errors import MarkerInputError
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

UM_PER_M = 1e6
ERROR_COLOR_ANCHORS = np.array([[0.10, 0.75, 0.20], [0.95, 0.80, 0.10], [0.85, 0.10, 0.10]])
"""RGB at 0, 1/2 and 1 of the full scale (green, yellow, red), linearly interpolated."""
PATH_RGBA = (0.85, 0.85, 0.85, 1.0)
EXACT_RGBA = (0.20, 0.60, 1.00, 0.8)
FOOT_RGBA = (1.0, 1.0, 1.0, 1.0)


def error_colors(errors_m, full_scale_m: float) -> np.ndarray:
    """
    Map contour errors to RGB colours, green (0) through yellow to red (>= full scale).

    :param errors_m: (N,) contour errors in m (>= 0; negative values count as 0).
    :param full_scale_m: error shown in full red, m, > 0.
    :return: (N, 3) RGB in [0, 1].
    :raises MarkerInputError: for a full scale that is not finite and positive, or non-finite
        errors.
    """
    if not (np.isfinite(full_scale_m) and full_scale_m > 0.0):
        raise MarkerInputError(f'full_scale_m must be finite and > 0, got {full_scale_m!r}')
    errors = np.asarray(errors_m, dtype=float).reshape(-1)
    if not np.all(np.isfinite(errors)):
        raise MarkerInputError('errors_m must be finite')
    x = np.clip(errors / full_scale_m, 0.0, 1.0) * 2.0
    low = np.minimum(np.floor(x).astype(int), 1)
    frac = (x - low)[:, None]
    return ERROR_COLOR_ANCHORS[low] * (1.0 - frac) + ERROR_COLOR_ANCHORS[low + 1] * frac


def nice_full_scale(value_m: float) -> float:
    """
    Round a largest error up to 1, 2 or 5 times a power of ten (a readable colour scale).

    :param value_m: the largest error, m.
    :return: the scale, m (1 um when the value is not positive or not finite).
    """
    if not (math.isfinite(value_m) and value_m > 0.0):
        return 1e-6
    exponent = math.floor(math.log10(value_m))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        scale = mantissa * 10.0 ** exponent
        if scale >= value_m * (1.0 - 1e-12):
            return scale
    return 10.0 ** (exponent + 1)


def _points(name: str, values, rows: Optional[int] = None) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3 or (rows is not None and array.shape[0] != rows):
        expected = f'({rows}, 3)' if rows is not None else '(N, 3)'
        raise MarkerInputError(f'{name} must have shape {expected}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise MarkerInputError(f'{name} must be finite')
    return array


def _rgba(rgb, alpha: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(alpha))


def _marker(ns: str, kind: int, stamp: Time, frame_id: str) -> Marker:
    marker = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
    marker.header.stamp = stamp
    marker.header.frame_id = frame_id
    marker.pose.orientation.w = 1.0
    marker.lifetime = Duration()
    return marker


def _sphere(ns: str, position, diameter_m: float, rgba, stamp: Time, frame_id: str) -> Marker:
    marker = _marker(ns, Marker.SPHERE, stamp, frame_id)
    marker.pose.position = Point(x=float(position[0]), y=float(position[1]),
                                 z=float(position[2]))
    marker.scale.x = marker.scale.y = marker.scale.z = float(diameter_m)
    marker.color = _rgba(rgba[:3], rgba[3] if len(rgba) > 3 else 1.0)
    return marker


def trace_marker_array(points_m, errors_m, foot_m, *, full_scale_m: float, stamp: Time,
                       frame_id: str, line_width_m: float = 0.001,
                       sphere_diameter_m: float = 0.004) -> MarkerArray:
    """
    Build the trace markers: coloured line strip, TCP and foot-point spheres, a label.

    :param points_m: (N, 3) executed TCP positions in m (N >= 1), oldest first.
    :param errors_m: (N,) contour error of each point in m.
    :param foot_m: (3,) foot point of the last point on the commanded path, m.
    :param full_scale_m: contour error drawn in full red, m.
    :param stamp: header stamp of every marker.
    :param frame_id: frame of the points (the path's frame, base_link).
    :param line_width_m: width of the line strip.
    :param sphere_diameter_m: diameter of the TCP and foot-point spheres.
    :return: the MarkerArray (namespaces trace, tcp, foot_point, label).
    :raises MarkerInputError: on wrongly shaped or non-finite input.
    """
    points = _points('points_m', points_m)
    if points.shape[0] < 1:
        raise MarkerInputError('points_m must hold at least one point')
    errors = np.asarray(errors_m, dtype=float).reshape(-1)
    if errors.shape != (points.shape[0],):
        raise MarkerInputError(f'errors_m must have shape ({points.shape[0]},), '
                               f'got {np.asarray(errors_m).shape}')
    foot = _points('foot_m', np.reshape(foot_m, (1, 3)), rows=1)[0]
    colors = error_colors(errors, full_scale_m)
    trace = _marker('trace', Marker.LINE_STRIP, stamp, frame_id)
    trace.scale.x = float(line_width_m)
    trace.points = [Point(x=x, y=y, z=z) for x, y, z in points.tolist()]
    trace.colors = [ColorRGBA(r=r, g=g, b=b, a=1.0) for r, g, b in colors.tolist()]
    trace.color = _rgba(colors[-1])
    label = _marker('label', Marker.TEXT_VIEW_FACING, stamp, frame_id)
    label.pose.position = Point(x=float(foot[0]), y=float(foot[1]),
                                z=float(np.max(points[:, 2]) + 0.03))
    label.scale.z = 0.012
    label.color = _rgba((1.0, 1.0, 1.0))
    label.text = (f'contour error {errors[-1] * UM_PER_M:.1f} um '
                  f'(red >= {full_scale_m * UM_PER_M:.3g} um)')
    return MarkerArray(markers=[
        trace,
        _sphere('tcp', points[-1], sphere_diameter_m, tuple(colors[-1]) + (1.0,), stamp,
                frame_id),
        _sphere('foot_point', foot, sphere_diameter_m, FOOT_RGBA, stamp, frame_id),
        label])


def path_marker_array(commanded_m, exact_m=None, *, stamp: Time, frame_id: str,
                      line_width_m: float = 0.0005) -> MarkerArray:
    """
    Draw the commanded path (light grey) and, if given, the exact lemniscate (blue).

    :param commanded_m: (M, 3) samples of the commanded path, m.
    :param exact_m: (K, 3) samples of the exact curve, m, or None.
    :param stamp: header stamp.
    :param frame_id: frame of the samples.
    :param line_width_m: line width.
    :return: MarkerArray with namespaces commanded_path (and exact_path).
    :raises MarkerInputError: on wrongly shaped or non-finite samples.
    """
    markers = []
    curves: Sequence = (('commanded_path', commanded_m, PATH_RGBA),
                        ('exact_path', exact_m, EXACT_RGBA))
    for ns, samples, rgba in curves:
        if samples is None:
            continue
        points = _points(ns, samples)
        marker = _marker(ns, Marker.LINE_STRIP, stamp, frame_id)
        marker.scale.x = float(line_width_m)
        marker.color = _rgba(rgba[:3], rgba[3])
        marker.points = [Point(x=x, y=y, z=z) for x, y, z in points.tolist()]
        markers.append(marker)
    return MarkerArray(markers=markers)
