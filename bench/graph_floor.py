"""
The in-process references of the node-graph benchmark: the offline loop and a step's floor.

Measured in the benchmark's own process, in the same invocation as the graph runs, so that
the graph's numbers can be quoted as ratios to them (absolute times on this shared machine
vary by 2-3x from day to day, see /work/shared/TOOLCHAIN.md):

- :func:`offline_rtf`: the real-time factor of ``run_closed_loop`` (the offline experiment, one
  process, no DDS) on the same run configuration the graph runs;
- :func:`step_floor`: per control step, the median wall time of ``ControllerStack.step`` (the
  public, validating call the controller node makes) and of ``SimulatedPlant.step`` (one
  control period of the plant, what robot_sim does per step), timed one call at a time inside
  a closed loop on that run. The lockstep floor of one cycle is one DDS round trip (the
  ping-pong median) plus these two.
"""

import math
import time
from typing import Any, Mapping

import numpy as np
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config, RunConfig
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.sim.step_time import step_time_s


def run_config(params: Mapping[str, Any]) -> RunConfig:
    """
    Return the run configuration of a parameter file's ``/**`` parameters.

    :param params: the ros__parameters (dotted run keys and node parameters).
    :return: the run configuration.
    """
    flat = {key: value for key, value in params.items() if '.' in key}
    return make_run_config(str(params.get('run_name', 'run')), flat)


def offline_rtf(config: RunConfig) -> dict:
    """
    Run the offline experiment once and time it.

    :param config: the run.
    :return: wall and CPU seconds, steps, simulated seconds, RTF (wall) and RTF (CPU).
    """
    setup = build_setup(config)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    run_closed_loop(config, setup=setup)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_s = setup.n_steps * config.control_period_s
    return {'steps': setup.n_steps, 'sim_s': sim_s, 'wall_s': wall, 'cpu_s': cpu,
            'rtf': sim_s / wall, 'rtf_cpu': sim_s / cpu if cpu > 0 else math.nan,
            'us_per_step': wall / setup.n_steps * 1e6}


def step_floor(config: RunConfig, n_steps: int = 2000) -> dict:
    """
    Time the controller step and the plant step one call at a time in a closed loop.

    :param config: the run.
    :param n_steps: steps timed (the first 10 are warm-up and not counted).
    :return: medians and 90th percentiles in us of ``controller_stack_step`` and
        ``plant_step``, and the steps timed.
    """
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q = plant.measure()
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q)
    period = config.control_period_s
    n = min(n_steps, setup.n_steps)
    controller_ns, plant_ns = [], []
    clock = time.perf_counter_ns
    for k in range(n):
        if k:
            q = plant.measure()
        sample = generator.sample(step_time_s(k, period))
        t0 = clock()
        output = stack.step(q, sample)
        t1 = clock()
        plant.step(output.tau_nm, period)
        t2 = clock()
        if k >= 10:
            controller_ns.append(t1 - t0)
            plant_ns.append(t2 - t1)
    out = {'steps_timed': len(controller_ns)}
    for name, values in (('controller_stack_step', controller_ns), ('plant_step', plant_ns)):
        array = np.asarray(values, dtype=float) * 1e-3
        out[f'{name}_us'] = float(np.median(array))
        out[f'{name}_p90_us'] = float(np.percentile(array, 90.0))
    return out
