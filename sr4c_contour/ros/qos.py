"""
The QoS profiles of sr4c_contour, defined once; node code never spells a depth itself.

All profiles are RELIABLE: the graph runs in lockstep (the simulator waits for the command that
answers each state), so a dropped sample is not a stale value to be skipped but a stalled step.

- ``STATE_QOS``: state streams (``/clock``, ``joint_states``, errors). Reliable,
  keep-last, volatile. In lockstep at most one or two samples are in flight to the nodes of the
  loop, but the logger is a reader of every stream too, and a reliable writer keeps only its
  last ``STATE_DEPTH`` samples for retransmission: when the logger's process is descheduled for
  longer than that many control periods, samples are lost to it (seen with a depth of 5 on the
  command stream: 11 consecutive commands missing from a bag on a loaded 2-core machine). The
  depth of 1000 samples covers a 1 s stall at 1 kHz while bounding the memory of a subscriber
  that has died.
  Volatile because a late joiner must not act on states from before it started.
  Reliable keep-last does not block the writer: a publisher that bursts more than
  ``STATE_DEPTH`` samples faster than DDS delivers them loses the oldest ones (measured: a
  Python burst of 100 joint_states delivered only 50). Lockstep never bursts; a test or tool
  that does must use a deeper profile such as ``RECORD_QOS``.
- ``COMMAND_QOS``: command streams (``joint_effort_command``). Reliable, keep-last, as deep as
  the state streams for the same reason (the logger records them). Depth does not make the
  simulator apply an old command: in lockstep it matches commands by stamp, in real-time mode
  it takes every queued command in order and applies the newest.
- ``LATEST_QOS``: the controller's reader of ``joint_states``. Reliable,
  keep-last 1, volatile (compatible with the STATE_QOS writers): a reader that falls behind
  finds only the newest sample, so it answers the present state, not a queue of old ones. In
  lockstep only one state is in flight at a time, so nothing is dropped there.
- ``LATCHED_QOS``: static data (``path``, ``path_definition``, ``experiment_config``,
  ``trajectory_done``). Reliable, transient_local, depth 1 on both ends, so a subscriber that
  starts after the publisher still receives the last sample. A transient_local subscription is
  incompatible with a volatile publisher, so publishers of these topics must use it too.
- ``WINDOW_QOS``: the setpoint windows the trajectory node publishes ahead (``setpoint``).
  Reliable, transient_local, keep-last ``WINDOW_DEPTH`` windows: a controller that starts after
  the trajectory node (or restarts) still receives the windows that cover the time ahead (the
  node refuses a horizon of more than ``WINDOW_DEPTH`` windows), and the writer keeps many
  seconds of windows for a descheduled logger. Subscribers use it too (a transient_local
  reader needs a transient_local writer); the logger reads it with ``RECORD_LATCHED_QOS``.
- ``DIAGNOSTICS_QOS``: diagnostic_msgs at about 1 Hz: reliable, keep-last, volatile.
- ``MARKER_QOS``: visualization markers (``contour_trace``, a few Hz, messages of up to a
  few hundred kB): reliable, keep-last 5, volatile, as RViz's MarkerArray display subscribes;
  shallow, so a stalled viewer never holds many large samples.
- ``RECORD_QOS`` / ``RECORD_LATCHED_QOS``: the logger's subscriptions. Deep keep-last
  (``RECORD_DEPTH`` samples, about 10 s of every stream at 1 kHz) so that a slow disk write or
  a stalled logger executor never overwrites a received sample before it is written. The
  publisher's own depth still bounds what DDS retransmits, which is why the state depth is not 1.
  Fast DDS caps a reader's history at its default resource limit (max_samples 5000; measured:
  a burst of 8000 into a reader that was not taking left exactly 5000), so the effective
  depth is 5000 samples per topic: still seconds of backlog at the graph's rates.

``PROFILES`` maps the names (:class:`QosName`) used in :data:`sr4c_contour.ros.topics.TOPICS`
to the profiles; a name says whether its profile is latched (transient_local) from the profile.
"""

import enum

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sr4c_contour.ros.errors import UnknownQosError

STATE_DEPTH = 1000
COMMAND_DEPTH = 1000
LATEST_DEPTH = 1
LATCHED_DEPTH = 1
WINDOW_DEPTH = 1000
DIAGNOSTICS_DEPTH = 10
MARKER_DEPTH = 5
RECORD_DEPTH = 10000


def _reliable(depth: int, durability: DurabilityPolicy) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


STATE_QOS = _reliable(STATE_DEPTH, DurabilityPolicy.VOLATILE)
COMMAND_QOS = _reliable(COMMAND_DEPTH, DurabilityPolicy.VOLATILE)
LATEST_QOS = _reliable(LATEST_DEPTH, DurabilityPolicy.VOLATILE)
LATCHED_QOS = _reliable(LATCHED_DEPTH, DurabilityPolicy.TRANSIENT_LOCAL)
WINDOW_QOS = _reliable(WINDOW_DEPTH, DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = _reliable(DIAGNOSTICS_DEPTH, DurabilityPolicy.VOLATILE)
MARKER_QOS = _reliable(MARKER_DEPTH, DurabilityPolicy.VOLATILE)
RECORD_QOS = _reliable(RECORD_DEPTH, DurabilityPolicy.VOLATILE)
RECORD_LATCHED_QOS = _reliable(RECORD_DEPTH, DurabilityPolicy.TRANSIENT_LOCAL)


class QosName(enum.StrEnum):
    """The profiles of this module by name (the topic contract's QoS column)."""

    STATE = 'STATE_QOS'
    COMMAND = 'COMMAND_QOS'
    LATEST = 'LATEST_QOS'
    LATCHED = 'LATCHED_QOS'
    WINDOW = 'WINDOW_QOS'
    DIAGNOSTICS = 'DIAGNOSTICS_QOS'
    MARKER = 'MARKER_QOS'
    RECORD = 'RECORD_QOS'
    RECORD_LATCHED = 'RECORD_LATCHED_QOS'

    @property
    def profile(self) -> QoSProfile:
        """Return the profile of this name (shared: do not modify it)."""
        return PROFILES[self]

    @property
    def latched(self) -> bool:
        """Tell whether the profile is transient_local (late readers get the last samples)."""
        return self.profile.durability == DurabilityPolicy.TRANSIENT_LOCAL


PROFILES: dict[QosName, QoSProfile] = {
    QosName.STATE: STATE_QOS,
    QosName.COMMAND: COMMAND_QOS,
    QosName.LATEST: LATEST_QOS,
    QosName.LATCHED: LATCHED_QOS,
    QosName.WINDOW: WINDOW_QOS,
    QosName.DIAGNOSTICS: DIAGNOSTICS_QOS,
    QosName.MARKER: MARKER_QOS,
    QosName.RECORD: RECORD_QOS,
    QosName.RECORD_LATCHED: RECORD_LATCHED_QOS,
}


def profile(name: str) -> QoSProfile:
    """
    Return the profile registered under a name.

    :param name: e.g. 'STATE_QOS', as used in the topic table.
    :return: the profile (shared: do not modify it).
    :raises UnknownQosError: if no profile has that name.
    """
    try:
        return PROFILES[name]
    except KeyError:
        raise UnknownQosError(
            f'QoS profile {name!r} is not defined; expected one of {", ".join(PROFILES)}'
        ) from None
