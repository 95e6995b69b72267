"""
``analyze --view``: a companion bag with what a 3-D viewer needs to show a recorded run.

The recorder stores joint states, setpoints and errors; Foxglove, RViz (through
``ros2 bag play``) and PlotJuggler need link transforms, the robot model and markers. For a bag
directory ``BAG`` this writes the rosbag2 directory ``BAG_view`` beside it (version 9, MCAP
storage, ``metadata.yaml`` + ``BAG_view_0.mcap``; Foxglove opens the ``.mcap`` file directly):

- ``/robot_description`` (std_msgs/String, transient local): the URDF of the model;
- ``/tf_static`` (tf2_msgs/TFMessage, transient local): the fixed frames (link_6 -> tcp);
- ``/tf`` (tf2_msgs/TFMessage): for every recorded step of ``sim/true_joint_states`` (repeats
  of a stamp counted once) the six joint transforms base_link -> link_1 -> ... -> link_6,
  computed with Pinocchio from the recorded true joint positions;
- ``/path_markers`` (visualization_msgs/MarkerArray, transient local): the commanded path and
  the exact lemniscate;
- ``/contour_trace`` (MarkerArray, the topic of the live ``trace_markers`` node): every
  ``TRACE_PERIOD_S`` of sim time, the executed TCP trace so far (a point every
  ``TRACE_STEP_S``) coloured by its contour error, the TCP and its foot point on the path;
- ``/contour_error_um`` and ``/contour_error_exact_um`` (std_msgs/Float64, every step): the
  true contour error to the commanded path and to the exact lemniscate, in um, for plots.

Every message is logged at the simulation time of its sample (so the companion plays at the
arm's own speed, from t = 0); header stamps are the same times. The contour errors are
recomputed from the true joint states with the foot-point trackers of the offline experiment
(:class:`~sr4c_contour.core.experiment.closed_loop.ContourEvaluator`), fed with every step in
order, so they are the numbers ``analyze`` reports. TF messages are built with rosbags' Jazzy
typestore (there is no tf2_msgs for rclpy from PyPI); the others are the rclpy messages the
live node publishes, serialised through the same typestore
(:mod:`sr4c_contour.analysis.rosbags_msgs`: rclpy's own serializer adds bytes that rosbags'
reader refuses).
"""

from dataclasses import dataclass
from pathlib import Path
import shutil
from typing import Mapping, Optional

import numpy as np
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from sr4c_contour.analysis.arm_frames import ArmFrames, FrameTransform
from sr4c_contour.analysis.bag_reader import BagPath, read_bag
from sr4c_contour.analysis.bag_records import BagRun, record_from_bag
from sr4c_contour.analysis.errors import ViewError
from sr4c_contour.analysis.results import sample_curve
from sr4c_contour.analysis.rosbags_msgs import serialize as serialize_message, TYPESTORE
from sr4c_contour.core.experiment.closed_loop import ContourEvaluator
from sr4c_contour.core.robot.urdf import generate_urdf
from sr4c_contour.core.sim.step_time import step_index
from sr4c_contour.ros.conversions import arrays_from_joint_state, MessageError, time_from_ns
from sr4c_contour.ros.conversions import nice_full_scale, path_marker_array, trace_marker_array
from sr4c_contour.ros.topics import BASE_FRAME, JOINT_NAMES, TRUE_JOINT_STATES
from std_msgs.msg import Float64, String

VIEW_SUFFIX = '_view'
TRACE_PERIOD_S = 0.1
"""Sim time between two /contour_trace messages (10 Hz)."""
TRACE_STEP_S = 0.01
"""Sim time between two points of the trace."""
TF, TF_STATIC = '/tf', '/tf_static'
ROBOT_DESCRIPTION = '/robot_description'
PATH_MARKERS = '/path_markers'
CONTOUR_TRACE = '/contour_trace'
CONTOUR_ERROR_UM = '/contour_error_um'
CONTOUR_ERROR_EXACT_UM = '/contour_error_exact_um'
UM_PER_M = 1e6
_TYPESTORE = TYPESTORE


