"""
error_logger: record contract topics into a rosbag2 bag (MCAP storage), written through.

Every recorded topic gets a ``raw=True`` subscription, so the serialized CDR bytes go straight
into the bag without a deserialize/serialize round trip, as rosbag2 records; the writer
(:class:`sr4c_contour.ros.bag_writer.McapBagWriter`: rosbags' rosbag2 writer with a cheaper
per-message append) holds at most one pending 1 MiB chunk, so memory stays flat over a long run.

Bag timestamps. A message is stamped with its *receive time on the node clock* (sim time under
``use_sim_time``), as ``ros2 bag record`` does. Sim time advances in steps and is constant while
a whole control step's messages arrive, so when the clock has not advanced since the previous
message the timestamp is the previous one plus 1 ns. Timestamps are thus strictly increasing
and every reader (rosbags, mcap, ``ros2 bag play``) returns the messages in the order the logger
received them, whatever its tie-breaking; the offset is a few ns per control step, far below
the step. The time a sample is *for* is its header stamp: analysis uses that, not the bag time.

Latched topics (transient_local in the contract) are subscribed transient_local, so data
published before the logger started is recorded, and are written with a transient_local offered
QoS so that ``ros2 bag play`` republishes them latched. Other topics record the contract's QoS.

The bag is closed (``metadata.yaml`` written) by :meth:`ErrorLogger.on_shutdown`, which
:func:`sr4c_contour.ros.node_main.run_node` calls on SIGINT and SIGTERM after draining the
callbacks that were already ready.

Crash safety. rosbags' MCAP writer keeps the current chunk (up to 1 MiB) in memory and writes
the summary only on close, so a recorder killed with SIGKILL (or a power cut) would lose the
pending chunk and leave a file readers refuse. Every ``flush_period_s`` (1 s of wall time) the
logger closes the pending chunk, flushes it and fsyncs the file, so a crash loses at most the
messages of that last period; ``reindex`` (:mod:`sr4c_contour.analysis.reindex`) then rebuilds
the summary and ``metadata.yaml`` from the flushed chunks. The count of flushed messages is in
the diagnostics (``messages_flushed``).
"""

from datetime import datetime, timezone
from functools import partial
from pathlib import Path
import shutil
from typing import Optional

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.ros import qos
from sr4c_contour.ros.bag_writer import McapBagWriter
from sr4c_contour.ros.errors import BagPathError, LoggerConfigError
from sr4c_contour.ros.node_main import run_node
from sr4c_contour.ros.node_support import declare_parameters, DiagnosticsTimer, Status
from sr4c_contour.ros.topics import message_class, topic_spec, TopicSpec

NODE_NAME = 'error_logger'
DEFAULT_BAG_PREFIX = 'sr4c_bag_'
DRAIN_TIMEOUT_S = 2.0
"""How long, after SIGINT/SIGTERM, the logger keeps taking samples DDS already delivered (s)."""
TAKE_BATCH_MAX = 500
"""Most further samples one callback takes from its own subscription (see _on_message)."""


def _qos_time(duration: Duration) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
    return QosTime(sec=sec, nsec=nsec)


