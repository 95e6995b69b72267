"""
The path and the time law of a run, from its configuration or its path definition.

The commanded path is always rebuilt from its *path definition* (the mapping the trajectory
node publishes and the logger stores), so a bag alone defines the path and the offline run uses
bit-for-bit the same curve as the nodes. A G-code path's definition holds its feed blocks, from
which its time law is built (:func:`build_time_law`); a fitted point list's holds its fit
error (:func:`definition_fit`). G-code and point lists are read and placed by
:mod:`~sr4c_contour.core.experiment.placed_path`.
"""

from typing import Any, Mapping

import numpy as np
from sr4c_contour.core.errors import ExperimentError
from sr4c_contour.core.experiment.placed_path import placed_definition
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_sections import PathType, PLACED_PATH_TYPES, TimeLawType
from sr4c_contour.core.experiment.settings import ScenarioError
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.block_feed_law import BlockFeedTimeLaw, FeedBlock
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.laps import lap_period_for, LapTimeLaw
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs, LemniscateSpec
from sr4c_contour.core.geometry.path_file import (
    load_feed_blocks, load_fit, load_nurbs_path, nurbs_to_mapping, PathFileError)
from sr4c_contour.core.geometry.quintic_paths import QuinticSplinePath, RestToRestQuinticPath
from sr4c_contour.core.geometry.time_law import LinearTimeLaw, TimeLaw, TimeLawError
from sr4c_contour.core.geometry.via_points import via_points


class PathDefinitionError(ExperimentError):
    """A path definition mapping (from a bag or the path_definition topic) is invalid."""


def lemniscate_spec(config: RunConfig) -> LemniscateSpec:
    """
    Return the lemniscate parameters of a run (mm in the config, m here).

    :param config: the run.
    :return: the spec.
    """
    path = config.path
    return LemniscateSpec(
        x_m=path.x_mm * 1e-3, center_z_m=path.center_z_mm * 1e-3, a_m=path.a_mm * 1e-3,
        n_points=path.n_points, degree=path.degree, parametrisation=path.parametrisation)


def path_definition(config: RunConfig) -> dict[str, Any]:
    """
    Return the commanded path of a run as a plain mapping (YAML-safe, metres).

    :param config: the run.
    :return: ``{'type': 'nurbs', ...path-file keys...}`` or
        ``{'type': 'quintic_rest_to_rest' | 'quintic_spline', 'units': 'm', 'via_points': ...}``.
    :raises PathDefinitionError: when the path file of ``path.type: file`` cannot be read or
        is invalid (the message names ``path.file``).
    :raises ScenarioError: when a G-code or points file is refused.
    """
    return planned_definition(config)[0]


def planned_definition(config: RunConfig) -> 'tuple[dict[str, Any], tuple[str, ...]]':
    """
    Return the path definition of a run and the notes on how it was made.

    :param config: the run.
    :return: (the definition, see :func:`path_definition`; one line each on what was read,
        fitted and chosen, for a G-code or points path, else none).
    :raises PathDefinitionError: as :func:`path_definition`.
    :raises ScenarioError: when a G-code or points file is refused.
    :raises NoFeasiblePlacementError: when an automatic placement finds no feasible centre.
    """
    path = config.path
    if path.type in PLACED_PATH_TYPES:
        return placed_definition(config)
    if path.type is PathType.FILE:
        try:
            curve = load_nurbs_path(path.file)
        except PathFileError as error:
            raise PathDefinitionError(f"'path.file' = {path.file!r} (path.type is "
                                      f"'file'): {error}") from error
        return nurbs_to_mapping(curve, units='m'), ()
    spec = lemniscate_spec(config)
    if path.type is PathType.NURBS:
        return nurbs_to_mapping(lemniscate_nurbs(spec), units='m'), ()
    points = via_points(path.via_points, spec)
    return {'type': path.type.value, 'units': 'm', 'via_points': points.tolist()}, ()


