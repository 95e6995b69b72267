"""
Turn a bag recorded by error_logger into the :class:`RunRecord` the offline experiment makes.

The bag alone defines the run: ``experiment_config`` (YAML, see
:func:`sr4c_contour.ros.conversions.experiment_config_yaml`)
gives the run configuration and ``path_definition`` the exact commanded curve, from which
:func:`sr4c_contour.core.experiment.run_setup.build_setup` rebuilds the time law, the exact
lemniscate
and the number of steps. Each control step k is then assembled from the messages stamped
t_k = k / rates.control_hz, in the same way
:func:`~sr4c_contour.core.experiment.closed_loop.run_closed_loop`
fills its arrays:

- ``x_actual`` = forward kinematics of ``sim/true_joint_states`` (the simulator's truth, not the
  controller's measurement or estimate);
- ``x_desired`` and ``u`` from ``setpoint`` (windows of many points published ahead: each
  point is the setpoint of header.stamp + time_from_start; a one-point message is a window of
  one);
- the true contour errors, to the commanded path and to the exact lemniscate, recomputed here
  with the same :class:`~sr4c_contour.core.experiment.closed_loop.ContourEvaluator` (foot-point
  trackers
  fed with every recorded truth sample in step order, as offline); the controller's own
  estimate is never trusted for them;
- ``contour_estimate`` = hypot(eps_b, eps_n) of ``contour_error_local`` and ``eps_local``;
- ``tau`` from ``joint_effort_command``.

A step is *complete* when all four per-step topics have it. Steps that one topic has and another
lacks are counted and reported per topic (:attr:`BagRun.missing_steps`), never dropped
silently; the record holds the complete steps only. A bag that ends before the last step of the
run (robot_sim killed, or the run stopped) is analysed up to its last complete step and says
so in :attr:`BagRun.notes`.
"""

from dataclasses import dataclass, field
import functools
import math
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from sr4c_contour.analysis.bag_reader import bag_topics, BagPath, read_bag
from sr4c_contour.analysis.bag_steps import (convert_messages, effort_entries, position_entries,
                                             STEP_CONVERTERS, STEP_TOPICS, StepTable)
from sr4c_contour.analysis.bag_verdict import (command_notes, keep_commander, robot_sim_values,
                                               verdict)
from sr4c_contour.analysis.errors import BagRecordError
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.closed_loop import ContourEvaluator
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_path import path_from_definition
from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.core.experiment.run_setup import build_setup, RunSetup
from sr4c_contour.core.sim.step_time import step_time_s
from sr4c_contour.ros import conversions
from sr4c_contour.ros.conversions import MessageError
from sr4c_contour.ros.topics import (CONTOUR_ERROR_LOCAL, DIAGNOSTICS, EXPERIMENT_CONFIG,
                                     JOINT_EFFORT_COMMAND, PATH_DEFINITION, SETPOINT,
                                     TRUE_JOINT_STATES)

MAX_LISTED_STEPS = 8
"""How many step indices a note lists before it abbreviates."""


