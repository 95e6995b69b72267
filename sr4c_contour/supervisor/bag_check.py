"""
Does a run's bag hold every control step? Checked in the supervisor's process.

A step is complete when every per-step topic (``STEP_TOPICS`` of
:mod:`sr4c_contour.analysis.bag_steps`: the true joint states, the setpoint, the local
contour error, the command) has a message for it, as ``analyze`` requires.
:func:`recorded_steps` reads the stamps straight from the bag's MCAP file with the ``mcap``
reader: the messages that carry a ``std_msgs/Header`` first
(JointState, Vector3Stamped) have their stamp at the start of the CDR payload, read with
``struct`` (a full deserialisation of every message cost about 0.3 ms each, seconds per
run); the setpoint windows (one per ``setpoint_refill_steps`` steps) are deserialised by
rosbags and give a stamp per point. :func:`completeness` turns the stamps into what is missing
(plain code).
"""

from dataclasses import dataclass
import pathlib
import struct
from typing import Iterable, Mapping, Optional

from mcap.reader import make_reader
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis.bag_steps import message_stamps_ns, STEP_TOPICS
from sr4c_contour.core.sim.step_time import step_index
from sr4c_contour.ros.topics import SETPOINT

NS_PER_S = 1_000_000_000
CDR_HEADER_BYTES = 4
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
SETPOINT_TYPE = 'trajectory_msgs/msg/JointTrajectory'


def header_stamp_ns(data: bytes) -> int:
    """
    Return the header stamp of a serialized message whose first field is a std_msgs/Header.

    :param data: the CDR bytes with their 4-byte encapsulation header.
    :return: sec * 1e9 + nanosec.
    :raises ValueError: for data shorter than a stamp.
    """
    if len(data) < CDR_HEADER_BYTES + _STAMP_LE.size:
        raise ValueError(f'a message of {len(data)} bytes has no header stamp')
    layout = _STAMP_LE if data[1] & 1 else _STAMP_BE  # CDR_LE / CDR_BE encapsulation
    sec, nanosec = layout.unpack_from(data, CDR_HEADER_BYTES)
    return sec * NS_PER_S + nanosec


def recorded_steps(bag: pathlib.Path, control_hz: int,
                   topics: Iterable[str] = STEP_TOPICS) -> dict[str, set[Optional[int]]]:
    """
    Return the control steps each per-step topic of a closed bag has a message for.

    :param bag: the bag directory (its ``*.mcap`` files are read).
    :param control_hz: the run's control rate.
    :param topics: contract names of the topics (resolved with a leading '/').
    :return: contract name -> step indices (None for a stamp off the control grid).
    :raises OSError: when a file cannot be read.
    :raises ValueError: for a file that is not MCAP or a malformed message (mcap's and
        rosbags' errors are ValueErrors or derive from them).
    """
    names = {'/' + topic: topic for topic in topics}
    steps: dict[str, set[Optional[int]]] = {topic: set() for topic in names.values()}
    typestore = None
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as stream:
            for _, channel, message in make_reader(stream).iter_messages(topics=list(names)):
                topic = names[channel.topic]
                if topic == SETPOINT:
                    typestore = typestore or get_typestore(Stores.ROS2_JAZZY)
                    msg = typestore.deserialize_cdr(message.data, SETPOINT_TYPE)
                    stamps = message_stamps_ns(topic, msg)
                else:
                    stamps = [header_stamp_ns(message.data)]
                steps[topic].update(step_index(t, control_hz) for t in stamps)
    return steps


@dataclass(frozen=True)
class Completeness:
    """
    What a bag lacks of a run's steps.

    :param n_steps: the run's steps (0 .. n_steps - 1).
    :param missing: contract topic name -> the missing step indices, sorted (topics that lack
        none are left out).
    """

    n_steps: int
    missing: Mapping[str, tuple[int, ...]]

    @property
    def complete(self) -> bool:
        """Tell whether every topic has every step."""
        return not self.missing

    @property
    def truncated(self) -> bool:
        """Tell whether a topic lacks the run's last step (the recording ended early)."""
        return any(steps[-1] == self.n_steps - 1 for steps in self.missing.values())

    @property
    def held_steps(self) -> int:
        """Return the steps every topic has (complete steps)."""
        lacking = set().union(*self.missing.values()) if self.missing else set()
        return self.n_steps - len(lacking)

    def lines(self) -> list[str]:
        """
        Return one line per topic that lacks steps.

        :return: e.g. ``the bag lacks 3 of 1250 steps of /setpoint (steps 0..2)``.
        """
        return [f'the bag lacks {len(steps)} of {self.n_steps} steps of /{topic} (steps '
                f'{steps[0]}..{steps[-1]})' for topic, steps in self.missing.items()]

    def summary(self) -> str:
        """
        Return one sentence on what the bag holds.

        :return: the text.
        """
        if self.complete:
            return f'the bag holds every one of the {self.n_steps} steps'
        share = 100.0 * self.held_steps / self.n_steps
        end = ', it ends early' if self.truncated else ''
        return (f'the bag holds {self.held_steps} of the {self.n_steps} steps complete '
                f'({share:.0f} %{end})')


def completeness(steps: Mapping[str, Iterable[Optional[int]]], n_steps: int) -> Completeness:
    """
    Compare the recorded steps of each topic with the run's.

    :param steps: contract topic name -> recorded step indices (None entries are ignored).
    :param n_steps: the run's steps.
    :return: what is missing.
    """
    wanted = set(range(n_steps))
    missing = {}
    for topic, recorded in steps.items():
        absent = tuple(sorted(wanted - set(recorded)))
        if absent:
            missing[topic] = absent
    return Completeness(n_steps, missing)


def check_bag(bag: pathlib.Path, n_steps: int, control_hz: int) -> Completeness:
    """
    Read a closed bag and tell what it lacks of the run.

    :param bag: the bag directory.
    :param n_steps: the run's steps.
    :param control_hz: its control rate.
    :return: what is missing.
    :raises OSError: when a file cannot be read.
    :raises ValueError: for a damaged bag.
    """
    return completeness(recorded_steps(bag, control_hz), n_steps)
