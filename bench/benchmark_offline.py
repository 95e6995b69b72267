#!/usr/bin/env python3
"""
Offline closed-loop benchmark: real-time factor, per-call costs, scaling with control points.

A script, not a test (see bench/README.md). It starts no ROS node; the discovery range is set
anyway so that every benchmark in the tree runs under the same environment.

Sections (all numbers are medians, with the 90th percentile where it is per call, of this one
invocation; compare invocations only on the same, quiet machine):

- ``rtf``: simulated seconds per wall second of :func:`run_closed_loop` on the default
  scenario's ``nurbs_realistic`` and ``nurbs_ideal`` runs (1 kHz control, 5 kHz plant, true
  contour error to both curves every step), shortened to ``--duration-s`` of the time law.
- ``per_call_us``: NURBS scalar evaluation (point and two derivatives) on the paper's
  lemniscate NURBS, the same through geomdl and through bare scipy (ratios to ours), one
  :class:`FootPointTracker` update along a recorded TCP path, one
  :meth:`ControllerStack.step`, one control period of :meth:`SimulatedPlant.step`.
- ``scaling``: per-step cost of the parts that touch the curve (setpoint, controller,
  projection onto the commanded path) for 316, 3160 and 31600 control points.
- ``floor``: the bare Pinocchio/LAPACK calls one control step cannot avoid, and the real-time
  factor they alone would allow.
"""

import argparse
import dataclasses
import gc
import json
import math
import os
import pathlib
import platform
import sys
import time
from typing import Any, Callable, Sequence

# Before any ROS-aware import (none is expected: the benchmark starts no node).
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import numpy as np  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import pinocchio as pin  # noqa: E402
import scipy  # noqa: E402
from scipy.interpolate import BSpline  # noqa: E402
from scipy.linalg import lapack  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import (  # noqa: E402
    ContourEvaluator, run_closed_loop)
from sr4c_contour.core.experiment.controller_stack import ControllerStack  # noqa: E402
from sr4c_contour.core.experiment.plant_setup import make_plant  # noqa: E402
from sr4c_contour.core.experiment.run_setup import build_setup  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario, RunConfig  # noqa: E402
from sr4c_contour.core.experiment.setpoints import SetpointGenerator  # noqa: E402
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker  # noqa: E402
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs, LemniscateSpec  # noqa: E402

DEFAULT_SCENARIO = REPO / 'config' / 'paper_experiment.yaml'
RTF_RUNS = ('nurbs_realistic', 'nurbs_ideal')
SCALING_POINTS = (316, 3160, 31600)
SCALING_TARGET = 1.5
RTF_TARGET = 10.0
#: Issue 10: the offline loop's wall time per step at most this many times the floor.
FLOOR_RATIO_TARGET = 3.0
FLOOR_PLANTS = {'nurbs_realistic': 'realistic', 'nurbs_ideal': 'ideal'}
#: Calls per batch and batches of the floor timed before each closed-loop repeat.
PAIRED_FLOOR_NUMBER, PAIRED_FLOOR_BATCHES = 100, 10


# ----------------------------------------------------------------------------- timing


def _stats(samples_us: Sequence[float]) -> dict[str, float]:
    """
    Summarise per-call times.

    :param samples_us: per-call times in us.
    :return: median, p90 and the number of samples.
    """
    array = np.asarray(samples_us, dtype=float)
    return {'median_us': float(np.median(array)), 'p90_us': float(np.percentile(array, 90)),
            'samples': int(array.size)}


def time_batches(call: Callable[[Any], Any], inputs: Sequence[Any], number: int,
                 repeat: int, clock: Callable[[], float] = time.perf_counter) -> list[float]:
    """
    Time ``repeat`` batches of ``number`` consecutive calls, timeit-style (gc off).

    The inputs are consumed in order and cyclically, so stateful callees (trackers, filters)
    see the sequence they were recorded from.

    :param call: the callee, one argument.
    :param inputs: its arguments.
    :param number: calls per batch.
    :param repeat: batches.
    :param clock: the clock (default wall time; ``time.process_time`` for CPU time).
    :return: per-call time of each batch, us.
    """
    per_call = []
    index = 0
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeat):
            batch = [inputs[(index + j) % len(inputs)] for j in range(number)]
            index += number
            start = clock()
            for argument in batch:
                call(argument)
            per_call.append((clock() - start) / number * 1e6)
    finally:
        if enabled:
            gc.enable()
    return per_call