@dataclass(frozen=True)
class BagRun:
    """
    What :func:`record_from_bag` found in a bag besides the record.

    :param bag_dir: the bag directory.
    :param config: the run configuration from ``experiment_config``.
    :param setup: the run setup rebuilt from the config and the recorded path definition.
    :param n_steps_expected: steps the run has (``setup.n_steps``).
    :param steps: indices of the complete steps, which the record holds, ascending.
    :param missing_steps: per-step topic (resolved name) -> indices of the steps in
        [0, last step any per-step topic has] that this topic lacks; empty tuples for a
        complete recording.
    :param duplicate_messages: per-step topic -> number of repeated stamps (robot_sim
        re-publishes step 0 while it waits for the graph to start; those repeats are
        identical, and the first one is used).
    :param conflicting_steps: per-step topic -> indices of steps whose repeated messages differ.
    :param off_grid_messages: per-step topic -> number of messages whose stamp is not a control
        instant k / control_hz (ignored).
    :param truncated: True when the last complete step is before the run's last step.
    :param diagnostics: last status of every diagnostics source in the bag, by status name:
        ``{'level': int, 'message': str, 'values': {key: value}}``.
    :param notes: human-readable remarks (truncation, missing steps, conflicts).
    :param not_a_result: why the run is not a result (:mod:`sr4c_contour.analysis.bag_verdict`);
        empty for a result.
    :param command_origins: the commands' origins (frame_id -> count).
    """

    bag_dir: Path
    config: RunConfig
    setup: RunSetup
    n_steps_expected: int
    steps: tuple[int, ...]
    missing_steps: Mapping[str, tuple[int, ...]]
    duplicate_messages: Mapping[str, int]
    conflicting_steps: Mapping[str, tuple[int, ...]]
    off_grid_messages: Mapping[str, int]
    truncated: bool
    diagnostics: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    not_a_result: tuple[str, ...] = ()
    command_origins: Mapping[str, int] = field(default_factory=dict)

    @property
    def last_step(self) -> int:
        """Return the index of the last complete step."""
        return self.steps[-1]

    @property
    def complete(self) -> bool:
        """Tell whether every step of the run is in the bag on every per-step topic."""
        return len(self.steps) == self.n_steps_expected

    @property
    def graph_diagnostics(self) -> dict[str, Mapping[str, Any]]:
        """Return the last diagnostics of robot_sim (status names containing 'robot_sim')."""
        return {name: status for name, status in self.diagnostics.items()
                if 'robot_sim' in name}


def parse_experiment_config(text: str) -> RunConfig:
    """
    Rebuild the run configuration from an ``experiment_config`` message.

    :param text: the message data (see
        :func:`sr4c_contour.ros.conversions.parse_experiment_config`).
    :return: the validated configuration.
    :raises BagRecordError: if the text is not a run entry or a setting is invalid.
    """
    try:
        return conversions.parse_experiment_config(text)
    except MessageError as error:
        raise BagRecordError(str(error)) from None


def resolve_topic(namespace: str, name: str) -> str:
    """Return a contract topic's name resolved under the graph's namespace."""
    return name if name.startswith('/') else namespace.rstrip('/') + '/' + name


def _format_steps(steps: Sequence[int]) -> str:
    shown = ', '.join(str(k) for k in steps[:MAX_LISTED_STEPS])
    return shown + (f', ... ({len(steps)} in all)' if len(steps) > MAX_LISTED_STEPS else '')


def namespaces_of(bag: Path, name: str) -> list[str]:
    """
    Return the namespaces under which a bag holds a contract topic.

    :param bag: the bag directory.
    :param name: the topic's contract (unresolved) name, e.g. 'experiment_config'.
    :return: e.g. ['/arm1'] for a bag with /arm1/experiment_config; '/' for the root.
    """
    suffix = '/' + name
    return sorted(topic[:-len(suffix)] or '/' for topic in bag_topics(bag)
                  if topic.endswith(suffix))


def latched_text(data: Mapping[str, list], topic: str, bag: Path) -> str:
    """Return the last message of a latched String topic, or refuse naming the topic."""
    messages = data.get(topic)
    if not messages:
        state = 'is not in the bag' if messages is None else 'has no message'
        found = namespaces_of(bag, topic.rsplit('/', 1)[-1]) if messages is None else []
        if found:
            raise BagRecordError(
                f'bag {str(bag)!r}: topic {topic} {state}, but '
                + ', '.join(f'{ns.rstrip("/")}/{topic.rsplit("/", 1)[-1]}' for ns in found)
                + f' is: the graph ran under namespace {", ".join(found)}; give --namespace '
                f'{found[0]}')
        raise BagRecordError(
            f'bag {str(bag)!r}: topic {topic} {state}; a run record needs experiment_config '
            'and path_definition (latched, published by the trajectory node or the launcher '
            'before the run); topics in the bag: ' + (', '.join(sorted(data)) or 'none'))
    return str(messages[-1][1].data)