def definition_feed_blocks(definition: Mapping[str, Any]) -> 'tuple[FeedBlock, ...] | None':
    """
    Return the feed blocks of a path definition (a G-code path's F words), or None.

    :param definition: a path definition.
    :return: the blocks, or None for a path of one feed.
    """
    return load_feed_blocks(definition) if definition['type'] == 'nurbs' else None


def definition_fit(definition: Mapping[str, Any]) -> 'dict[str, Any] | None':
    """
    Return how a path fitted through points meets them (its ``fit``), or None.

    :param definition: a path definition.
    :return: the fit (path_file.FIT_KEYS: points, max_distance_m, rms_distance_m, ...).
    """
    return load_fit(definition) if definition['type'] == 'nurbs' else None


def path_from_definition(definition: Mapping[str, Any]) -> ParametricCurve:
    """
    Build the commanded path from its definition mapping.

    :param definition: the output of :func:`path_definition` (possibly read back from YAML).
    :return: the curve.
    :raises PathDefinitionError: for an unknown type or malformed via points.
    """
    if not isinstance(definition, Mapping) or 'type' not in definition:
        raise PathDefinitionError(f"a path definition must be a mapping with a 'type', got "
                                  f'{type(definition).__name__}')
    kind = definition['type']
    if kind == 'nurbs':
        return load_nurbs_path(definition)
    if kind in ('quintic_rest_to_rest', 'quintic_spline'):
        if definition.get('units') != 'm':
            raise PathDefinitionError(
                f"via points must be in 'm', got {definition.get('units')!r}")
        points = np.asarray(definition.get('via_points'), dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise PathDefinitionError(f'via_points must be an (N >= 2, 3) list, got shape '
                                      f'{points.shape}')
        if kind == 'quintic_rest_to_rest':
            return RestToRestQuinticPath(points)
        closed = bool(np.linalg.norm(points[0] - points[-1]) <= 1e-12)
        return QuinticSplinePath(points, periodic=closed)
    raise PathDefinitionError(f'unknown path type {kind!r}; allowed: nurbs, '
                              'quintic_rest_to_rest, quintic_spline')


def definition_points(definition: Mapping[str, Any]) -> np.ndarray:
    """
    Return the control points or via points of a path definition, in metres.

    :param definition: a path definition.
    :return: (N, 3) array.
    """
    if definition['type'] == 'nurbs':
        scale = 1e-3 if definition.get('units') == 'mm' else 1.0
        return np.asarray(definition['control_points'], dtype=float) * scale
    return np.asarray(definition['via_points'], dtype=float)


def build_time_law(config: RunConfig, curve: ParametricCurve,
                   blocks: 'tuple[FeedBlock, ...] | None' = None) -> TimeLaw:
    """
    Return the time law of a run on its commanded path.

    :param config: the run.
    :param curve: the commanded path.
    :param blocks: the path's feed blocks (a G-code path): the constant feed per block, within
        the time law's acceleration and jerk bounds, instead of ``time_law.feed_mm_s``.
    :return: the time law.
    """
    settings = config.time_law
    if blocks is not None:
        law = BlockFeedTimeLaw(ArcLengthMap(curve), blocks, settings.accel_mm_s2 * 1e-3,
                               settings.jerk_mm_s3 * 1e-3)
    elif settings.type is TimeLawType.LINEAR:
        law = LinearTimeLaw(settings.duration_s, curve.u_start, curve.u_end)
    else:
        law = ConstantFeedTimeLaw(ArcLengthMap(curve), settings.feed_mm_s * 1e-3,
                                  settings.accel_mm_s2 * 1e-3, settings.jerk_mm_s3 * 1e-3)
    laps = settings.laps
    if laps == 1:
        return law
    try:
        return LapTimeLaw(law, laps, lap_period_for(law.duration_s, config.control_period_s),
                          curve)
    except TimeLawError as error:
        raise ScenarioError(f"run {config.name!r}: 'time_law.laps' = {laps}: {error}") from error