# ----------------------------------------------------------------------------- machine


def machine_info() -> dict[str, Any]:
    """
    Describe the machine and the library versions.

    :return: cpu count, affinity, load average, cpu model, versions.
    """
    model = ''
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None
    return {'nproc': os.cpu_count(), 'affinity_cpus': affinity,
            'load_average': list(os.getloadavg()), 'cpu_model': model,
            'python': platform.python_version(), 'numpy': np.__version__,
            'scipy': scipy.__version__, 'pinocchio': pin.__version__}


# ----------------------------------------------------------------------------- sections


def shortened(config: RunConfig, duration_s: float):
    """
    Return the run's setup cut to the first ``duration_s`` of its time law.

    :param config: the run.
    :param duration_s: simulated time to keep, s.
    :return: the setup.
    """
    setup = build_setup(config)
    steps = min(setup.n_steps, int(round(duration_s / config.control_period_s)) + 1)
    return dataclasses.replace(setup, n_steps=steps)


def real_time_factor(config: RunConfig, duration_s: float, repeats: int,
                     floor: 'FloorCalls | None' = None) -> dict[str, Any]:
    """
    Run the closed loop ``repeats`` times and return its real-time factor.

    With ``floor``, the floor of the run's plant is timed right before each repeat
    (:meth:`FloorCalls.time`, :data:`PAIRED_FLOOR_NUMBER` x :data:`PAIRED_FLOOR_BATCHES`
    calls each) and each repeat is divided by its own: this machine switches between two
    speeds about 2x apart for seconds at a time, so a floor timed in another section of the
    invocation may have run at the other speed (it did: 32-74 us within one campaign).

    :param config: the run.
    :param duration_s: simulated time per repeat, s.
    :param repeats: number of runs.
    :param floor: the floor's calls, or None for no paired floor.
    :return: median RTF, per-step wall time and every repeat's RTF; with ``floor`` also the
        floor before each repeat and the median of the per-repeat ratios.
    """
    setup = shortened(config, duration_s)
    simulated_s = setup.n_steps * config.control_period_s
    factors, cpu_factors, floors, ratios = [], [], [], []
    for _ in range(repeats):
        if floor is not None:
            per_step = floor.per_step(floor.time(PAIRED_FLOOR_NUMBER, PAIRED_FLOOR_BATCHES))
            floors.append(per_step[FLOOR_PLANTS[config.name]])
        start, cpu_start = time.perf_counter(), time.process_time()
        run_closed_loop(config, None, setup)
        factors.append(simulated_s / (time.perf_counter() - start))
        cpu_factors.append(simulated_s / (time.process_time() - cpu_start))
        if floor is not None:
            ratios.append(config.control_period_s / factors[-1] * 1e6 / floors[-1])
    median = float(np.median(factors))
    result = {'rtf_median': median, 'wall_us_per_step': config.control_period_s / median * 1e6,
              'rtf_each': factors, 'rtf_cpu_median': float(np.median(cpu_factors)),
              'steps': setup.n_steps, 'simulated_s': simulated_s,
              'plant_hz': config.rates.plant_hz, 'control_hz': config.rates.control_hz}
    if floor is not None:
        result.update(paired_floor_us_each=floors, paired_floor_ratio_each=ratios,
                      paired_floor_ratio_median=float(np.median(ratios)))
    return result


def record_run(config: RunConfig, steps: int) -> dict[str, list]:
    """
    Run the closed loop by hand, keep its inputs for replaying components, time the plant.

    The plant cannot be replayed open loop (recorded torques on a plant that drifted by
    rounding run it into a joint stop), so its steps are timed here, in the loop.

    :param config: the run.
    :param steps: control steps.
    :return: measured q, setpoints, true TCP positions, torque commands and the wall time of
        each plant step (us).
    """
    setup = dataclasses.replace(build_setup(config), n_steps=steps)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    evaluator = ContourEvaluator(setup)
    record: dict[str, list] = {'q_measured': [], 'sample': [], 'x': [], 'tau': [],
                               'plant_step_us': []}
    period = config.control_period_s
    clock = time.perf_counter
    for k in range(steps):
        if k:
            q_measured = plant.measure()
        sample = generator.sample(k * period)
        output = stack.step(q_measured, sample)
        record['q_measured'].append(q_measured)
        record['sample'].append(sample)
        record['x'].append(evaluator.tcp_position(plant.q))
        record['tau'].append(output.tau_nm)
        start = clock()
        plant.step(output.tau_nm, period)
        record['plant_step_us'].append((clock() - start) * 1e6)
    record['setup'] = setup
    return record


