"""
Who sent a torque command, and for which run: the ``header.frame_id`` of ``joint_effort_command``.

A JointState of joint efforts has no frame (the joints are named), so the controller writes
its origin into ``header.frame_id``: ``sender=<its fully qualified node name> run=<digest of
its run configuration>`` (:func:`~sr4c_contour.core.experiment.run_digest.run_digest`).
robot_sim obeys the first valid command's origin and refuses commands of any other (a second
controller) and of a controller configured for another run; the recorder keeps the field, so
analysis can tell the commands of two controllers apart. rclpy (Jazzy) gives a subscription
no publisher identity, and under the EventsExecutor no message info at all, so the message
says it itself. A frame_id without that form (another controller, ``ros2 topic pub``) is an
origin without a run: its text is the sender.
"""

from dataclasses import dataclass
from typing import Optional

SENDER_KEY = 'sender'
RUN_KEY = 'run'


@dataclass(frozen=True)
class Origin:
    """The origin of a command: the sender's name (or the whole frame_id) and its run digest."""

    sender: str
    run: Optional[str] = None

    @property
    def text(self) -> str:
        """Return the frame_id that states this origin."""
        return origin_text(self.sender, self.run) if self.run is not None else self.sender


def origin_text(sender: str, run: str) -> str:
    """
    Return the ``header.frame_id`` of a command from sender for a run.

    :param sender: the sending node's fully qualified name, e.g. ``/controller``.
    :param run: the digest of its run configuration.
    :return: ``sender=/controller run=<digest>``.
    """
    return f'{SENDER_KEY}={sender} {RUN_KEY}={run}'


def parse_origin(frame_id: str) -> Origin:
    """
    Read the origin a command states in its ``header.frame_id``.

    :param frame_id: the field (any text).
    :return: the origin: sender and run for ``sender=... run=...``; else the text as the sender
        and no run ('' for an empty frame_id).
    """
    fields = dict(part.split('=', 1) for part in frame_id.split() if '=' in part)
    if set(fields) == {SENDER_KEY, RUN_KEY} and len(frame_id.split()) == 2:
        return Origin(fields[SENDER_KEY], fields[RUN_KEY])
    return Origin(frame_id)
