"""
An automatic placement of a path (``path.center_m: auto``): the best centre of a grid.

:func:`search_placement` places the path at each candidate
(:func:`~sr4c_contour.core.geometry.placement.candidate_placements`: a grid about a nominal
centre, the nominal orientation kept), checks it as a run does
(:func:`~sr4c_contour.core.robot.path_feasibility.check_path_feasibility`: inverse kinematics
along the path from the IK seed, the joint margin, the singularity margin) and keeps the
feasible candidate whose smallest singular value of the TCP Jacobian along the path is the
largest: the one furthest from a singularity (ties: the first, i.e. the nearest to the
nominal). The path is sampled at equal steps of its parameter; the run then checks the chosen
placement again along its time law, as it checks any placement.

Written for the model the feasibility check takes (today the SR4C); an arm from its URDF
needs only a nominal centre in its workspace.
"""

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.placement import place_nurbs, Placement, tool_rotation
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import (check_path_feasibility,
                                                      DEFAULT_JOINT_MARGIN_RAD,
                                                      DEFAULT_MIN_SINGULAR_VALUE,
                                                      FeasibilityReport, PathInfeasibleError)

SEARCH_SAMPLES = 200


class NoFeasiblePlacementError(RobotError):
    """No candidate placement keeps the whole path feasible; the message says why not."""


@dataclass(frozen=True, eq=False)
class PlacementChoice:
    """
    The placement an automatic search chose.

    :param placement: the chosen placement.
    :param feasibility: the check of the path there.
    :param tried: candidates checked.
    :param feasible: candidates that passed.
    """

    placement: Placement
    feasibility: FeasibilityReport
    tried: int
    feasible: int

    def describe(self) -> str:
        """Return one line saying what was chosen and why."""
        center_mm = np.round(np.array(self.placement.center_m) * 1e3, 3).tolist()
        return (f'path.center_m auto: chose {center_mm} mm, smallest singular value '
                f'{self.feasibility.min_singular_value:.3g}, joint margin '
                f'{math.degrees(self.feasibility.min_joint_margin_rad):.3g} deg '
                f'({self.feasible} of {self.tried} candidates feasible)')


def search_placement(model: RobotModel, curve: NurbsCurve, candidates: Sequence[Placement],
                     pitch_rad: float, anchor_m=(0.0, 0.0, 0.0), *, yaw_rad: float = 0.0,
                     spin_rad: float = 0.0, q_seed: np.ndarray = DEFAULT_SEED_Q,
                     joint_margin_rad: float = DEFAULT_JOINT_MARGIN_RAD,
                     min_singular_value: float = DEFAULT_MIN_SINGULAR_VALUE,
                     samples: int = SEARCH_SAMPLES) -> PlacementChoice:
    """
    Choose the candidate placement that keeps the path furthest from a singularity.

    :param model: the robot model.
    :param curve: the path in its own frame.
    :param candidates: placements to try, in order of preference for ties.
    :param pitch_rad: the tool's pitch relative to the path plane (see ``tool_rotation``).
    :param anchor_m: the point of the path's frame placed on each candidate's centre.
    :param yaw_rad: the tool's yaw relative to the plane.
    :param spin_rad: the tool's spin about its axis.
    :param q_seed: IK seed of the path's first point.
    :param joint_margin_rad: margin kept from the joint limits.
    :param min_singular_value: singularity margin.
    :param samples: points of the path checked, at equal steps of u.
    :return: the choice.
    :raises NoFeasiblePlacementError: when no candidate passes, with the reason the first
        (nominal) candidate failed.
    """
    if not candidates:
        raise NoFeasiblePlacementError('no candidate placement to search')
    u = np.linspace(curve.u_start, curve.u_end, samples)
    best, first_failure, feasible = None, None, 0
    for placement in candidates:
        positions = place_nurbs(curve, placement, anchor_m).point(u)
        rotation = tool_rotation(placement, pitch_rad, yaw_rad, spin_rad)
        try:
            report = check_path_feasibility(model, positions, rotation, q_seed,
                                            joint_margin_rad=joint_margin_rad,
                                            min_singular_value=min_singular_value,
                                            parameters=u)
        except PathInfeasibleError as error:
            first_failure = first_failure or error
            continue
        feasible += 1
        if best is None or report.min_singular_value > best[1].min_singular_value:
            best = (placement, report)
    if best is None:
        raise NoFeasiblePlacementError(
            f'none of {len(candidates)} candidate placements keeps the path feasible; at the '
            f'first: {first_failure}')
    return PlacementChoice(best[0], best[1], len(candidates), feasible)
