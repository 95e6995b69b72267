"""
Check that the run on ``experiment_config`` is the run this node was configured for.

The trajectory node latches ``experiment_config`` (the run it checked and publishes setpoints
for, and the run the recorder stores as the bag's configuration). robot_sim and the controller
read it and compare its digest with their own
(:func:`~sr4c_contour.core.experiment.run_digest.run_digest`); when they differ, the message
names the settings that differ, so that an operator sees which parameter file went to which
node. Plain code around the message text.
"""

from typing import Any, Optional

from sr4c_contour.core.experiment.run_digest import differing_keys, run_digest
from sr4c_contour.core.experiment.scenario import RunConfig
from sr4c_contour.ros.conversions import MessageError, parse_experiment_config

MAX_LISTED = 5
"""How many differing settings a message lists."""


def _show(value: Any) -> str:
    return repr(value.tolist() if hasattr(value, 'tolist') else value)


def config_mismatch(text: str, config: RunConfig, digest: str, who: str) -> Optional[str]:
    """
    Compare the ``experiment_config`` text with this node's run; describe a difference.

    :param text: the message data.
    :param config: this node's run configuration.
    :param digest: its digest (``run_digest(config.values)``).
    :param who: how the message calls this node, e.g. ``'this simulator'``.
    :return: None when the runs are the same, else the reason (which settings differ, or that
        the text is not a run configuration).
    """
    try:
        theirs = parse_experiment_config(text)
    except MessageError as error:
        return f'experiment_config is not a run configuration: {error}'
    other = run_digest(theirs.values)
    if other == digest:
        return None
    keys = differing_keys(config.values, theirs.values)
    shown = '; '.join(f'{k}: {_show(theirs.values.get(k))} there, {_show(config.values.get(k))} '
                      'here' for k in keys[:MAX_LISTED])
    more = f' and {len(keys) - MAX_LISTED} more' if len(keys) > MAX_LISTED else ''
    return (f'experiment_config describes run {theirs.name!r} (digest {other}), not the run '
            f'{who} was configured for (digest {digest}): {shown}{more}; give every node the '
            'same parameter file')