def _qos(latched: bool) -> Qos:
    # What the live publishers offer: reliable, and transient local for the static topics, so
    # that `ros2 bag play` re-offers them to late subscribers (rosbag2 reads these profiles).
    zero = QosTime(0, 0)
    return Qos(history=QosHistory.KEEP_LAST, depth=1 if latched else 10,
               reliability=QosReliability.RELIABLE,
               durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               deadline=zero, lifespan=zero, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)


@dataclass(frozen=True)
class ViewSummary:
    """
    What :func:`write_view` wrote.

    :param path: the companion bag directory.
    :param message_counts: messages per topic.
    :param steps: the recorded steps (control step indices) the TF and errors cover.
    :param full_scale_m: contour error drawn in full red in the trace.
    :param max_contour_error_m: largest true contour error to the commanded path.
    """

    path: Path
    message_counts: Mapping[str, int]
    steps: tuple[int, ...]
    full_scale_m: float
    max_contour_error_m: float


def view_path(bag_dir: BagPath) -> Path:
    """
    Return where the companion of a bag goes: ``BAG_view`` beside ``BAG``.

    :param bag_dir: the recorded bag directory.
    :return: the companion directory.
    """
    bag = Path(bag_dir).resolve()
    return bag.parent / (bag.name + VIEW_SUFFIX)


def truth_steps(messages: list, control_hz: int, topic: str
                ) -> dict[int, tuple[int, np.ndarray]]:
    """
    Return the recorded true joint positions by control step (repeated stamps counted once).

    :param messages: [(t_ns, JointState), ...] of sim/true_joint_states.
    :param control_hz: control rate (stamps are k / control_hz).
    :param topic: topic name for messages.
    :return: step index -> (header stamp in ns, q (6,)), ascending by step; the first message
        of a repeated stamp is kept (robot_sim repeats step 0 identically while it waits).
    :raises ViewError: for a malformed message or a stamp off the control grid.
    """
    steps: dict[int, tuple[int, np.ndarray]] = {}
    for t_bag, msg in messages:
        try:
            arrays = arrays_from_joint_state(msg, JOINT_NAMES, require=('position',))
        except MessageError as error:
            raise ViewError(f'{topic} at bag time {t_bag} ns: {error}') from None
        k = step_index(arrays.stamp_ns, control_hz)
        if k is None:
            raise ViewError(f'{topic} at bag time {t_bag} ns is stamped {arrays.stamp_ns} ns, '
                            f'not a control instant k / {control_hz} Hz')
        steps.setdefault(k, (arrays.stamp_ns, arrays.q))
    return dict(sorted(steps.items()))


