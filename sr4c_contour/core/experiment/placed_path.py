"""
A G-code program or a point list as a run's commanded path, placed in the arm's base frame.

``path.type: gcode`` reads the program (:func:`~sr4c_contour.core.geometry.gcode_path.
load_gcode`, its corners kept or rounded within ``path.corner_tolerance_um``, the feed of its
curved pieces capped by ``path.normal_accel_mm_s2``) into a NURBS and its feed blocks (one per
F, which the time law follows: :class:`~sr4c_contour.core.geometry.block_feed_law.
BlockFeedTimeLaw`). ``path.type: points`` reads a point list
(:func:`~sr4c_contour.core.geometry.point_list.load_points`, units required) and fits a cubic
NURBS within ``path.fit_tolerance_um`` (:func:`~sr4c_contour.core.geometry.point_fit.
fit_points`), closed as ``path.closed`` says; its fit error goes into the path definition
(``fit``) and from there into the run's record and table.

Both are read in their own frame and placed (:func:`~sr4c_contour.core.geometry.placement.
place_nurbs`, exact) by ``path.normal``, ``path.x_axis`` and ``path.center_m``, on which the
path's anchor lands (``path.anchor``: the centre of its bounding box or its own origin). With
``path.placement: auto`` the centre is searched
(:func:`~sr4c_contour.core.robot.placement_search.search_placement`: the grid of
:func:`~sr4c_contour.core.geometry.placement.candidate_placements` about ``path.center_m``, the
feasible centre furthest from a singularity); what it chose is one of the notes the run prints.
The result is a path definition (a NURBS path mapping in m, with ``feed_blocks`` or ``fit``),
from which the nodes and the analysis rebuild the path bit for bit.
"""

from dataclasses import dataclass
import math
from typing import Any, TYPE_CHECKING

import numpy as np
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.run_sections import (
    ClosedPath, PathAnchor, PathSection, PathType, PlacementMode)
from sr4c_contour.core.experiment.settings import ScenarioError
from sr4c_contour.core.geometry.block_feed_law import FeedBlock
from sr4c_contour.core.geometry.gcode_path import GcodeOptions, GcodePath, load_gcode
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.path_file import nurbs_to_mapping
from sr4c_contour.core.geometry.placement import (bounding_box_center, candidate_placements,
                                                  place_nurbs, Placement)
from sr4c_contour.core.geometry.point_fit import fit_points, FitReport
from sr4c_contour.core.geometry.point_list import load_points
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.placement_search import search_placement

if TYPE_CHECKING:
    from sr4c_contour.core.experiment.run_config import RunConfig

#: The grid of ``path.placement: auto`` (candidate_placements): 5 cm steps, 2 each way in the
#: plane, 1 each way along the normal (75 centres).
AUTO_STEP_M = 0.05
AUTO_IN_PLANE = 2
AUTO_ALONG_NORMAL = 1


def gcode_options(path: PathSection) -> GcodeOptions:
    """
    Return how a run's G-code program becomes a path (the keys in um and mm, here SI).

    :param path: the run's path section.
    :return: the options.
    """
    return GcodeOptions(corner_tolerance_m=path.corner_tolerance_um / 1e6,
                        normal_accel_m_s2=path.normal_accel_mm_s2 / 1e3)


def read_path_source(path: PathSection) -> 'GcodePath | tuple[np.ndarray, bool | None]':
    """
    Read the file of a G-code or points path (the check a scenario's load makes).

    :param path: the path section (``path.type`` gcode or points).
    :return: the program read into a path, or (the points in m, the file's ``closed``).
    :raises ScenarioError: naming ``path.file`` and, as the reader does, what is wrong where
        (``file:line:column:`` for a G-code program).
    """
    try:
        if path.type is PathType.GCODE:
            return load_gcode(path.file, gcode_options(path))
        if path.type is PathType.POINTS:
            return load_points(path.file)
    except Sr4cError as error:
        # one line (a YAML parser's message has several)
        raise ScenarioError(f"'path.file' (path.type '{path.type}'): "
                            f"{' '.join(str(error).split())}") from None
    raise ScenarioError(f"path.type '{path.type}' is not read from a G-code or points file")


