"""
One run of the closed loop in process: setpoints, controller stack and plant, step by step.

The three pieces that the ROS nodes wrap are built in their own modules, so that the offline
experiment and the node graph compute the same numbers with the same code:

- :class:`~sr4c_contour.core.experiment.setpoints.SetpointGenerator` (the ``trajectory``
  node): time -> setpoint sample;
- :class:`~sr4c_contour.core.experiment.controller_stack.ControllerStack` (the ``controller``
  node): measured q + setpoint -> torques;
- :func:`~sr4c_contour.core.experiment.plant_setup.make_plant` (the ``robot_sim`` node): the
  simulated arm;

from a :class:`~sr4c_contour.core.experiment.run_setup.RunSetup` (path, time law, start pose;
:mod:`~sr4c_contour.core.experiment.run_path`). One control step k at t_k = k / control_hz
is, in this order: measure q (encoder, noise), take the setpoint at t_k, compute the torque,
integrate the plant over one control period. The lockstep node graph runs exactly this
sequence across processes. The setpoints, which do not depend on the loop, are evaluated
:data:`SETPOINT_CHUNK_STEPS` steps at a time, packed as the controller reads them
(:meth:`~sr4c_contour.core.experiment.setpoints.SetpointGenerator.packed_references`; the same
bits as one sample per step, as the trajectory node publishes them). :class:`ContourEvaluator`
measures the true contour error of each step (the offline run and the bag analysis share it):
the loop records the true TCP position of every step and tracks the foot points of the whole
run after it, in step order, in one compiled call per path
(:meth:`~sr4c_contour.core.geometry.foot_point_tracker.FootPointTracker.update_many`; the same
numbers as one update per step, and nothing the controller sees).
"""

import math
from typing import Callable

import numpy as np
from sr4c_contour.core.control.task_space_kernels import REF_POSITION, REF_U
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.core.experiment.run_setup import build_setup, RunSetup
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker, TrackedPoints
from sr4c_contour.core.geometry.projection import project_point
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.step_time import step_times_s

#: Control steps whose setpoints the loop packs in one call (bounds the memory of long runs).
SETPOINT_CHUNK_STEPS = 4096


class ContourEvaluator:
    """True contour error of the actual TCP: to the commanded path and to the exact curve."""

    def __init__(self, setup: RunSetup) -> None:
        """
        Start the foot-point trackers at the start of the path.

        :param setup: the run.
        """
        self.model = RobotModel.from_description(setup.config.robot.description)
        start = setup.commanded_path.derivatives(setup.commanded_path.u_start, 0)[0]
        self.commanded = FootPointTracker(setup.commanded_path, setup.commanded_path.u_start)
        self.exact = None
        if setup.exact_path is not None:
            u0 = project_point(setup.exact_path, start).u
            self.exact = FootPointTracker(setup.exact_path, u0)

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        """
        Return the TCP position for joint positions q.

        :param q: joint positions (6,).
        :return: position (3,), m.
        """
        return self.model.tcp_position(q)

    def tcp_positions(self, q_rows: np.ndarray) -> np.ndarray:
        """
        Return the TCP position of each row of joint positions (:meth:`tcp_position` per row).

        :param q_rows: joint positions (n, 6).
        :return: positions (n, 3), m.
        """
        positions = np.empty((len(q_rows), 3))
        for k, q in enumerate(q_rows):
            positions[k] = self.tcp_position(q)
        return positions

    def track(self, x_actual: np.ndarray) -> 'tuple[TrackedPoints, TrackedPoints | None]':
        """
        Return the foot points of each x on the commanded path and on the exact curve.

        The points are tracked in order (each foot point is the warm start of the next), so
        pass the steps of a run in step order, in one call or in consecutive calls.

        :param x_actual: TCP positions (n, 3), m.
        :return: (on the commanded path, on the exact curve or None without one).
        """
        commanded = self.commanded.update_many(x_actual)
        return commanded, None if self.exact is None else self.exact.update_many(x_actual)

    def errors(self, x_actual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the distances from each x to the commanded path and to the exact curve.

        :param x_actual: TCP positions (n, 3), m, in step order (see :meth:`track`).
        :return: (to commanded path, to exact curve or NaN), (n,) each, m.
        """
        commanded, exact = self.track(x_actual)
        return commanded.distance_m, (np.full(len(commanded.u), math.nan) if exact is None
                                      else exact.distance_m)


def run_closed_loop(config: RunConfig, progress: Callable[[float], None] | None = None,
                    setup: RunSetup | None = None) -> RunRecord:
    """
    Run one closed-loop experiment in process and record it.

    :param config: the run.
    :param progress: called with the fraction done, about every 2 % of the run.
    :param setup: a prebuilt setup (default: built from the config).
    :return: the recorded time series (true TCP position from the simulator's state).
    """
    setup = build_setup(config) if setup is None else setup
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    # The controller starts from its first measurement, as the controller node does.
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    evaluator = ContourEvaluator(setup)
    n, period = setup.n_steps, config.control_period_s
    t = step_times_s(n, period)
    joints = stack.model.nv
    x_desired, q_true = np.empty((n, 3)), np.empty((n, joints))
    u_desired = np.empty(n)
    estimate, eps, tau = np.empty(n), np.empty((n, 3)), np.empty((n, joints))
    report_every = max(1, n // 50)
    for k in range(n):
        if k % SETPOINT_CHUNK_STEPS == 0:
            # The setpoints of the next steps at once (the same bits as one sample per step).
            rows, finite = generator.packed_references(t[k:k + SETPOINT_CHUNK_STEPS],
                                                       setup.tool_rotation)
            x_desired[k:k + len(rows)] = rows[:, REF_POSITION[0]:REF_POSITION[1]]
            u_desired[k:k + len(rows)] = rows[:, REF_U]
        if k:
            q_measured = plant.measure()
        row = k % SETPOINT_CHUNK_STEPS
        if k and finite[row]:
            output = stack.step(q_measured, rows[row])
        else:
            # The first step checks everything (rotation, normal), and a step whose setpoint
            # is not finite goes through the public checks, which say what is wrong.
            output = stack.step(q_measured, generator.sample(t[k]))
        q_true[k] = plant.q
        eps[k] = output.contour_components_m
        estimate[k] = math.hypot(eps[k, 0], eps[k, 1])
        tau[k] = output.tau_nm
        plant.step(output.tau_nm, period)
        if progress is not None and (k % report_every == 0 or k == n - 1):
            progress((k + 1) / n)
    # The true TCP positions after the loop: the same calls, kept out of the step's way.
    x_actual = evaluator.tcp_positions(q_true)
    commanded, exact = evaluator.errors(x_actual)
    return RunRecord(
        label=config.name, path_name=str(config.path.type),
        controller_name=config.controller.type, plant_name=str(config.plant.preset),
        t_s=t, x_desired_m=x_desired, x_actual_m=x_actual, u_desired=u_desired,
        contour_error_commanded_m=commanded,
        contour_error_exact_m=None if setup.exact_path is None else exact,
        contour_estimate_m=estimate, eps_local_m=eps, tau_nm=tau,
        metadata={'config': config.nested(), 'saturated_steps': plant.saturated_steps,
                  'max_condition_number': setup.feasibility.max_condition_number,
                  'path_fit': setup.path_fit})
