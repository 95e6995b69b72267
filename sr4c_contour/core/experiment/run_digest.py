"""
The digest of a run configuration: which run a node was configured for, in twelve characters.

Every node of the graph gets the run settings from a parameter file; nothing but the file
makes them the same. A simulator started with one run's file and a controller with another's
step together without a word, and the recorded ``experiment_config`` (the trajectory node's)
then describes neither (issue 25, item 2b). So each node states the digest of its run
configuration (start-up line, diagnostics, the commands it sends), the nodes compare digests,
and analysis compares the bag's.

:func:`run_digest` is computed from the flat mapping of the run settings (dotted key ->
validated value, the form :class:`~sr4c_contour.core.experiment.scenario.RunConfig` holds and
the ROS parameters have), not from its name: two nodes given the same file under different
run names (``run_name``) ran the same run. The text hashed is canonical JSON: keys sorted,
floats as Python writes them (the shortest text that reads back to the same double), lists as
arrays, so the digest is the same in every process and after a round trip through YAML.
"""

import hashlib
import json
from typing import Any, Mapping

DIGEST_LENGTH = 12
"""Hex characters kept of the SHA-256 (48 bits: a chance collision needs ~10^7 runs)."""


def _plain(value: Any) -> Any:
    """Return a value as JSON can write it exactly: tuples and arrays as lists."""
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def run_digest(values: Mapping[str, Any]) -> str:
    """
    Return the digest of a run configuration's settings.

    :param values: dotted key -> value, every run setting (``RunConfig.values``).
    :return: ``DIGEST_LENGTH`` lower-case hex characters.
    :raises TypeError: for a value JSON cannot write (the schema never gives one).
    """
    text = json.dumps({str(k): _plain(v) for k, v in values.items()}, sort_keys=True,
                      separators=(',', ':'), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:DIGEST_LENGTH]


def differing_keys(mine: Mapping[str, Any], theirs: Mapping[str, Any]) -> list[str]:
    """
    Return the settings two configurations disagree on, sorted.

    :param mine: one flat mapping of run settings.
    :param theirs: the other.
    :return: the keys whose values differ (or that only one of them has).
    """
    keys = set(mine) | set(theirs)
    return sorted(k for k in keys if _plain(mine.get(k)) != _plain(theirs.get(k)))