def last_diagnostics(messages: list) -> dict[str, dict[str, Any]]:
    """
    Return the last status of every diagnostics source.

    :param messages: [(t_ns, DiagnosticArray), ...] from either bag reader.
    :return: status name -> {'level': int, 'message': str, 'values': {key: value}}.
    """
    statuses: dict[str, dict[str, Any]] = {}
    for _, array in messages:
        statuses.update(conversions.diagnostics_values(array))
    return statuses


def _saturated_steps(sim: Mapping[str, str]) -> Optional[int]:
    """Return robot_sim's count of torque-saturated steps if its diagnostics report one."""
    try:
        return int(sim.get('saturated_steps', sim.get('saturated')))
    except (TypeError, ValueError):
        return None


def record_from_bag(bag_dir: BagPath, *, namespace: str = '/') -> tuple[RunRecord, BagRun]:
    """
    Read a bag of one run and rebuild its record the way the offline experiment records it.

    :param bag_dir: the bag directory (rosbag2, as error_logger writes it).
    :param namespace: namespace the graph ran in (topic names resolve under it).
    :return: (the record of the complete steps, what else the bag said).
    :raises BagError: for a missing or unfinished bag directory.
    :raises BagRecordError: without experiment_config or path_definition, with an invalid
        configuration or path definition, malformed messages, or fewer than two complete steps.
    """
    bag = Path(bag_dir)
    names = {topic: resolve_topic(namespace, topic) for topic in
             (EXPERIMENT_CONFIG, PATH_DEFINITION, DIAGNOSTICS, *STEP_TOPICS)}
    data = read_bag(bag, names.values())
    config = parse_experiment_config(latched_text(data, names[EXPERIMENT_CONFIG], bag))
    diagnostics = last_diagnostics(data.get(names[DIAGNOSTICS], []))
    sim = robot_sim_values(diagnostics)
    origins, commander = keep_commander(data, names[JOINT_EFFORT_COMMAND], sim)
    definition_text = latched_text(data, names[PATH_DEFINITION], bag)
    try:
        definition = conversions.parse_path_definition(definition_text)
        path_from_definition(definition)
    except Sr4cError as error:
        raise BagRecordError(f'bag {str(bag)!r}: path_definition is not a valid path '
                             f'definition: {error}') from None
    setup = build_setup(config, definition)
    control_hz = config.rates.control_hz

    tables = {}
    for topic in STEP_TOPICS:
        table = StepTable(names[topic], control_hz)
        convert = STEP_CONVERTERS[topic]
        if convert in (position_entries, effort_entries):  # the run's arm's joints
            convert = functools.partial(convert, names=config.robot.joint_names)
        convert_messages(table, data.get(names[topic], []), convert)
        tables[topic] = table

    seen = set().union(*(t.values for t in tables.values()))
    seen = {k for k in seen if k < setup.n_steps}
    beyond = {topic: sum(1 for k in t.values if k >= setup.n_steps)
              for topic, t in tables.items()}
    complete = sorted(set.intersection(*(set(t.values) for t in tables.values()))
                      & set(range(setup.n_steps)))
    if len(complete) < 2:
        counts = ', '.join(f'{names[t]}: {len(tables[t].values)}' for t in STEP_TOPICS)
        raise BagRecordError(f'bag {str(bag)!r} has {len(complete)} complete control steps '
                             f'(steps per topic: {counts}); a record needs at least 2')
    last_seen = max(seen)
    missing = {names[t]: tuple(sorted(set(range(last_seen + 1)) - set(tables[t].values)))
               for t in STEP_TOPICS}

    notes = []
    last = complete[-1]
    period = config.control_period_s
    truncated = last < setup.n_steps - 1
    if truncated:
        notes.append(f'truncated: the last complete step is {last} of {setup.n_steps - 1} '
                     f'(t = {last * period:.6g} s of {setup.end_time_s:.6g} s); analysed up '
                     'to it')
    for topic, steps in missing.items():
        if steps:
            notes.append(f'{len(steps)} steps missing in {topic}: {_format_steps(steps)}')
    conflicts = {names[t]: tuple(sorted(tables[t].conflicts)) for t in STEP_TOPICS}
    for topic, steps in conflicts.items():
        if steps:
            notes.append(f'{topic} has differing repeated messages for steps '
                         f'{_format_steps(steps)} (the first was used)')
    notes += command_notes(origins, commander)
    for topic in STEP_TOPICS:
        if tables[topic].malformed:
            notes.append(f'{tables[topic].malformed} malformed {names[topic]} messages skipped '
                         '(robot_sim refuses such commands), the first '
                         + tables[topic].first_malformed)
        if tables[topic].off_grid:
            notes.append(f'{tables[topic].off_grid} {names[topic]} messages are stamped off '
                         f'the control grid (k / {control_hz} Hz) and were ignored')
        if beyond[topic]:
            notes.append(f'{beyond[topic]} {names[topic]} messages are stamped after the last '
                         f'step of the run and were ignored')

    # As run_closed_loop: the foot-point trackers see every truth sample in step order.
    evaluator = ContourEvaluator(setup)
    truth = tables[TRUE_JOINT_STATES].values
    truth_steps = sorted(k for k in truth if k < setup.n_steps)
    x_by_step = {k: evaluator.tcp_position(truth[k][0]) for k in truth_steps}
    errors_by_step = {}
    if truth_steps:
        by_path = evaluator.errors(np.array([x_by_step[k] for k in truth_steps]))
        errors_by_step = dict(zip(truth_steps, zip(*(e.tolist() for e in by_path))))

    setpoints = tables[SETPOINT].values
    contour = tables[CONTOUR_ERROR_LOCAL].values
    commands = tables[JOINT_EFFORT_COMMAND].values
    eps = np.array([contour[k][0] for k in complete])
    errors = np.array([errors_by_step[k] for k in complete])
    reasons = verdict(steps=len(complete), n_steps=setup.n_steps, sim=sim, origins=origins,
                      commander=commander, config_values=config.values,
                      config_texts=[str(m.data) for _, m in data[names[EXPERIMENT_CONFIG]]])
    run = BagRun(
        bag_dir=bag, config=config, setup=setup, n_steps_expected=setup.n_steps,
        steps=tuple(complete), missing_steps=missing,
        duplicate_messages={names[t]: tables[t].duplicates for t in STEP_TOPICS},
        conflicting_steps=conflicts,
        off_grid_messages={names[t]: tables[t].off_grid for t in STEP_TOPICS},
        truncated=truncated, diagnostics=diagnostics, notes=tuple(notes),
        not_a_result=reasons, command_origins=dict(origins))
    metadata = {
        'config': config.nested(), 'saturated_steps': _saturated_steps(sim),
        'max_condition_number': setup.feasibility.max_condition_number,
        'path_fit': setup.path_fit,
        'source': {'bag': str(bag), 'steps_expected': setup.n_steps,
                   'steps_complete': len(complete), 'truncated': truncated,
                   'missing_steps': {t: len(s) for t, s in missing.items()},
                   'notes': list(notes), 'not_a_result': list(reasons)}}
    record = RunRecord(
        label=config.name, path_name=str(config.path.type),
        controller_name=config.controller.type, plant_name=str(config.plant.preset),
        # t_k as run_closed_loop computes it; the stamp was checked to be that instant
        t_s=np.array([step_time_s(k, period) for k in complete]),
        x_desired_m=np.array([setpoints[k][0] for k in complete]),
        x_actual_m=np.array([x_by_step[k] for k in complete]),
        u_desired=np.array([float(setpoints[k][1]) for k in complete]),
        contour_error_commanded_m=errors[:, 0],
        contour_error_exact_m=None if setup.exact_path is None else errors[:, 1],
        contour_estimate_m=np.array([math.hypot(e[0], e[1]) for e in eps]),
        eps_local_m=eps, tau_nm=np.array([commands[k][0] for k in complete]),
        metadata=metadata)
    return record, run
