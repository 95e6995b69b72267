"""
Is a recorded run a result? What in its bag says it is not.

``analyze`` writes the tables of every bag it can read, but a bag can be read and still not be
a result (issue 25): it may hold 13 % of its steps (a full disk, a killed recorder), robot_sim
may have ended it in the safe state or failed it, a second controller may have commanded
besides the one robot_sim obeyed, or the nodes may have been configured for different runs.
:func:`verdict` collects those reasons from what the bag holds; ``analyze`` and
``identify_friction --bag`` print them and exit 3 (as robot_sim does for the safe state).

Commands are told apart by the origin each states in its ``header.frame_id``
(:mod:`sr4c_contour.ros.conversions.origin`): :func:`commander_of` is the one robot_sim obeyed
(its diagnostics name it; else the most frequent), :func:`command_origins` counts them all. A
bag of older recordings (no origins, no digests) is judged on its steps and robot_sim's
outcome alone.
"""

from collections import Counter
from typing import Any, Mapping, Optional, Sequence

from sr4c_contour.core.experiment.run_digest import run_digest
from sr4c_contour.ros.conversions import parse_origin

NOT_A_RESULT_OUTCOMES = {'safe_state': 'robot_sim ended it in the SAFE STATE',
                         'failed': 'robot_sim failed it'}
"""robot_sim outcomes (its diagnostics' ``outcome``) that are not a result, and why."""


def robot_sim_values(diagnostics: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """
    Return the values of robot_sim's last diagnostics status in a bag.

    :param diagnostics: status name -> ``{'level', 'message', 'values'}`` (last of each).
    :return: key -> value of the status named after robot_sim, {} when the bag has none.
    """
    for name, status in diagnostics.items():
        if 'robot_sim' in name:
            return dict(status['values'])
    return {}


def command_origins(messages: Sequence[tuple[int, object]]) -> Counter:
    """
    Count the commands of a bag by the origin they state.

    :param messages: [(t_ns, JointState), ...] of ``joint_effort_command``.
    :return: frame_id -> number of commands.
    """
    return Counter(str(msg.header.frame_id) for _, msg in messages)


def commander_of(origins: Counter, sim: Mapping[str, str]) -> Optional[str]:
    """
    Return the origin robot_sim obeyed: the one its diagnostics name, else the most frequent.

    :param origins: :func:`command_origins`.
    :param sim: :func:`robot_sim_values`.
    :return: the origin's frame_id, or None for a bag without commands.
    """
    named = sim.get('commander')
    if named:
        return named
    return origins.most_common(1)[0][0] if origins else None


def keep_commander(data: dict, topic: str,
                   sim: Mapping[str, str]) -> tuple[Counter, Optional[str]]:
    """
    Keep, in the messages read from a bag, only the commands robot_sim obeyed.

    :param data: topic -> [(t_ns, message)], as read; the command topic is filtered in place.
    :param topic: the resolved command topic.
    :param sim: :func:`robot_sim_values`.
    :return: (the origins of all commands, the commander's origin or None).
    """
    commands = data.get(topic, [])
    origins = command_origins(commands)
    commander = commander_of(origins, sim)
    if len(origins) > 1:
        data[topic] = [(t, m) for t, m in commands if str(m.header.frame_id) == commander]
    return origins, commander


def command_notes(origins: Counter, commander: Optional[str]) -> list[str]:
    """
    Say which commands were left out, for the bag's notes.

    :param origins: :func:`command_origins`.
    :param commander: the origin kept.
    :return: one note per other origin.
    """
    return [f'{n} commands of {o or "an unnamed sender"!r} left out (not the commander '
            f'robot_sim obeyed, {commander!r})' for o, n in origins.items() if o != commander]


def verdict(*, steps: Optional[int], n_steps: int, sim: Mapping[str, str], origins: Counter,
            commander: Optional[str], config_values: Mapping[str, Any],
            config_texts: Sequence[str]) -> tuple[str, ...]:
    """
    Return why a recorded run is not a result (empty: it is one).

    :param steps: complete steps in the bag; None not to judge completeness (a lap).
    :param n_steps: steps the run has.
    :param sim: robot_sim's last diagnostics values (:func:`robot_sim_values`).
    :param origins: the commands' origins (:func:`command_origins`).
    :param commander: the origin robot_sim obeyed (:func:`commander_of`).
    :param config_values: the run settings of the bag's (last) experiment_config.
    :param config_texts: the text of every experiment_config message in the bag.
    :return: the reasons, one line each.
    """
    reasons = []
    if steps is not None and steps < n_steps:
        reasons.append(f'the bag holds {steps} of {n_steps} steps '
                       f'({100.0 * steps / n_steps:.0f} %): the recording is incomplete')
    outcome = sim.get('outcome', '')
    if outcome in NOT_A_RESULT_OUTCOMES:
        reasons.append(NOT_A_RESULT_OUTCOMES[outcome])
    others = {o: n for o, n in origins.items() if o != commander}
    if others:
        listed = ', '.join(f'{n} from {o or "an unnamed sender"!r}' for o, n in others.items())
        reasons.append(f'a second commander: {listed} besides {commander!r}')
    elif sim.get('contested') == 'True':
        reasons.append('robot_sim reports a second commander '
                       f'({sim.get("command_publishers_max", "?")} command publishers)')
    digest = run_digest(config_values)
    if len(set(config_texts)) > 1:
        reasons.append(f'the bag holds {len(set(config_texts))} different experiment_config: '
                       'nodes of several runs')
    if sim.get('run_digest') and sim['run_digest'] != digest:
        reasons.append(f"robot_sim ran another configuration (digest {sim['run_digest']}) than "
                       f'the recorded experiment_config ({digest})')
    runs = {parse_origin(o).run for o in origins} - {None, digest}
    if runs:
        reasons.append(f'commands of another configuration ({", ".join(sorted(runs))}) than '
                       f'the recorded experiment_config ({digest})')
    return tuple(reasons)