def nurbs_evaluators(curve) -> dict[str, Callable[[float], Any]]:
    """
    Build the three evaluators of point + two derivatives compared per call.

    :param curve: the paper's lemniscate NURBS.
    :return: {'ours', 'geomdl', 'scipy'} -> callable of u; geomdl is missing if not installed.
    """
    evaluators: dict[str, Callable[[float], Any]] = {
        'ours': lambda u: curve.derivatives(u, 2)}
    knots, points, weights = curve.knots, curve.control_points, curve.weights
    homogeneous = np.column_stack((points * weights[:, None], weights))
    spline = BSpline(knots, homogeneous, curve.degree, extrapolate=False)

    def bare_scipy(u: float) -> np.ndarray:
        # Value and two derivatives of (w P, w), then the quotient rule (NURBS Book A4.2).
        a0, a1, a2 = spline(u), spline(u, 1), spline(u, 2)
        c0 = a0[:3] / a0[3]
        c1 = (a1[:3] - a1[3] * c0) / a0[3]
        c2 = (a2[:3] - 2.0 * a1[3] * c1 - a2[3] * c0) / a0[3]
        return np.array([c0, c1, c2])

    evaluators['scipy'] = bare_scipy
    try:
        from geomdl import NURBS
    except ImportError:
        return evaluators
    geomdl_curve = NURBS.Curve()
    geomdl_curve.degree = curve.degree
    geomdl_curve.ctrlpts = points.tolist()
    geomdl_curve.weights = weights.tolist()
    geomdl_curve.knotvector = knots.tolist()
    evaluators['geomdl'] = lambda u: geomdl_curve.derivatives(u, 2)
    return evaluators


def per_call_section(scenario, record: dict[str, list], ideal_record: dict[str, list],
                     number: int, repeat: int) -> dict[str, Any]:
    """
    Time single components per call.

    :param scenario: the loaded default scenario.
    :param record: a recorded nurbs_realistic run (:func:`record_run`).
    :param ideal_record: a recorded nurbs_ideal run (for its plant steps).
    :param number: calls per batch for the cheap callees.
    :param repeat: batches.
    :return: per-call statistics and the ratios of geomdl and scipy to ours.
    """
    result: dict[str, Any] = {}
    curve = lemniscate_nurbs(LemniscateSpec())
    rng = np.random.default_rng(0)
    u_values = rng.uniform(0.0, 1.0, 4096).tolist()
    evaluators = nurbs_evaluators(curve)
    check = np.asarray(curve.derivatives(0.3141, 2))
    for name, evaluate in evaluators.items():
        # Same curve, same numbers: a benchmark of a wrong evaluation would be meaningless.
        np.testing.assert_allclose(np.asarray(evaluate(0.3141), dtype=float), check,
                                   rtol=1e-9, atol=1e-12 * float(np.abs(check).max()))
        result[f'nurbs_eval_{name}'] = _stats(time_batches(evaluate, u_values, number, repeat))
    ours = result['nurbs_eval_ours']['median_us']
    ratios = {name: result[f'nurbs_eval_{name}']['median_us'] / ours
              for name in evaluators if name != 'ours'}

    setup = record['setup']
    tracker = FootPointTracker(setup.commanded_path, setup.commanded_path.u_start)
    points = record['x']
    result['foot_point_update'] = _stats(time_batches(tracker.update, points, 1,
                                                      len(points)))
    if setup.exact_path is not None:
        tracker = FootPointTracker(setup.exact_path, 0.0)
        result['foot_point_update_exact_lemniscate'] = _stats(
            time_batches(tracker.update, points, 1, len(points)))

    config = scenario.run('nurbs_realistic')
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, record['q_measured'][0])
    pairs = list(zip(record['q_measured'], record['sample']))
    result['controller_stack_step'] = _stats(
        time_batches(lambda pair: stack.step(*pair), pairs, 1, len(pairs)))

    result['plant_step_ideal'] = _stats(ideal_record['plant_step_us'])
    result['plant_step_realistic'] = _stats(record['plant_step_us'])
    result['plant_substeps_per_step'] = config.plant_substeps
    return {'per_call_us': result, 'ratios_to_ours': ratios}