def rosbag_qos(profile: QoSProfile) -> Qos:
    """
    Convert an rclpy QoS profile to the rosbags description stored in the bag metadata.

    :param profile: the profile publishers of the topic offer.
    :return: the rosbags Qos tuple (zero durations mean 'default', as in rosbag2).
    """
    return Qos(
        history=QosHistory[profile.history.name],
        depth=profile.depth,
        reliability=QosReliability[profile.reliability.name],
        durability=QosDurability[profile.durability.name],
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness[profile.liveliness.name],
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def check_bag_path(bag_path: str, now: Optional[datetime] = None) -> Path:
    """
    Decide where the bag goes, refusing to touch an existing recording.

    :param bag_path: the parameter value; '' means ``sr4c_bag_<UTC date-time>`` in the working
        directory.
    :param now: time used for the default name (tests); None for the current time.
    :return: the directory to create; it does not exist when this returns (an existing empty
        directory is removed so that the writer can create it).
    :raises BagPathError: if the path exists and is a file or a non-empty directory.
    """
    if not bag_path:
        now = now or datetime.now(timezone.utc)
        bag_path = DEFAULT_BAG_PREFIX + now.strftime('%Y%m%d_%H%M%S')
    path = Path(bag_path).expanduser()
    if path.is_dir():
        entries = sorted(p.name for p in path.iterdir())
        if entries:
            shown = ', '.join(entries[:5]) + (', ...' if len(entries) > 5 else '')
            raise BagPathError(
                f'bag_path {str(path)!r} exists and is not empty ({shown}); refusing to '
                'overwrite or mix recordings: give a new or empty directory')
        path.rmdir()
    elif path.exists():
        raise BagPathError(f'bag_path {str(path)!r} exists and is not a directory; expected '
                           'a new or empty directory')
    return path


def check_topics(names) -> tuple[TopicSpec, ...]:
    """
    Validate the topics parameter against the contract.

    :param names: topic names as in the contract.
    :return: their contract rows, in the given order.
    :raises LoggerConfigError: if the list is empty or has duplicates.
    :raises UnknownTopicError: if a name is not in the contract.
    """
    names = list(names)
    if not names:
        raise LoggerConfigError('topics is empty; expected at least one contract topic')
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise LoggerConfigError(f'topics lists {duplicates} more than once')
    return tuple(topic_spec(name) for name in names)


class ErrorLogger(Node):
    """Record the contract topics into a rosbag2/MCAP bag; close it in on_shutdown()."""

    def __init__(self, **kwargs) -> None:
        """
        Declare parameters, open the bag, subscribe to every recorded topic.

        :param kwargs: forwarded to Node (tests pass context= and parameter_overrides=).
        :raises BagPathError: for an existing non-empty bag_path.
        :raises LoggerConfigError: for an invalid topics list.
        :raises ParameterError: for an unknown override or a parameter of the wrong type.
        """
        super().__init__(NODE_NAME, **kwargs)
        self._writer: Optional[McapBagWriter] = None
        try:
            self._setup()
        except Exception:
            self._abort()
            self.destroy_node()
            raise

    def _setup(self) -> None:
        parameters = declare_parameters(self, NODE_NAME)
        specs = check_topics(parameters['topics'])
        self._bag_path = check_bag_path(parameters['bag_path'])
        period_s = parameters['diagnostics_period_s']
        flush_period_s = parameters['flush_period_s']
        self.spin_batch_period_s = parameters['spin_batch_period_s']  # run_node reads it

        typestore = get_typestore(Stores.ROS2_JAZZY)
        writer = McapBagWriter(self._bag_path)
        writer.open()
        self._writer = writer

        self._topics: list[str] = []
        self._connections = []
        self._subs = []
        self._batch_take = True
        self._counts: list[int] = []
        self._lost = 0
        self._after_close = 0
        self._flushed = 0
        self._last_ns = -1
        for index, spec in enumerate(specs):
            sub = self._subscribe(index, spec)
            topic = sub.topic_name
            self._subs.append(sub)
            self._topics.append(topic)
            self._counts.append(0)
            self._connections.append(self._writer.add_connection(
                topic, spec.msgtype, typestore=typestore,
                offered_qos_profiles=[rosbag_qos(qos.profile(spec.qos))]))

        # Clock.now() wraps the reading in a Time object (its checks cost a few times the
        # reading itself, once per recorded message); the rcl clock gives the same reading
        clock = self.get_clock()
        self._now = getattr(getattr(clock, 'handle', None), 'get_now', None) or clock.now
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(flush_period_s, self.flush, clock=steady)
        self._diagnostics = DiagnosticsTimer(self, 'recorder', period_s, self._status)
        use_sim_time = self.get_parameter('use_sim_time').value
        self.get_logger().info(
            f'recording {len(self._topics)} topics to {str(self._bag_path)!r} '
            f'(rosbag2 v9, MCAP; use_sim_time={use_sim_time}; chunks flushed every '
            f'{flush_period_s} s; diagnostics every {period_s} s): '
            + ', '.join(f'{t} [{s.msgtype}, {"latched" if s.latched else "volatile"}]'
                        for t, s in zip(self._topics, specs)))

    def _subscribe(self, index: int, spec: TopicSpec):
        record_qos = qos.RECORD_LATCHED_QOS if spec.latched else qos.RECORD_QOS
        callback = partial(self._on_message, index)
        events = SubscriptionEventCallbacks(message_lost=self._on_message_lost)
        try:
            return self.create_subscription(message_class(spec.msgtype), spec.name, callback,
                                            record_qos, raw=True, event_callbacks=events)
        except UnsupportedEventTypeError:
            return self.create_subscription(message_class(spec.msgtype), spec.name, callback,
                                            record_qos, raw=True)

    @property
    def bag_path(self) -> Path:
        """Directory of the bag being written."""
        return self._bag_path

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per resolved topic name."""
        return dict(zip(self._topics, self._counts))

    @property
    def is_open(self) -> bool:
        """Tell whether the bag is still being written."""
        return self._writer is not None

    def _on_message(self, index: int, data: bytes) -> None:
        self._write(index, data)
        if self._batch_take:
            self._take_backlog(index)

    def _take_backlog(self, index: int) -> None:
        """
        Take samples already queued on the same subscription, up to TAKE_BATCH_MAX.

        rclpy's executor takes one sample per subscription per wait cycle and rebuilds the
        wait set each time, which caps a Python recorder at a few thousand samples/s; taking
        the backlog here, with the same call the executor uses, costs a fraction of that per
        sample (bench/README.md). Per-topic order is unchanged. If that call is not available
        (another rclpy), fall back to one sample per cycle.
        """
        sub = self._subs[index]
        for _ in range(TAKE_BATCH_MAX):
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
            except InvalidHandle:
                return
            except (AttributeError, TypeError) as error:
                self._batch_take = False
                self.get_logger().warn(f'cannot take queued samples directly ({error}); '
                                       'recording one sample per executor cycle')
                return
            if taken is None:
                return
            self._write(index, taken[0])

    def _write(self, index: int, data: bytes) -> None:
        if self._writer is None:
            self._after_close += 1
            return
        now_ns = self._now().nanoseconds
        stamp_ns = now_ns if now_ns > self._last_ns else self._last_ns + 1
        self._last_ns = stamp_ns
        self._writer.write(self._connections[index], stamp_ns, data)
        self._counts[index] += 1

    @property
    def messages_flushed(self) -> int:
        """Messages that are on disk in closed chunks (what a crash cannot lose)."""
        return self._flushed

    def flush(self) -> None:
        """Close the pending chunk, flush and fsync the file (the flush timer calls this)."""
        if self._writer is None:
            return
        self._writer.flush()
        self._flushed = sum(self._counts)

    def _on_message_lost(self, info) -> None:
        self._lost += info.total_count_change
        self.get_logger().warn(f'DDS reports {info.total_count_change} lost messages '
                               f'({info.total_count} in total)')

    def _status(self) -> Status:
        level = DiagnosticStatus.OK if self._lost == 0 else DiagnosticStatus.WARN
        state = 'recording' if self._writer is not None else 'closed'
        values = {**dict(zip(self._topics, self._counts)), 'messages_lost': self._lost,
                  'messages_after_close': self._after_close, 'messages_flushed': self._flushed,
                  'bag_path': str(self._bag_path)}
        return level, f'{state}: {sum(self._counts)} messages to {self._bag_path}', values

    def on_shutdown(self) -> None:
        """Close the bag (writes metadata.yaml); later messages are counted, not written."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        writer.close()
        self._flushed = sum(self._counts)
        self.get_logger().info(
            f'closed bag {str(self._bag_path)!r}: {sum(self._counts)} messages, '
            + ', '.join(f'{t}: {c}' for t, c in zip(self._topics, self._counts)))

    def _abort(self) -> None:
        """Remove a bag this node created but could not finish setting up."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
            shutil.rmtree(self._bag_path, ignore_errors=True)

    def destroy_node(self) -> None:
        """Close the bag if on_shutdown() was not called, then destroy the node."""
        self.on_shutdown()
        super().destroy_node()


def main(args=None) -> int:
    """
    Run the error_logger until SIGINT or SIGTERM; the bag is complete when it returns.

    :param args: command line arguments; None for sys.argv.
    :return: exit code (0, or 2 for a refused configuration such as an existing bag_path).
    """
    return run_node(ErrorLogger, args, drain_timeout_s=DRAIN_TIMEOUT_S)


if __name__ == '__main__':
    raise SystemExit(main())
