"""
Everything a run needs before its first step: path, time law, geometry, start pose, feasibility.

:func:`build_setup` checks the whole path once (inverse kinematics along it, the conditioning
of the Jacobian, joint limits), as the trajectory node does before it publishes anything;
:func:`plan_run` builds only what robot_sim needs (the start pose, bit for bit the checked
setup's).
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_path import (
    build_time_law, definition_points, lemniscate_spec, path_definition, path_from_definition)
from sr4c_contour.core.experiment.run_sections import PathType
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.lemniscate import exact_lemniscate
from sr4c_contour.core.geometry.plane_normal import plane_normal_of
from sr4c_contour.core.geometry.time_law import TimeLaw
from sr4c_contour.core.robot.inverse_kinematics import InverseKinematicsError, solve_ik
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import (
    check_path_feasibility, FeasibilityReport, PathInfeasibleError)
from sr4c_contour.core.robot.tool_orientation import tool_orientation


FEASIBILITY_SAMPLES = 1000


@dataclass(frozen=True)
class RunPlan:
    """Everything a run needs that does not change while it runs, before the path check."""

    config: RunConfig
    definition: Mapping[str, Any]
    commanded_path: ParametricCurve
    exact_path: ParametricCurve | None
    time_law: TimeLaw
    tool_rotation: np.ndarray
    plane_normal: np.ndarray | None
    q0: np.ndarray
    n_steps: int

    @property
    def end_time_s(self) -> float:
        """Return the time of the last control step, s."""
        return (self.n_steps - 1) * self.config.control_period_s


@dataclass(frozen=True)
class RunSetup(RunPlan):
    """A :class:`RunPlan` whose whole path passed the feasibility check."""

    feasibility: FeasibilityReport


def reference_geometry(config: RunConfig, definition: Mapping[str, Any]
                       ) -> tuple[ParametricCurve, np.ndarray, np.ndarray | None]:
    """
    Return what the controller needs of the path: the curve, tool orientation, plane normal.

    :param config: the run (tool.pitch_deg).
    :param definition: the path definition.
    :return: (commanded path, desired tool rotation, unit plane normal or None if not planar).
    """
    curve = path_from_definition(definition)
    rotation = tool_orientation(math.radians(config.tool.pitch_deg))
    # plane_normal_of fixes the sign (largest component positive), so every path of a
    # scenario gets the same binormal.
    normal = plane_normal_of(definition_points(definition))
    return curve, rotation, normal


def _plan(config: RunConfig, definition: Mapping[str, Any] | None,
          check: bool) -> RunPlan | RunSetup:
    definition = path_definition(config) if definition is None else definition
    curve, rotation, normal = reference_geometry(config, definition)
    exact = (None if config.path.type is PathType.FILE
             else exact_lemniscate(lemniscate_spec(config)))
    law = build_time_law(config, curve)
    model = RobotModel()
    times = np.linspace(0.0, law.duration_s, FEASIBILITY_SAMPLES)
    u = law.evaluate(times).u
    positions = curve.derivatives(u, 0)[0]
    seed = np.asarray(config.tool.ik_seed_rad)
    period = config.control_period_s
    n_steps = int(round((law.duration_s + config.time_law.settle_s) / period)) + 1
    report = None
    try:
        if check:
            report = check_path_feasibility(model, positions, rotation, seed, parameters=u)
            first = report.q[0]
        else:
            # the solve check_path_feasibility starts the path with (same arguments), so q0
            # is the same whether or not the whole path is checked
            first = solve_ik(model, positions[0], rotation, seed, joint_limits='ignore').q
        q0 = solve_ik(model, positions[0], rotation, first).q
    except InverseKinematicsError as error:
        raise PathInfeasibleError(
            f'the start point of the path {np.round(positions[0] * 1e3, 3).tolist()} mm has no '
            f'joint solution within the limits: {error}', index=0, parameter=float(u[0]),
            point_m=positions[0], reason=error.reason, offending_indices=[0]) from error
    if check:
        return RunSetup(config, definition, curve, exact, law, rotation, normal, q0, n_steps,
                        report)
    return RunPlan(config, definition, curve, exact, law, rotation, normal, q0, n_steps)


def plan_run(config: RunConfig, definition: Mapping[str, Any] | None = None) -> RunPlan:
    """
    Build the path, time law, start configuration and step count, without the path check.

    For the simulator, which needs q0 and the number of steps: the whole path is checked once,
    by whoever publishes it (:func:`build_setup`: the trajectory node, the offline run). q0 is
    bit for bit the one :func:`build_setup` returns.

    :param config: the run.
    :param definition: a path definition to use instead of the one the config describes.
    :return: the plan.
    :raises PathInfeasibleError: when the start point has no inverse kinematics solution, or
        none within the joint limits (the message says which).
    """
    return _plan(config, definition, check=False)


def build_setup(config: RunConfig, definition: Mapping[str, Any] | None = None) -> RunSetup:
    """
    Build the path, time law, start configuration and check the whole path before any motion.

    :param config: the run.
    :param definition: a path definition to use instead of the one the config describes (the
        analysis rebuilds a recorded run from it).
    :return: the setup.
    :raises PathInfeasibleError: when the path leaves the workspace, passes a joint limit or
        comes too close to a singularity (the message says where and why).
    """
    return _plan(config, definition, check=True)
