"""The automatic placement on the SR4C: a feasible centre, the largest singularity margin."""

import math

import numpy as np
import pytest

from sr4c_contour.core.geometry.gcode_path import gcode_path
from sr4c_contour.core.geometry.placement import (bounding_box_center, candidate_placements,
                                                  place_nurbs, Placement, PlacementError,
                                                  sr4c_placement, tool_rotation)
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import (check_path_feasibility,
                                                      PathInfeasibleError)
from sr4c_contour.core.robot.placement_search import (NoFeasiblePlacementError,
                                                      search_placement)

# A 120 mm x 80 mm rectangle with rounded corners, 20 mm radius (program frame).
OUTLINE = ('G21 G0 X0 Y-40\nG1 X40 F3000\nG3 X60 Y-20 I0 J20\nG1 Y20\nG3 X40 Y40 I-20 J0\n'
           'G1 X-40\nG3 X-60 Y20 I0 J-20\nG1 Y-20\nG3 X-40 Y-40 I20 J0\nG1 X0')


def test_candidates_are_a_grid_about_the_nominal_nearest_first():
    """(2 n + 1)^2 (2 m + 1) centres, the nominal first, spaced by the step in the frame."""
    nominal = sr4c_placement()
    candidates = candidate_placements(nominal, 0.05, 1, 1)
    assert len(candidates) == 27
    assert candidates[0] == nominal
    offsets = np.array([c.center_m for c in candidates]) - np.array(nominal.center_m)
    distances = np.linalg.norm(offsets, axis=1)
    assert np.all(np.diff(distances) >= -1e-15)
    np.testing.assert_allclose(np.sort(np.unique(np.round(np.abs(offsets), 12))), [0.0, 0.05])
    assert all(c.normal == nominal.normal and c.x_axis == nominal.x_axis for c in candidates)
    with pytest.raises(PlacementError, match='step_m must be a finite number > 0'):
        candidate_placements(nominal, 0.0)


def test_the_search_picks_the_feasible_candidate_furthest_from_a_singularity():
    """
    Every candidate checked here on its own: the choice is feasible and has the largest margin.

    The candidates run from the SR4C's plane (feasible) up by 100 mm steps to out of reach, so
    some fail; the oracle checks each with check_path_feasibility directly.
    """
    curve = gcode_path(OUTLINE).curve
    anchor = bounding_box_center(curve)
    candidates = [sr4c_placement((0.42, 0.0, 0.715 + dz)) for dz in (0.2, 0.0, -0.1, -0.2)]
    model = RobotModel()
    pitch = math.radians(45.0)
    choice = search_placement(model, curve, candidates, pitch, anchor)
    margins = []
    u = np.linspace(0.0, 1.0, 200)
    for placement in candidates:
        try:
            report = check_path_feasibility(model, place_nurbs(curve, placement, anchor).point(u),
                                            tool_rotation(placement, pitch), DEFAULT_SEED_Q)
            margins.append(report.min_singular_value)
        except PathInfeasibleError:
            margins.append(-math.inf)
    assert margins[0] == -math.inf
    assert choice.placement == candidates[int(np.argmax(margins))]
    assert choice.feasibility.min_singular_value == max(margins)
    assert choice.feasible == sum(m > -math.inf for m in margins) and choice.tried == 4
    assert 'path.center_m auto: chose' in choice.describe()


def test_no_feasible_placement_names_why():
    """Out of reach everywhere: the error says why the first candidate failed."""
    curve = gcode_path(OUTLINE).curve
    far = [Placement((2.0, 0.0, 0.7)), Placement((0.0, 2.0, 0.7))]
    message = 'none of 2 candidate placements.*unreachable'
    with pytest.raises(NoFeasiblePlacementError, match=message):
        search_placement(RobotModel(), curve, far, math.radians(45.0))