def scaling_section(config: RunConfig, steps: int) -> dict[str, Any]:
    """
    Time setpoint, controller and projection per step for several control-point counts.

    :param config: the run (its plant only drives the loop; it is not timed).
    :param steps: control steps per count.
    :return: per count the median per-step costs, and the ratio last / first of their sum.
    """
    rows = {}
    for n_points in SCALING_POINTS:
        run = config.with_values(path__n_points=n_points)
        setup = dataclasses.replace(build_setup(run), n_steps=steps)
        generator = SetpointGenerator(setup.commanded_path, setup.time_law)
        plant = make_plant(run, setup.q0)
        q_measured = plant.measure()
        stack = ControllerStack(run, setup.commanded_path, setup.tool_rotation,
                                setup.plane_normal, q_measured)
        tracker = FootPointTracker(setup.commanded_path, setup.commanded_path.u_start)
        evaluator = ContourEvaluator(setup)
        period = run.control_period_s
        costs = np.empty((steps, 3))
        clock = time.perf_counter
        for k in range(steps):
            if k:
                q_measured = plant.measure()
            t0 = clock()
            sample = generator.sample(k * period)
            t1 = clock()
            output = stack.step(q_measured, sample)
            t2 = clock()
            x = evaluator.tcp_position(plant.q)
            t3 = clock()
            tracker.update(x)
            t4 = clock()
            costs[k] = (t1 - t0, t2 - t1, t4 - t3)
            plant.step(output.tau_nm, period)
        median = np.median(costs, axis=0) * 1e6
        rows[str(n_points)] = {'setpoint_us': float(median[0]),
                               'controller_us': float(median[1]),
                               'projection_us': float(median[2]),
                               'total_us': float(np.median(costs.sum(axis=1)) * 1e6)}
    first, last = rows[str(SCALING_POINTS[0])], rows[str(SCALING_POINTS[-1])]
    return {'steps': steps, 'rows': rows, 'ratio_last_first': last['total_us'] / first['total_us'],
            'target': SCALING_TARGET}


class FloorCalls:
    """
    The bare library calls of one control step, the cost no Python code can remove.

    Per step: the plant's dynamics per substep (ABA for the ideal plant; CRBA, non-linear
    effects and a Cholesky solve for the realistic one) and one integrate; the controller's
    Pinocchio calls (``computeAllTerms`` at (q, v): kinematics with velocities, joint
    Jacobians, M and h; the TCP frame placement, Jacobian, velocity and classical
    acceleration; its SVD, log3 and M a + h are compiled code of the package since the step
    kernels, not library calls); the evaluator's frame placement.

    :param config: the run (for the substep count).
    :param record: a recorded run (states for the calls).
    """

    def __init__(self, config: RunConfig, record: dict[str, list]) -> None:
        """Build the model and the calls on the recorded states."""
        model = pin.buildModelFromXML(build_setup_model_xml())
        data = model.createData()
        frame = model.getFrameId('tcp')
        self.q_values = [np.asarray(q, dtype=float) for q in record['q_measured']]
        v = np.full(6, 0.1)
        tau = np.asarray(record['tau'][0], dtype=float)
        dt = 1.0 / config.rates.plant_hz
        matrix = np.eye(6) * 2.0
        rhs = np.ones(6)

        def controller_calls(q):
            # What TaskSpaceController.compute asks Pinocchio for (the rest is its kernel).
            pin.computeAllTerms(model, data, q, v)
            pin.updateFramePlacement(model, data, frame)
            pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
            pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
            pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)

        self.calls = {
            'aba': lambda q: pin.aba(model, data, q, v, tau),
            'crba': lambda q: pin.crba(model, data, q),
            'nonLinearEffects': lambda q: pin.nonLinearEffects(model, data, q, v),
            'dposv_6x6': lambda q: lapack.dposv(matrix, rhs),
            'integrate': lambda q: pin.integrate(model, q, v * dt),
            'framesForwardKinematics': lambda q: pin.framesForwardKinematics(model, data, q),
            'controller_pinocchio_calls': controller_calls,
        }
        self.substeps = config.plant_substeps

    def time(self, number: int, batches: int, clock: Callable[[], float] = time.perf_counter
             ) -> dict[str, float]:
        """
        Time every call.

        :param number: calls per batch.
        :param batches: batches.
        :param clock: the clock (``time.process_time`` for CPU time).
        :return: name -> median us per call.
        """
        return {name: _stats(time_batches(call, self.q_values, number, batches,
                                          clock))['median_us']
                for name, call in self.calls.items()}

    def per_step(self, per_call: dict[str, float]) -> dict[str, float]:
        """
        Return the floor of one control step of each plant from per-call times.

        :param per_call: name -> us per call (:meth:`time`).
        :return: {'ideal': us, 'realistic': us}.
        """
        common = per_call['controller_pinocchio_calls'] + per_call['framesForwardKinematics']
        return {'ideal': self.substeps * (per_call['aba'] + per_call['integrate']) + common,
                'realistic': self.substeps * (per_call['crba'] + per_call['nonLinearEffects']
                                              + per_call['dposv_6x6'] + per_call['integrate'])
                + common}


