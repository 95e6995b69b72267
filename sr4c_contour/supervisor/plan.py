"""
The runs of a graph experiment, planned and checked before the first node starts.

:func:`plan_graph` loads the scenario, selects the runs (``--runs``), builds every run's setup
(which checks the whole path, as the offline experiment does) and refuses an output that
already holds a bag of one of them: a bad scenario or run costs nothing.
:func:`write_parameter_files` then writes each run's ROS parameter file (the text of
``experiment --emit-ros-params``) in this process. This module is the one place where the
supervisor reads a run's configuration.
"""

from dataclasses import dataclass
import pathlib
from typing import Optional

from sr4c_contour.analysis.experiment_cli import default_scenario_path, ros_parameters_text
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import load_scenario, RunConfig
from sr4c_contour.supervisor.graph_nodes import STARTUP_TIMEOUT_S

RUN_TIMEOUT_BASE_S = STARTUP_TIMEOUT_S + 30.0
"""Wall time a run may take beyond RUN_TIMEOUT_PER_SIM_S per second of sim time (s): robot_sim's
start-up timeout (the controller may still be loading its compiled code when robot_sim is
released), plus 30 s."""
RUN_TIMEOUT_PER_SIM_S = 20.0
"""Wall seconds per sim second a run may take (a lockstep at a real-time factor >= 0.05)."""


class PlanError(Sr4cError):
    """The scenario, the run selection or the output directory is refused (exit code 2)."""


@dataclass(frozen=True)
class GraphRun:
    """
    One run of the graph: what the supervisor needs of it, and where its files go.

    :param name: the run's name in the scenario.
    :param n_steps: control steps of the run (step 0 included).
    :param end_time_s: sim time of its last step (s).
    :param control_hz: control rate (steps per sim second).
    :param timeout_s: wall time the run may take from its release to robot_sim's exit (s).
    :param params: its ROS parameter file.
    :param bag: its bag directory.
    :param logs: the directory of its node logs and pid files.
    """

    name: str
    n_steps: int
    end_time_s: float
    control_hz: int
    timeout_s: float
    params: pathlib.Path
    bag: pathlib.Path
    logs: pathlib.Path


@dataclass(frozen=True)
class GraphPlan:
    """
    The checked plan: the scenario file, the runs in order and their configurations.

    :param scenario: the scenario file.
    :param runs: the selected runs, in the scenario's order of ``--runs``.
    :param configs: their configurations (for the parameter files), run name -> config.
    :param out: the output directory.
    """

    scenario: pathlib.Path
    runs: tuple[GraphRun, ...]
    configs: dict[str, RunConfig]
    out: pathlib.Path

    @property
    def sim_time_s(self) -> float:
        """Return the sim time of all runs (s)."""
        return sum(run.end_time_s for run in self.runs)


def run_timeout_s(end_time_s: float, override_s: Optional[float] = None) -> float:
    """
    Return the wall time a run may take from its release to robot_sim's exit.

    :param end_time_s: the run's sim time (s).
    :param override_s: a fixed timeout (``RUN_GRAPH_TIMEOUT_S``), or None.
    :return: seconds.
    """
    if override_s is not None:
        return override_s
    return RUN_TIMEOUT_BASE_S + RUN_TIMEOUT_PER_SIM_S * end_time_s


def selected_names(runs: Optional[str]) -> list[str]:
    """
    Return the run names of a ``--runs`` value.

    :param runs: comma-separated names, or None / '' for every run.
    :return: the names, blanks dropped; empty for every run.
    :raises PlanError: when the value is given but names no run.
    """
    if not runs:
        return []
    names = [name.strip() for name in runs.split(',') if name.strip()]
    if not names:
        raise PlanError(f'--runs {runs!r} names no run')
    return names


def plan_graph(scenario: Optional[str], runs: Optional[str], out: pathlib.Path,
               timeout_override_s: Optional[float] = None) -> GraphPlan:
    """
    Check a scenario and plan its runs for the graph; nothing is written.

    :param scenario: the scenario file, None for the installed paper experiment.
    :param runs: ``--runs`` (comma-separated names), None for every run.
    :param out: the output directory (bags in ``out/bags``, logs in ``out/logs``).
    :param timeout_override_s: a fixed run timeout, or None (see :func:`run_timeout_s`).
    :return: the plan.
    :raises PlanError: for a missing file, a scenario, run or path the core refuses (the
        message is the core's), or a bag directory that exists already.
    """
    path = pathlib.Path(scenario) if scenario else default_scenario_path()
    if scenario and not path.is_file():
        raise PlanError(f"scenario file '{scenario}' does not exist")
    out = out.resolve()
    try:
        loaded = load_scenario(path)
        names = selected_names(runs)
        configs = [loaded.run(name) for name in names] if names else list(loaded.runs)
        for config in configs:
            bag = out / 'bags' / config.name
            if bag.exists():
                raise PlanError(f"bag directory '{bag}' exists already: choose another --out "
                                'or remove it')
        setups = [build_setup(config) for config in configs]
    except (ValueError, OSError) as error:  # every Sr4cError is a ValueError
        raise PlanError(str(error)) from None
    planned = []
    for config, setup in zip(configs, setups):
        bag = out / 'bags' / config.name
        planned.append(GraphRun(
            name=config.name, n_steps=setup.n_steps, end_time_s=setup.end_time_s,
            control_hz=int(config.rates.control_hz),
            timeout_s=run_timeout_s(setup.end_time_s, timeout_override_s),
            params=out / 'params' / f'{config.name}.yaml', bag=bag,
            logs=out / 'logs' / config.name))
    return GraphPlan(path, tuple(planned), {c.name: c for c in configs}, out)


def write_parameter_files(plan: GraphPlan) -> None:
    """
    Write every run's ROS parameter file (what ``experiment --emit-ros-params`` writes).

    :param plan: the plan.
    """
    for run in plan.runs:
        run.params.parent.mkdir(parents=True, exist_ok=True)
        run.params.write_text(ros_parameters_text(plan.configs[run.name]))