def _tf_message(transforms: list[FrameTransform], stamp_ns: int):
    types = _TYPESTORE.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    stamped = []
    for t in transforms:
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=t.parent)
        x, y, z = (float(v) for v in t.translation_m)
        qx, qy, qz, qw = (float(v) for v in t.quaternion_xyzw)
        transform = types['geometry_msgs/msg/Transform'](
            translation=types['geometry_msgs/msg/Vector3'](x=x, y=y, z=z),
            rotation=types['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw))
        stamped.append(types['geometry_msgs/msg/TransformStamped'](
            header=header, child_frame_id=t.child, transform=transform))
    message = types['tf2_msgs/msg/TFMessage'](transforms=stamped)
    return _TYPESTORE.serialize_cdr(message, 'tf2_msgs/msg/TFMessage')


def _prepare_target(target: Path) -> None:
    """Remove an earlier companion (only files this module writes), refuse anything else."""
    if not target.exists():
        return
    expected = {'metadata.yaml', f'{target.name}_0.mcap', f'{target.name}.mcap'}
    found = {p.name for p in target.iterdir()} if target.is_dir() else {target.name}
    if not target.is_dir() or not found <= expected:
        raise ViewError(f'{str(target)!r} exists and holds {sorted(found)}, not only an '
                        f'earlier companion bag ({sorted(expected)}); move it away')
    shutil.rmtree(target)


class _Bag:
    """A rosbag2 writer with one connection per topic and message counts."""

    def __init__(self, writer: Writer) -> None:
        self.writer = writer
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def add(self, topic: str, msgtype: str, latched: bool = False) -> None:
        self.connections[topic] = self.writer.add_connection(
            topic, msgtype, typestore=_TYPESTORE, offered_qos_profiles=[_qos(latched)])
        self.counts[topic] = 0

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[topic], int(t_ns), data)
        self.counts[topic] += 1


def write_view(bag_dir: BagPath, out_dir: Optional[BagPath] = None, *, namespace: str = '/',
               trace_period_s: float = TRACE_PERIOD_S,
               trace_step_s: float = TRACE_STEP_S) -> ViewSummary:
    """
    Write the companion bag of a recorded run (see the module docstring).

    :param bag_dir: the bag directory written by error_logger.
    :param out_dir: the companion directory (default :func:`view_path`); an earlier companion
        there is replaced.
    :param namespace: namespace the graph ran in.
    :param trace_period_s: sim time between /contour_trace messages, s.
    :param trace_step_s: sim time between trace points, s.
    :return: what was written.
    :raises BagError: for a missing or unfinished bag.
    :raises BagRecordError: for a bag without what a run record needs.
    :raises ViewError: for a target that is not an earlier companion, or bad truth samples.
    """
    run = read_run_kinematics(bag_dir, namespace=namespace)
    info, steps, frames = run.info, run.steps, run.frames
    control_hz = info.config.rates.control_hz
    target = Path(out_dir) if out_dir is not None else view_path(bag_dir)
    errors = {'tcp': run.tcp_m, 'foot': run.foot_m, 'commanded': run.contour_error_m,
              'exact': run.contour_error_exact_m}
    full_scale = nice_full_scale(float(np.max(run.contour_error_m)))
    _prepare_target(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    with Writer(target, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        bag = _Bag(writer)
        for topic, msgtype, latched in (
                (ROBOT_DESCRIPTION, 'std_msgs/msg/String', True),
                (TF_STATIC, 'tf2_msgs/msg/TFMessage', True),
                (PATH_MARKERS, 'visualization_msgs/msg/MarkerArray', True),
                (TF, 'tf2_msgs/msg/TFMessage', False),
                (CONTOUR_TRACE, 'visualization_msgs/msg/MarkerArray', False),
                (CONTOUR_ERROR_UM, 'std_msgs/msg/Float64', False)):
            bag.add(topic, msgtype, latched)
        if errors['exact'] is not None:
            bag.add(CONTOUR_ERROR_EXACT_UM, 'std_msgs/msg/Float64')
        t0 = next(iter(steps.values()))[0]
        bag.write(ROBOT_DESCRIPTION, t0, serialize_message(String(data=generate_urdf())))
        bag.write(TF_STATIC, t0, _tf_message(list(frames.static), t0))
        exact = None if info.setup.exact_path is None else sample_curve(info.setup.exact_path)
        bag.write(PATH_MARKERS, t0, serialize_message(path_marker_array(
            sample_curve(info.setup.commanded_path), exact, stamp=time_from_ns(t0),
            frame_id=BASE_FRAME)))
        trace_every = max(1, round(trace_step_s * control_hz))
        publish_every = max(1, round(trace_period_s * control_hz))
        trace_index: list[int] = []
        for i, (k, (t_ns, q)) in enumerate(steps.items()):
            bag.write(TF, t_ns, _tf_message(frames.joint_transforms(q), t_ns))
            bag.write(CONTOUR_ERROR_UM, t_ns, serialize_message(
                Float64(data=float(errors['commanded'][i] * UM_PER_M))))
            if errors['exact'] is not None:
                bag.write(CONTOUR_ERROR_EXACT_UM, t_ns, serialize_message(
                    Float64(data=float(errors['exact'][i] * UM_PER_M))))
            last = i == len(steps) - 1
            if k % trace_every == 0 or last:
                trace_index.append(i)
            if k % publish_every == 0 or last:
                shown = trace_index if trace_index[-1] == i else trace_index + [i]
                bag.write(CONTOUR_TRACE, t_ns, serialize_message(trace_marker_array(
                    errors['tcp'][shown], errors['commanded'][shown], errors['foot'][i],
                    full_scale_m=full_scale, stamp=time_from_ns(t_ns), frame_id=BASE_FRAME)))
    return ViewSummary(target, dict(bag.counts), tuple(steps), full_scale,
                       float(np.max(run.contour_error_m)))


@dataclass(frozen=True)
class RunKinematics:
    """
    The recorded truth of a run, step by step, with what a view draws.

    :param info: what :func:`record_from_bag` found (configuration, setup).
    :param frames: the arm's frames (model used for every quantity below).
    :param steps: control step -> (header stamp in ns, true q), ascending.
    :param t_s: (n,) sim time of each step, s.
    :param tcp_m: (n, 3) TCP positions (forward kinematics of the true q), m.
    :param foot_m: (n, 3) foot points on the commanded path, m.
    :param contour_error_m: (n,) distance to the commanded path, m.
    :param contour_error_exact_m: (n,) distance to the exact lemniscate, m, or None.
    """

    info: BagRun
    frames: ArmFrames
    steps: Mapping[int, tuple[int, np.ndarray]]
    t_s: np.ndarray
    tcp_m: np.ndarray
    foot_m: np.ndarray
    contour_error_m: np.ndarray
    contour_error_exact_m: Optional[np.ndarray]


def read_run_kinematics(bag_dir: BagPath, *, namespace: str = '/') -> RunKinematics:
    """
    Read the true joint states of a bag and compute TCP, foot points and contour errors.

    :param bag_dir: the bag directory written by error_logger.
    :param namespace: namespace the graph ran in.
    :return: the run's kinematics, one row per recorded step.
    :raises BagError: for a missing or unfinished bag.
    :raises BagRecordError: for a bag without what a run record needs.
    :raises ViewError: for a bag without truth samples, or malformed ones.
    """
    _, info = record_from_bag(bag_dir, namespace=namespace)
    truth_topic = TRUE_JOINT_STATES if TRUE_JOINT_STATES.startswith('/') else \
        namespace.rstrip('/') + '/' + TRUE_JOINT_STATES
    control_hz = info.config.rates.control_hz
    steps = truth_steps(read_bag(bag_dir, [truth_topic]).get(truth_topic, []), control_hz,
                        truth_topic)
    if not steps:
        raise ViewError(f'bag {str(bag_dir)!r} has no {truth_topic} message')
    frames = ArmFrames()
    errors = _errors(info, frames, steps)
    t_s = np.array([stamp for stamp, _ in steps.values()], dtype=np.int64) / 1e9
    return RunKinematics(info, frames, steps, t_s, errors['tcp'], errors['foot'],
                         errors['commanded'], errors['exact'])


def _errors(info: BagRun, frames: ArmFrames,
            steps: Mapping[int, tuple[int, np.ndarray]]) -> dict:
    """TCP positions, foot points and true contour errors of every step, as run_closed_loop."""
    tcp = np.array([frames.robot.tcp_position(q) for _, q in steps.values()])
    commanded, exact = ContourEvaluator(info.setup).track(tcp)
    return {'tcp': tcp, 'foot': commanded.point_m, 'commanded': commanded.distance_m,
            'exact': None if exact is None else exact.distance_m}