def floor_section(floor_calls: FloorCalls, config: RunConfig, number: int,
                  repeat: int) -> dict[str, Any]:
    """
    Time the floor's calls (:class:`FloorCalls`) in wall and in process CPU time.

    :param floor_calls: the calls.
    :param config: the run (for the control period).
    :param number: calls per batch.
    :param repeat: batches.
    :return: per-call medians, the floor per step of each plant and the RTF bound it implies.
    """
    medians = floor_calls.time(number, repeat)
    # The same calls in process CPU time, the floor that the loop's CPU time is compared with.
    cpu = floor_calls.time(number, repeat, time.process_time)
    floor, floor_cpu = floor_calls.per_step(medians), floor_calls.per_step(cpu)
    period_us = config.control_period_s * 1e6
    return {'per_call_median_us': medians, 'per_call_cpu_median_us': cpu,
            'floor_us_per_step': floor, 'floor_cpu_us_per_step': floor_cpu,
            'rtf_bound': {name: period_us / value for name, value in floor.items()}}


def build_setup_model_xml() -> str:
    """
    Return the URDF of the robot model the package uses.

    :return: URDF text.
    """
    from sr4c_contour.core.robot.urdf import generate_urdf
    return generate_urdf()


# ----------------------------------------------------------------------------- report


