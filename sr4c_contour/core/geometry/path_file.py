"""
User path files: a NURBS curve written as YAML.

Format (keys are exactly these; ``weights`` is optional, the others are required)::

    type: nurbs          # only 'nurbs' for now
    units: mm            # m | mm, applies to control_points; knots and weights are unitless
    degree: 3
    knots: [0, 0, 0, 0, 0.5, 1, 1, 1, 1]     # or the string 'clamped_uniform'
    weights: [1, 1, 1, 1, 1]                  # optional, default all ones
    control_points: [[420, 0, 715], ...]      # N x 3
    feed_blocks:                              # optional: a feed per block (a G-code path)
      - {u_end: 0.25, feed_m_s: 0.05, stop: true}   # stop: at rest at u_end (default false)
      - {u_end: 1.0, feed_m_s: 0.025}               # the last block ends at the curve's end
    fit: {points: 360, closed: true, ...}     # optional: how a fitted point list is met

``units`` is required on purpose: a control point of 420 means 0.42 m or 420 m, and a silent
default would turn one into the other. ``feed_blocks`` (feeds always in m/s, whatever
``units``) make the file a complete G-code path, so that a run's path definition alone rebuilds
its time law (:class:`~sr4c_contour.core.geometry.block_feed_law.BlockFeedTimeLaw`); ``fit``
(the fields of :class:`~sr4c_contour.core.geometry.point_fit.FitReport`, lengths in m) keeps
the fit error of a path fitted through points with it, for the run's table.
Note that YAML 1.1 (PyYAML) reads ``1e-3`` as a string; write ``1.0e-3``.
"""

import math
import os
from typing import Mapping

import numpy as np
from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.block_feed_law import FeedBlock
from sr4c_contour.core.geometry.nurbs import NurbsCurve, NurbsDefinitionError
import yaml

PATH_TYPES = ('nurbs',)
# Divide by an exact integer on loading: 420 mm / 1000 is the float nearest 0.42 m, which
# 420 * 1e-3 is not always.
UNITS_PER_M = {'m': 1, 'mm': 1000}
REQUIRED_KEYS = ('type', 'units', 'degree', 'knots', 'control_points')
OPTIONAL_KEYS = ('weights', 'feed_blocks', 'fit')
FEED_BLOCK_KEYS = ('u_end', 'feed_m_s', 'stop')
#: The keys of ``fit`` (the fields of point_fit.FitReport) and their types.
FIT_KEYS = {'points': int, 'closed': bool, 'tolerance_m': float, 'smoothing': float,
            'control_points': int, 'max_distance_m': float, 'rms_distance_m': float}
CLAMPED_UNIFORM = 'clamped_uniform'


class PathFileError(GeometryError):
    """A user path file (or mapping) is malformed: keys, types, units or NURBS definition."""


