"""
What the release of step 0 waits for, read from the diagnostics values the nodes publish.

The controller's values come from its real status function (``path_ready`` as the node
builds it) rather than from hand-written dictionaries, converted the way the supervisor
receives them (every value a string on the wire).
"""

from sr4c_contour.ros.conversions import diagnostics_msg, diagnostics_values
from sr4c_contour.supervisor.watch import (controller_ready, missing_startup_topics,
                                           STARTUP_TOPICS)


def _over_the_wire(values: dict) -> dict[str, str]:
    msg = diagnostics_msg('/controller: controller', b'\x00', 'waiting', values, stamp=0)
    return diagnostics_values(msg)['/controller: controller']['values']


def test_the_controller_is_ready_once_it_reports_its_path():
    """No status, or a status before the path: not ready; path_ready true: ready."""
    assert not controller_ready(None)
    assert not controller_ready(_over_the_wire({'commands_sent': 0, 'path_ready': False}))
    assert controller_ready(_over_the_wire({'commands_sent': 0, 'path_ready': True}))
    assert not controller_ready(_over_the_wire({'commands_sent': 0}))  # an older controller


def test_the_recorder_must_have_every_startup_topic():
    """A topic with no recorded message is missing, in the declared order."""
    assert missing_startup_topics(None) == list(STARTUP_TOPICS)
    counts = {topic: '1' for topic in STARTUP_TOPICS[1:]}
    assert missing_startup_topics(counts) == [STARTUP_TOPICS[0]]
    assert missing_startup_topics({**counts, STARTUP_TOPICS[0]: '2'}) == []