def print_report(results: dict[str, Any], stream=sys.stdout) -> None:
    """
    Print the results as tables.

    :param results: the benchmark results.
    :param stream: where to print.
    """
    machine = results['machine']
    print(f"machine: {machine['nproc']} CPUs ({machine['affinity_cpus']} usable), "
          f"{machine['cpu_model']}", file=stream)
    print(f"load average at start {machine['load_average']}, at end "
          f"{results['load_average_end']}", file=stream)
    print(f"python {machine['python']}, numpy {machine['numpy']}, scipy {machine['scipy']}, "
          f"pinocchio {machine['pinocchio']}", file=stream)
    print('All numbers are medians (p90 where given) of this one run of the script.\n',
          file=stream)
    if 'rtf' in results:
        print('Real-time factor (simulated s per wall s), run_closed_loop', file=stream)
        print(f"{'run':<18}{'steps':>7}{'RTF':>8}{'us/step':>10}{'RTF(cpu)':>10}  each (wall)",
              file=stream)
        for name, row in results['rtf'].items():
            each = ' '.join(f'{x:.2f}' for x in row['rtf_each'])
            print(f"{name:<18}{row['steps']:>7}{row['rtf_median']:>8.2f}"
                  f"{row['wall_us_per_step']:>10.0f}{row['rtf_cpu_median']:>10.2f}  {each}",
                  file=stream)
        print(f'(target RTF >= {RTF_TARGET:g}; RTF(cpu) counts process CPU time only, less '
              'sensitive to other load)\n', file=stream)
    if 'per_call' in results:
        print('Per call, us', file=stream)
        print(f"{'call':<38}{'median':>9}{'p90':>9}", file=stream)
        for name, row in results['per_call']['per_call_us'].items():
            if isinstance(row, dict):
                print(f"{name:<38}{row['median_us']:>9.2f}{row['p90_us']:>9.2f}", file=stream)
        for name, ratio in results['per_call']['ratios_to_ours'].items():
            print(f'NURBS evaluation, {name} / ours: {ratio:.1f}x', file=stream)
        print(file=stream)
    if 'scaling' in results:
        scaling = results['scaling']
        print(f"Per control step vs control points (median of {scaling['steps']} steps), us",
              file=stream)
        print(f"{'points':>7}{'setpoint':>10}{'controller':>12}{'projection':>12}{'sum':>9}",
              file=stream)
        for n_points, row in scaling['rows'].items():
            print(f"{n_points:>7}{row['setpoint_us']:>10.1f}{row['controller_us']:>12.1f}"
                  f"{row['projection_us']:>12.1f}{row['total_us']:>9.1f}", file=stream)
        print(f'ratio {SCALING_POINTS[-1]} / {SCALING_POINTS[0]}: '
              f"{scaling['ratio_last_first']:.2f} (target <= {SCALING_TARGET:g})\n",
              file=stream)
    if 'floor' in results:
        floor = results['floor']
        print('Floor: bare library calls of one control step', file=stream)
        for name, value in floor['per_call_median_us'].items():
            print(f'  {name:<30}{value:>8.2f} us', file=stream)
        for plant in ('ideal', 'realistic'):
            print(f"  {plant} plant: >= {floor['floor_us_per_step'][plant]:.0f} us per step, "
                  f"RTF <= {floor['rtf_bound'][plant]:.1f} (CPU time: "
                  f"{floor.get('floor_cpu_us_per_step', {}).get(plant, math.nan):.0f} us)",
                  file=stream)
    for name, (wall, cpu) in floor_ratios(results).items():
        print(f'{name}: per step / floor = {wall:.2f} wall, {cpu:.2f} CPU time (target <= '
              f'{FLOOR_RATIO_TARGET:g})', file=stream)
    for name, row in results.get('rtf', {}).items():
        if 'paired_floor_ratio_median' in row:
            each = ' '.join(f'{x:.2f}' for x in row['paired_floor_ratio_each'])
            print(f'{name}: per step / floor timed before each repeat = '
                  f"{row['paired_floor_ratio_median']:.2f} (median; each: {each})", file=stream)


def cpu_us_per_step(row: dict[str, Any]) -> float:
    """
    Return the process CPU time per control step of a closed-loop run.

    :param row: one run of the rtf section.
    :return: us per step, from the run's CPU-time real-time factor.
    """
    return row['simulated_s'] / row['steps'] / row['rtf_cpu_median'] * 1e6


def floor_ratios(results: dict[str, Any]) -> dict[str, float]:
    """
    Return, per closed-loop run, its wall time per step over the floor of its plant.

    :param results: the benchmark results (needs the rtf and floor sections).
    :return: run name -> (wall time, process CPU time) per step over the floor (empty without
        both sections). On a loaded machine the CPU-time ratio is the one to read.
    """
    if 'rtf' not in results or 'floor' not in results:
        return {}
    floor = results['floor']['floor_us_per_step']
    # Older result files have no CPU-time floor: compare with the wall-time one there.
    floor_cpu = results['floor'].get('floor_cpu_us_per_step', floor)
    ratios = {}
    for name, row in results['rtf'].items():
        if name in FLOOR_PLANTS:
            plant = FLOOR_PLANTS[name]
            ratios[name] = (row['wall_us_per_step'] / floor[plant],
                            cpu_us_per_step(row) / floor_cpu[plant])
    return ratios


def headline(results: dict[str, Any]) -> dict[str, float]:
    """
    Return the numbers worth comparing between two runs, by name.

    :param results: the benchmark results (or a JSON file's content).
    :return: flat mapping name -> value.
    """
    out: dict[str, float] = {}
    for name, row in results.get('rtf', {}).items():
        out[f'RTF {name}'] = row['rtf_median']
        if 'rtf_cpu_median' in row:
            out[f'RTF(cpu) {name}'] = row['rtf_cpu_median']
    per_call = results.get('per_call', {})
    for name, row in per_call.get('per_call_us', {}).items():
        if isinstance(row, dict):
            out[f'{name} median us'] = row['median_us']
    for name, ratio in per_call.get('ratios_to_ours', {}).items():
        out[f'NURBS {name} / ours'] = ratio
    for name, (wall, cpu) in floor_ratios(results).items():
        out[f'{name} per step / floor (wall)'] = wall
        out[f'{name} per step / floor (CPU)'] = cpu
    scaling = results.get('scaling')
    if scaling:
        for n_points, row in scaling['rows'].items():
            out[f'curve parts per step, {n_points} points, us'] = row['total_us']
        out['scaling ratio last / first'] = scaling['ratio_last_first']
    return out