@dataclass(frozen=True, eq=False)
class LocalPath:
    """
    A G-code or points path in its own frame.

    :param curve: the NURBS, m, in the path's own frame.
    :param blocks: its feed blocks (G-code), or None (the time law's one feed).
    :param fit: how the fitted curve meets its points (points), or None.
    :param notes: one line each on what was read (for the run's log).
    """

    curve: NurbsCurve
    blocks: 'tuple[FeedBlock, ...] | None'
    fit: 'FitReport | None'
    notes: 'tuple[str, ...]'


def local_path(path: PathSection) -> LocalPath:
    """
    Read and fit a G-code or points path, in its own frame.

    :param path: the path section.
    :return: the path.
    :raises ScenarioError: for a file that is refused (see :func:`read_path_source`).
    """
    source = read_path_source(path)
    if isinstance(source, GcodePath):
        report = source.report
        note = (f'{report.source}: {report.lines} lines, {report.arcs} arcs, '
                f'{report.length_m * 1e3:.1f} mm, corners rounded {report.rounded_corners} '
                f'(farthest {report.max_corner_deviation_m * 1e6:.2f} um from the program), '
                f'kept {report.kept_corners}, {len(source.blocks)} feed blocks')
        return LocalPath(source.curve, source.blocks, None, (note,))
    points, file_closed = source
    closed = {ClosedPath.CLOSED: True, ClosedPath.OPEN: False}.get(path.closed, file_closed)
    try:
        curve, fit = fit_points(points, path.fit_tolerance_um / 1e6, closed)
    except Sr4cError as error:
        raise ScenarioError(f"'path.file' (path.type 'points'): {path.file}: {error}") from None
    note = (f'{path.file}: {fit.points} points fitted {"closed" if fit.closed else "open"} '
            f'within {path.fit_tolerance_um:g} um by {fit.control_points} control points, fit '
            f'error max {fit.max_distance_m * 1e6:.2f} um, RMS {fit.rms_distance_m * 1e6:.2f} um')
    return LocalPath(curve, None, fit, (note,))


def placed_definition(config: 'RunConfig') -> 'tuple[dict[str, Any], tuple[str, ...]]':
    """
    Return the path definition of a G-code or points run, placed, and the notes on it.

    :param config: the run.
    :return: (the NURBS path mapping in m with its feed blocks or fit, the notes).
    :raises ScenarioError: for a refused file.
    :raises NoFeasiblePlacementError: when ``path.placement`` is auto and no centre of the
        grid keeps the whole path feasible.
    """
    path = config.path
    local = local_path(path)
    anchor = (bounding_box_center(local.curve) if path.anchor is PathAnchor.CENTER
              else np.zeros(3))
    placement, notes = path.placement_frame, local.notes
    if path.placement is PlacementMode.AUTO:
        placement, note = search_centre(config, local.curve, anchor)
        notes += (note,)
    curve = place_nurbs(local.curve, placement, anchor)
    fit = None if local.fit is None else {
        'points': local.fit.points, 'closed': local.fit.closed,
        'tolerance_m': local.fit.tolerance_m, 'smoothing': local.fit.smoothing,
        'control_points': local.fit.control_points,
        'max_distance_m': local.fit.max_distance_m,
        'rms_distance_m': local.fit.rms_distance_m}
    return nurbs_to_mapping(curve, 'm', local.blocks, fit), notes


def search_centre(config: 'RunConfig', curve: NurbsCurve,
                  anchor: np.ndarray) -> 'tuple[Placement, str]':
    """
    Choose the centre of a path by the automatic search (``path.placement: auto``).

    :param config: the run (plane, tool angles, IK seed).
    :param curve: the path in its own frame.
    :param anchor: the point of its frame placed on the centre.
    :return: (the chosen placement, one line saying what was chosen).
    :raises NoFeasiblePlacementError: when no candidate keeps the path feasible.
    """
    tool = config.tool
    candidates = candidate_placements(config.path.placement_frame, AUTO_STEP_M, AUTO_IN_PLANE,
                                      AUTO_ALONG_NORMAL)
    choice = search_placement(
        RobotModel(), curve, candidates, math.radians(tool.pitch_deg), anchor,
        yaw_rad=math.radians(tool.yaw_deg), spin_rad=math.radians(tool.spin_deg),
        q_seed=np.asarray(tool.ik_seed_rad))
    return choice.placement, choice.describe()