def clamped_uniform_knots(n_control_points: int, degree: int) -> np.ndarray:
    """
    Clamped uniform knot vector on [0, 1].

    degree + 1 zeros, the interior knots i / (n - p) for i = 1 .. n - p - 1, degree + 1 ones:
    n + p + 1 knots. For the paper's cubic with 316 control points: 320 knots, four 0s, 312
    interior knots 1/313 .. 312/313, four 1s (the paper prints five 0s, a misprint).

    :param n_control_points: number of control points n >= degree + 1.
    :param degree: degree p >= 1.
    :return: the knot vector.
    :raises NurbsDefinitionError: on a degree < 1 or too few control points.
    """
    for name, value in (('n_control_points', n_control_points), ('degree', degree)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise NurbsDefinitionError(f'{name} must be an integer, got {value!r}')
    if degree < 1:
        raise NurbsDefinitionError(f'degree must be >= 1, got {degree}')
    if n_control_points < degree + 1:
        raise NurbsDefinitionError(
            f'too few control points for degree {degree}: need at least {degree + 1}, got '
            f'{n_control_points}')
    segments = n_control_points - degree
    interior = np.arange(1, segments) / segments
    return np.concatenate((np.zeros(degree + 1), interior, np.ones(degree + 1)))


def _describe(value) -> str:
    """
    Show a value and its YAML-level type for error messages.

    :param value: any parsed YAML value.
    :return: e.g. "'1e-3' (str)".
    """
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + '...'
    return f'{text} ({type(value).__name__})'


def _number(source: str, where: str, value) -> float:
    """
    Check one numeric entry.

    :param source: file name or '<mapping>', for the message.
    :param where: key and index, e.g. 'knots[3]'.
    :param value: parsed value.
    :return: the value as float.
    :raises PathFileError: when it is not an int or float.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        hint = ''
        if isinstance(value, str):
            hint = ' (YAML 1.1 reads 1e-3 as a string: write 1.0e-3)'
        raise PathFileError(f'{source}: {where} must be a number, got {_describe(value)}{hint}')
    return float(value)


def _number_list(source: str, key: str, value) -> 'list[float]':
    """
    Check a list of numbers.

    :param source: file name or '<mapping>'.
    :param key: the key, for the message.
    :param value: parsed value.
    :return: list of floats.
    :raises PathFileError: when it is not a list of numbers.
    """
    if not isinstance(value, (list, tuple)):
        raise PathFileError(f'{source}: {key} must be a list of numbers, got {_describe(value)}')
    return [_number(source, f'{key}[{i}]', item) for i, item in enumerate(value)]


def _read(path_or_mapping) -> 'tuple[str, Mapping]':
    """
    Parse the input into a mapping.

    :param path_or_mapping: a file path or an already parsed mapping.
    :return: (source name for messages, mapping).
    :raises PathFileError: for a file that cannot be read, invalid YAML or a top level that is
        not a mapping.
    """
    if isinstance(path_or_mapping, Mapping):
        return '<mapping>', path_or_mapping
    if not isinstance(path_or_mapping, (str, os.PathLike)):
        raise PathFileError(
            f'expected a file path or a mapping, got {_describe(path_or_mapping)}')
    source = os.fspath(path_or_mapping)
    try:
        with open(source, encoding='utf-8') as stream:
            data = yaml.safe_load(stream)
    except OSError as exc:
        raise PathFileError(f'cannot read path file {source!r}: '
                            f'{exc.strerror or exc}') from exc
    except yaml.YAMLError as exc:
        raise PathFileError(f'{source}: invalid YAML: {exc}') from exc
    if not isinstance(data, Mapping):
        raise PathFileError(f'{source}: top level must be a mapping of keys '
                            f'{", ".join(REQUIRED_KEYS + OPTIONAL_KEYS)}, got {_describe(data)}')
    return source, data


def load_nurbs_path(path_or_mapping) -> NurbsCurve:
    """
    Load a NURBS path from a YAML file or from a mapping of the same keys.

    :param path_or_mapping: file path (str or os.PathLike) or mapping.
    :return: the curve, control points converted to metres.
    :raises PathFileError: on missing or unknown keys, an unknown type or unit, wrongly typed
        values, an invalid NURBS definition (the NurbsDefinitionError is chained), or a file
        that cannot be read (the OSError is chained).
    """
    source, data = _read(path_or_mapping)
    unknown = sorted(str(key) for key in data if key not in REQUIRED_KEYS + OPTIONAL_KEYS)
    if unknown:
        raise PathFileError(f'{source}: unknown key(s) {", ".join(unknown)}; allowed: '
                            f'{", ".join(REQUIRED_KEYS + OPTIONAL_KEYS)}')
    missing = [key for key in REQUIRED_KEYS if key not in data]
    if missing:
        raise PathFileError(f'{source}: missing required key(s) {", ".join(missing)}')

    path_type = data['type']
    if path_type not in PATH_TYPES:
        raise PathFileError(f'{source}: type must be one of {", ".join(PATH_TYPES)}, got '
                            f'{_describe(path_type)}')
    units = data['units']
    if not isinstance(units, str) or units not in UNITS_PER_M:
        raise PathFileError(f'{source}: units must be one of {", ".join(UNITS_PER_M)}, got '
                            f'{_describe(units)}')
    degree = data['degree']
    if isinstance(degree, bool) or not isinstance(degree, int):
        raise PathFileError(f'{source}: degree must be an integer, got {_describe(degree)}')

    rows = data['control_points']
    if not isinstance(rows, (list, tuple)):
        raise PathFileError(f'{source}: control_points must be a list of [x, y, z] lists, got '
                            f'{_describe(rows)}')
    points = []
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != 3:
            raise PathFileError(f'{source}: control_points[{i}] must be a list of 3 numbers, '
                                f'got {_describe(row)}')
        points.append([_number(source, f'control_points[{i}][{j}]', x)
                       for j, x in enumerate(row)])
    points_m = np.array(points, dtype=float).reshape(-1, 3) / UNITS_PER_M[units]

    knots = data['knots']
    weights = data.get('weights')
    try:
        if isinstance(knots, str):
            if knots != CLAMPED_UNIFORM:
                raise PathFileError(f'{source}: knots must be a list of numbers or the string '
                                    f"'{CLAMPED_UNIFORM}', got {_describe(knots)}")
            knots = clamped_uniform_knots(len(points), degree)
        else:
            knots = _number_list(source, 'knots', knots)
        if weights is not None:
            weights = _number_list(source, 'weights', weights)
        curve = NurbsCurve(degree, knots, points_m, weights)
    except NurbsDefinitionError as exc:
        raise PathFileError(f'{source}: invalid NURBS: {exc}') from exc
    _feed_blocks(source, data, curve)
    _fit(source, data)
    return curve


def _fit(source: str, data: Mapping) -> 'dict | None':
    """
    Check and return the ``fit`` of a path mapping.

    :param source: file name or '<mapping>', for messages.
    :param data: the mapping.
    :return: the fit (every key of :data:`FIT_KEYS`, typed), or None without the key.
    :raises PathFileError: for another set of keys or a value of another type.
    """
    fit = data.get('fit')
    if fit is None:
        return None
    if not isinstance(fit, Mapping) or set(fit) != set(FIT_KEYS):
        raise PathFileError(f'{source}: fit must be a mapping of {", ".join(FIT_KEYS)}, got '
                            f'{_describe(fit)}')
    out = {}
    for key, kind in FIT_KEYS.items():
        value = fit[key]
        if kind is bool:
            good = isinstance(value, bool)
        elif kind is int:
            good = isinstance(value, int) and not isinstance(value, bool) and value >= 0
        else:
            good = (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0.0)
        if not good:
            raise PathFileError(f'{source}: fit.{key} must be a {kind.__name__} >= 0, got '
                                f'{_describe(value)}')
        out[key] = kind(value)
    return out


def load_fit(path_or_mapping) -> 'dict | None':
    """
    Return the fit report of a path file or mapping (a path fitted through points).

    :param path_or_mapping: file path or mapping, as :func:`load_nurbs_path` takes it.
    :return: the :data:`FIT_KEYS` and their values, or None when the path was not fitted.
    :raises PathFileError: as :func:`load_nurbs_path`.
    """
    source, data = _read(path_or_mapping)
    load_nurbs_path(data)
    return _fit(source, data)


def _feed_blocks(source: str, data: Mapping, curve: NurbsCurve) -> 'tuple[FeedBlock, ...] | None':
    """
    Check and return the feed blocks of a path mapping.

    :param source: file name or '<mapping>', for messages.
    :param data: the mapping.
    :param curve: its curve (the last block must end at its end).
    :return: the blocks, or None without the key.
    :raises PathFileError: for a malformed list, an unknown key of a block, a feed that is not
        positive, block ends that do not increase or do not end at the curve's end.
    """
    rows = data.get('feed_blocks')
    if rows is None:
        return None
    if not isinstance(rows, (list, tuple)) or not rows:
        raise PathFileError(f'{source}: feed_blocks must be a non-empty list of mappings, got '
                            f'{_describe(rows)}')
    blocks, previous = [], curve.u_start
    for i, row in enumerate(rows):
        if not isinstance(row, Mapping) or set(row) - set(FEED_BLOCK_KEYS) or not {
                'u_end', 'feed_m_s'} <= set(row):
            raise PathFileError(f'{source}: feed_blocks[{i}] must be a mapping of u_end, '
                                f'feed_m_s and optionally stop, got {_describe(row)}')
        u_end = _number(source, f'feed_blocks[{i}].u_end', row['u_end'])
        feed = _number(source, f'feed_blocks[{i}].feed_m_s', row['feed_m_s'])
        stop = row.get('stop', False)
        if not isinstance(stop, bool):
            raise PathFileError(f'{source}: feed_blocks[{i}].stop must be true or false, got '
                                f'{_describe(stop)}')
        if not (math.isfinite(feed) and feed > 0.0):
            raise PathFileError(f'{source}: feed_blocks[{i}].feed_m_s must be positive, got '
                                f'{feed!r}')
        if not u_end > previous:
            raise PathFileError(f'{source}: feed_blocks[{i}].u_end = {u_end!r} must be beyond '
                                f'the previous block end {previous!r}')
        blocks.append(FeedBlock(u_end, feed, stop))
        previous = u_end
    if previous != curve.u_end:
        raise PathFileError(f'{source}: the last of feed_blocks must end at the curve end '
                            f'u = {curve.u_end!r}, got {previous!r}')
    return tuple(blocks)


def load_feed_blocks(path_or_mapping) -> 'tuple[FeedBlock, ...] | None':
    """
    Return the feed blocks of a path file or mapping (the F words of a G-code path).

    :param path_or_mapping: file path or mapping, as :func:`load_nurbs_path` takes it.
    :return: the blocks, or None when the path has a single feed (no ``feed_blocks``).
    :raises PathFileError: as :func:`load_nurbs_path`, and for malformed blocks.
    """
    source, data = _read(path_or_mapping)
    return _feed_blocks(source, data, load_nurbs_path(data))


def nurbs_to_mapping(curve: NurbsCurve, units: str = 'mm',
                     feed_blocks: 'tuple[FeedBlock, ...] | None' = None,
                     fit: 'Mapping | None' = None) -> dict:
    """
    Write a curve as a path-file mapping (``yaml.safe_dump`` it to get a file).

    :param curve: the curve.
    :param units: unit of the written control points, 'm' or 'mm'.
    :param feed_blocks: the path's feed blocks (a G-code path), written as ``feed_blocks``.
    :param fit: the fit report of a path fitted through points (the :data:`FIT_KEYS`),
        written as ``fit``.
    :return: mapping with the keys type, units, degree, knots, weights, control_points (and
        feed_blocks, fit), plain Python numbers only.
    :raises PathFileError: on an unknown unit.
    """
    if units not in UNITS_PER_M:
        raise PathFileError(f'units must be one of {", ".join(UNITS_PER_M)}, got '
                            f'{_describe(units)}')
    mapping = {
        'type': 'nurbs',
        'units': units,
        'degree': int(curve.degree),
        'knots': curve.knots.tolist(),
        'weights': curve.weights.tolist(),
        'control_points': (curve.control_points * UNITS_PER_M[units]).tolist(),
    }
    if feed_blocks is not None:
        mapping['feed_blocks'] = [{'u_end': float(block.u_end),
                                   'feed_m_s': float(block.feed_m_s), 'stop': bool(block.stop)}
                                  for block in feed_blocks]
    if fit is not None:
        mapping['fit'] = {key: kind(fit[key]) for key, kind in FIT_KEYS.items()}
    return mapping
