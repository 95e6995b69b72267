"""
A recorded lap for friction identification: measured positions and commands from a bag.

What a controller knows of a run is what the bag holds of it: ``joint_states`` (the measured,
quantised and noisy positions) and ``joint_effort_command`` (its torque commands, stamped with
the state they answer), with ``experiment_config`` for the period, the controller's model and
its assumed drive delay. :func:`recorded_lap` pairs the two per-step topics by control step
and returns the steps from the first one on that both have without a gap, which is what
:func:`sr4c_contour.core.experiment.identification_run.identify_from_measurements` replays its
observer over (a gap would break the observer's one-step prediction).
"""

from dataclasses import dataclass
import functools
from pathlib import Path

import numpy as np

from sr4c_contour.analysis.bag_reader import BagPath, read_bag
from sr4c_contour.analysis.bag_records import (
    BagRecordError, last_diagnostics, latched_text, parse_experiment_config, resolve_topic)
from sr4c_contour.analysis.bag_steps import (convert_messages, effort_entries, position_entries,
                                             StepTable)
from sr4c_contour.analysis.bag_verdict import (command_notes, keep_commander, robot_sim_values,
                                               verdict)
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.ros.topics import (DIAGNOSTICS, EXPERIMENT_CONFIG, JOINT_EFFORT_COMMAND,
                                     JOINT_STATES)

LAP_TOPICS = (JOINT_STATES, JOINT_EFFORT_COMMAND)
"""The per-step topics a recorded lap needs, in the contract's (unresolved) names."""


@dataclass(frozen=True)
class RecordedLap:
    """
    Consecutive control steps of a recorded run, as the controller saw and commanded them.

    :param config: the run configuration from ``experiment_config``.
    :param first_step: index of the first step.
    :param q_measured_rad: (K, 6) measured positions, rad.
    :param command_nm: (K, 6) torque commands, N m.
    :param notes: what was left out (steps after a gap, malformed messages, the commands of
        a second commander), for the user.
    :param not_a_result: why the lap is not a result (a second commander, nodes of several
        runs); empty when it is one.
    """

    config: RunConfig
    first_step: int
    q_measured_rad: np.ndarray
    command_nm: np.ndarray
    notes: tuple[str, ...] = ()
    not_a_result: tuple[str, ...] = ()


def recorded_lap(bag_dir: BagPath, *, namespace: str = '/') -> RecordedLap:
    """
    Read the measured positions and commands of a bag, step by step.

    :param bag_dir: the bag directory (rosbag2, as error_logger writes it).
    :param namespace: namespace the graph ran in (topic names resolve under it).
    :return: the steps from the first complete one to the step before the first gap.
    :raises BagError: for a missing or unfinished bag directory.
    :raises BagRecordError: without experiment_config, with malformed messages, or with fewer
        than two consecutive steps that have both a measurement and a command.
    """
    bag = Path(bag_dir)
    names = {topic: resolve_topic(namespace, topic)
             for topic in (EXPERIMENT_CONFIG, DIAGNOSTICS, *LAP_TOPICS)}
    data = read_bag(bag, names.values())
    config = parse_experiment_config(latched_text(data, names[EXPERIMENT_CONFIG], bag))
    sim = robot_sim_values(last_diagnostics(data.get(names[DIAGNOSTICS], [])))
    origins, commander = keep_commander(data, names[JOINT_EFFORT_COMMAND], sim)
    reasons = verdict(steps=None, n_steps=0, sim={**sim, 'outcome': ''}, origins=origins,
                      commander=commander, config_values=config.values,
                      config_texts=[str(m.data) for _, m in data[names[EXPERIMENT_CONFIG]]])
    tables = {}
    for topic, convert in ((JOINT_STATES, position_entries),
                           (JOINT_EFFORT_COMMAND, effort_entries)):
        tables[topic] = StepTable(names[topic], config.rates.control_hz)
        convert_messages(tables[topic], data.get(names[topic], []),
                         functools.partial(convert, names=config.robot.joint_names))
    both = sorted(set(tables[JOINT_STATES].values) & set(tables[JOINT_EFFORT_COMMAND].values))
    if not both:
        counts = ', '.join(f'{names[t]}: {len(tables[t].values)}' for t in LAP_TOPICS)
        raise BagRecordError(f'bag {str(bag)!r} has no control step with both a measurement '
                             f'and a command (steps per topic: {counts})')
    first = both[0]
    steps = [first]
    for k in both[1:]:
        if k != steps[-1] + 1:
            break
        steps.append(k)
    if len(steps) < 2:
        raise BagRecordError(f'bag {str(bag)!r}: step {first} is followed by a gap; an '
                             'identification needs consecutive steps with a measurement and '
                             'a command')
    notes = command_notes(origins, commander)
    for table in tables.values():
        if table.malformed:
            notes.append(f'{table.malformed} malformed {table.topic} messages skipped, the '
                         f'first {table.first_malformed}')
    if steps[-1] != both[-1]:
        notes.append(f'steps {steps[-1] + 1} and later were left out: step {steps[-1] + 1} '
                     f'lacks a measurement or a command ({len(both) - len(steps)} steps with '
                     'both come after the gap)')
    q = np.array([tables[JOINT_STATES].values[k][0] for k in steps])
    tau = np.array([tables[JOINT_EFFORT_COMMAND].values[k][0] for k in steps])
    return RecordedLap(config, first, q, tau, tuple(notes), reasons)