def print_comparison(baseline: dict[str, Any], results: dict[str, Any], stream=sys.stdout
                     ) -> None:
    """
    Print a baseline run's headline numbers next to this run's.

    :param baseline: results of an earlier run (its JSON).
    :param results: this run's results.
    :param stream: where to print.
    """
    before, after = headline(baseline), headline(results)
    print(f"\n{'':<46}{'baseline':>10}{'now':>10}{'now/base':>10}", file=stream)
    for name in before:
        if name in after and before[name]:
            print(f'{name:<46}{before[name]:>10.2f}{after[name]:>10.2f}'
                  f'{after[name] / before[name]:>10.2f}', file=stream)


def main(argv: Sequence[str] | None = None) -> int:
    """
    Run the benchmark.

    :param argv: command line (default: sys.argv[1:]).
    :return: exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', type=pathlib.Path, default=DEFAULT_SCENARIO)
    parser.add_argument('--json', type=pathlib.Path, help='write the results here')
    parser.add_argument('--compare', type=pathlib.Path,
                        help='JSON of an earlier run to print side by side with this one')
    parser.add_argument('--duration-s', type=float, default=3.0,
                        help='simulated time per closed-loop repeat (default 3 s)')
    parser.add_argument('--repeats', type=int, default=5,
                        help='closed-loop repeats per run (default 5)')
    parser.add_argument('--number', type=int, default=200,
                        help='calls per timing batch of the cheap calls (default 200)')
    parser.add_argument('--batches', type=int, default=50,
                        help='timing batches of the cheap calls (default 50)')
    parser.add_argument('--record-steps', type=int, default=2000,
                        help='recorded control steps replayed per call (default 2000)')
    parser.add_argument('--scaling-steps', type=int, default=2000,
                        help='control steps per control-point count (default 2000)')
    parser.add_argument('--only', nargs='+', choices=('rtf', 'per_call', 'scaling', 'floor'),
                        help='run only these sections')
    args = parser.parse_args(argv)
    sections = set(args.only or ('rtf', 'per_call', 'scaling', 'floor'))
    scenario = load_scenario(args.scenario)
    results: dict[str, Any] = {'machine': machine_info(), 'sections': sorted(sections),
                               'arguments': {k: str(v) for k, v in vars(args).items()}}
    record = floor_calls = None
    if sections & {'per_call', 'floor'}:
        record = record_run(scenario.run('nurbs_realistic'), args.record_steps)
    if 'floor' in sections:
        floor_calls = FloorCalls(scenario.run('nurbs_realistic'), record)
    if 'rtf' in sections:
        results['rtf'] = {name: real_time_factor(scenario.run(name), args.duration_s,
                                                 args.repeats, floor_calls)
                          for name in RTF_RUNS}
    if 'per_call' in sections:
        ideal_record = record_run(scenario.run('nurbs_ideal'), args.record_steps)
        results['per_call'] = per_call_section(scenario, record, ideal_record, args.number,
                                               args.batches)
    if 'scaling' in sections:
        results['scaling'] = scaling_section(scenario.run('nurbs_ideal'), args.scaling_steps)
    if 'floor' in sections:
        results['floor'] = floor_section(floor_calls, scenario.run('nurbs_realistic'),
                                         args.number, args.batches)
    results['load_average_end'] = list(os.getloadavg())
    print_report(results)
    if args.compare is not None:
        print_comparison(json.loads(args.compare.read_text()), results)
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2, default=float) + '\n')
        print(f'\nwrote {args.json}')
    return 0 if all(math.isfinite(x) for x in _numbers(results)) else 1


def _numbers(tree: Any):
    """Yield every float in a nested result (a NaN means a broken measurement)."""
    if isinstance(tree, dict):
        for value in tree.values():
            yield from _numbers(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from _numbers(value)
    elif isinstance(tree, float):
        yield tree


if __name__ == '__main__':
    sys.exit(main())
