"""
The arm of a run from its URDF: the chain from the base to the tool frame, checked.

:func:`load_description` reads a URDF (a file, or ``example-robot-data:<path>`` inside the
``example-robot-data`` package's ``robots`` directory, e.g.
``example-robot-data:ur_description/urdf/ur5_robot.urdf``) and builds with Pinocchio the model
of the *chain* from the URDF's root link to the tool frame: the movable joints that support
that frame, in order, with the URDF's names; every other joint of the file (a gripper's
fingers) is locked at its neutral position (``pin.buildReducedModel``). Meshes are not read:
dynamics needs the ``<inertial>`` elements only.

Refused, with the reason named (:class:`RobotDescriptionError`): no such file, no such frame
(the message lists the frames there are), a chain of fewer than 6 movable joints, a joint
that is not revolute with finite limits (prismatic, continuous, floating or planar: the
package's joints are angles, its IK and feasibility check keep limits), a joint without
position, velocity or effort limits, a moving link without mass or a chain whose mass matrix
is singular. :func:`sr4c_description` is the SR4C generated from the paper's tables, whose
limits are Table 1's own numbers (not their 15-digit URDF text).
"""

from dataclasses import dataclass
import functools
import importlib.metadata
import math
import os
import pathlib

import numpy as np
import pinocchio as pin

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.robot.tables import (
    EFFORT_LIMIT_NM, joint_limits, JOINT_NAMES, VELOCITY_LIMIT_RAD_S)
from sr4c_contour.core.robot.urdf import generate_urdf, TCP_FRAME

#: ``robot.urdf_file`` values with this prefix name a file under the ``robots`` directory of
#: the ``example-robot-data`` package (PyPI), e.g. ``ur_description/urdf/ur5_robot.urdf``.
EXAMPLE_ROBOT_DATA = 'example-robot-data:'
_ROBOTS_DIRECTORY = 'cmeel.prefix/share/example-robot-data/robots'
MIN_JOINTS = 6
_REVOLUTE = ('JointModelRX', 'JointModelRY', 'JointModelRZ', 'JointModelRevoluteUnaligned')


class RobotDescriptionError(RobotError):
    """A URDF cannot give the arm of a run: the message names the file, frame, joint or link."""


@dataclass(frozen=True)
class RobotDescription:
    """
    The arm of a run: its URDF text, tool frame, joints and their limits, SI units.

    ``coulomb_nm`` and ``viscous_nm_s_per_rad`` are the URDF's ``<dynamics friction damping>``
    of each joint (zeros where not given); ``sr4c`` marks the arm generated from the paper.
    """

    source: str
    urdf_xml: str
    tcp_frame: str
    joint_names: tuple[str, ...]
    lower_limits_rad: tuple[float, ...]
    upper_limits_rad: tuple[float, ...]
    velocity_limits_rad_s: tuple[float, ...]
    effort_limits_nm: tuple[float, ...]
    coulomb_nm: tuple[float, ...]
    viscous_nm_s_per_rad: tuple[float, ...]
    sr4c: bool = False

    @property
    def joint_count(self) -> int:
        """Return the number of movable joints of the chain."""
        return len(self.joint_names)


@functools.lru_cache(maxsize=1)
def example_robot_data_directory() -> pathlib.Path:
    """
    Return the ``robots`` directory of the installed ``example-robot-data`` package.

    The PyPI wheel keeps it under its ``cmeel.prefix``; the ROS package under
    ``share/example-robot-data`` of a prefix in ``AMENT_PREFIX_PATH``.

    :return: the directory.
    :raises RobotDescriptionError: when the package is not installed.
    """
    try:
        distribution = importlib.metadata.distribution('example-robot-data')
        return pathlib.Path(str(distribution.locate_file(_ROBOTS_DIRECTORY)))
    except importlib.metadata.PackageNotFoundError:
        pass
    # a ROS 2 workspace: ros-<distro>-example-robot-data in a prefix of AMENT_PREFIX_PATH
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = pathlib.Path(prefix) / 'share' / 'example-robot-data' / 'robots'
        if prefix and candidate.is_dir():
            return candidate
    raise RobotDescriptionError(
        'the example-robot-data package is not installed (pip install example-robot-data, '
        'pinned in requirements.txt; or ros-jazzy-example-robot-data)')


def urdf_path(name: str) -> pathlib.Path:
    """
    Return the URDF file a ``robot.urdf_file`` value names.

    :param name: a path, or ``example-robot-data:<path under its robots directory>``.
    :return: the existing file.
    :raises RobotDescriptionError: when there is no such file.
    """
    if name.startswith(EXAMPLE_ROBOT_DATA):
        path = example_robot_data_directory() / name[len(EXAMPLE_ROBOT_DATA):]
    else:
        path = pathlib.Path(name)
    if not path.is_file():
        raise RobotDescriptionError(f'no URDF file {str(path)!r} (from {name!r})')
    return path


def _joint_kind(joint: 'pin.JointModel') -> str:
    short = joint.shortname()
    if short in _REVOLUTE:
        return 'revolute'
    if 'Prismatic' in short or short in ('JointModelPX', 'JointModelPY', 'JointModelPZ'):
        return 'prismatic'
    if 'RevoluteUnbounded' in short or short.startswith('JointModelRUB'):
        return 'continuous'
    return short.removeprefix('JointModel').lower()


def _body_links(model: 'pin.Model', joint: int) -> list[str]:
    return [frame.name for frame in model.frames
            if frame.type == pin.FrameType.BODY and frame.parentJoint == joint]


def chain_model(urdf_xml: str, tcp_frame: str, source: str = 'the URDF') -> 'pin.Model':
    """
    Build the Pinocchio model of the chain from the URDF's root to the tool frame, checked.

    :param urdf_xml: the URDF document.
    :param tcp_frame: the tool frame (a link or joint name of the URDF).
    :param source: what the URDF is, for messages.
    :return: the model: the chain's movable joints only, the others locked at neutral.
    :raises RobotDescriptionError: naming the frame, joint or link that fails (module
        docstring).
    """
    try:
        full = pin.buildModelFromXML(urdf_xml)
    except (RuntimeError, ValueError) as error:
        raise RobotDescriptionError(f'cannot parse {source}: {error}') from error
    if not tcp_frame or not full.existFrame(tcp_frame):
        links = [frame.name for frame in full.frames if frame.type == pin.FrameType.BODY]
        raise RobotDescriptionError(f'{source} has no frame {tcp_frame!r} for the tool; its '
                                    f'links: {", ".join(links)}')
    parent = full.frames[full.getFrameId(tcp_frame)].parentJoint
    chain = [int(j) for j in full.supports[parent] if j != 0]
    for j in chain:
        kind = _joint_kind(full.joints[j])
        if kind != 'revolute':
            raise RobotDescriptionError(
                f'{source}: joint {full.names[j]!r} of the chain to {tcp_frame!r} is {kind}; '
                'only revolute joints with limits are supported')
    if len(chain) < MIN_JOINTS:
        raise RobotDescriptionError(
            f'{source}: the chain to {tcp_frame!r} has {len(chain)} movable joints '
            f'({", ".join(full.names[j] for j in chain) or "none"}); at least {MIN_JOINTS} '
            'are needed for the tool position and orientation')
    locked = [j for j in range(1, full.njoints) if j not in chain]
    model = (pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full)
    _check_limits(model, source)
    _check_inertia(model, source)
    return model


def _check_limits(model: 'pin.Model', source: str) -> None:
    for j in range(1, model.njoints):
        name, index = model.names[j], model.joints[j].idx_v
        limits = {'lower position': model.lowerPositionLimit[index],
                  'upper position': model.upperPositionLimit[index],
                  'velocity': model.velocityLimit[index], 'effort': model.effortLimit[index]}
        for what, value in limits.items():
            if not math.isfinite(value):
                raise RobotDescriptionError(f'{source}: joint {name!r} has no {what} limit')
        if limits['velocity'] <= 0.0 or limits['effort'] <= 0.0:
            raise RobotDescriptionError(
                f'{source}: joint {name!r} has no velocity or effort limit (velocity '
                f'{limits["velocity"]!r}, effort {limits["effort"]!r}; both must be > 0)')
        if not limits['lower position'] < limits['upper position']:
            raise RobotDescriptionError(
                f'{source}: joint {name!r} has no position range (lower '
                f'{limits["lower position"]!r} >= upper {limits["upper position"]!r})')


def _check_inertia(model: 'pin.Model', source: str) -> None:
    for j in range(1, model.njoints):
        if not model.inertias[j].mass > 0.0:
            raise RobotDescriptionError(
                f'{source}: the links {", ".join(_body_links(model, j))} moved by joint '
                f'{model.names[j]!r} have no mass (a missing <inertial>)')
    mass = pin.crba(model, model.createData(), pin.neutral(model))
    mass = np.triu(mass) + np.triu(mass, 1).T
    if np.linalg.eigvalsh(mass)[0] <= 1e-12 * max(1.0, float(np.trace(mass))):
        raise RobotDescriptionError(f'{source}: the mass matrix at q = 0 is singular (a link '
                                    'without rotational inertia about its joint axis)')


def description_from_urdf(urdf_xml: str, tcp_frame: str, source: str = 'the URDF'
                          ) -> RobotDescription:
    """
    Describe the arm a URDF document gives, from its root to the tool frame.

    :param urdf_xml: the URDF document.
    :param tcp_frame: the tool frame.
    :param source: what the URDF is (a file name), for messages and records.
    :return: the description.
    :raises RobotDescriptionError: as :func:`chain_model`.
    """
    model = chain_model(urdf_xml, tcp_frame, source)

    def values(array: np.ndarray) -> tuple[float, ...]:
        return tuple(float(value) for value in array)

    return RobotDescription(
        source=source, urdf_xml=urdf_xml, tcp_frame=tcp_frame,
        joint_names=tuple(model.names[1:]), lower_limits_rad=values(model.lowerPositionLimit),
        upper_limits_rad=values(model.upperPositionLimit),
        velocity_limits_rad_s=values(model.velocityLimit),
        effort_limits_nm=values(model.effortLimit), coulomb_nm=values(model.friction),
        viscous_nm_s_per_rad=values(model.damping))


@functools.lru_cache(maxsize=1)
def sr4c_description() -> RobotDescription:
    """
    Return the SR4C generated from the paper's tables (limits: Table 1's own numbers).

    :return: the description; no friction in its URDF (the plant presets give the SR4C's).
    """
    lower, upper = joint_limits()
    zeros = (0.0,) * len(JOINT_NAMES)
    return RobotDescription(
        source='sr4c (generated from the paper)', urdf_xml=generate_urdf(), tcp_frame=TCP_FRAME,
        joint_names=JOINT_NAMES, lower_limits_rad=tuple(lower.tolist()),
        upper_limits_rad=tuple(upper.tolist()), velocity_limits_rad_s=VELOCITY_LIMIT_RAD_S,
        effort_limits_nm=EFFORT_LIMIT_NM, coulomb_nm=zeros, viscous_nm_s_per_rad=zeros,
        sr4c=True)


def last_link(urdf_xml: str, source: str = 'the URDF') -> str:
    """
    Return the tool frame of a URDF that names none: its last link.

    The last link is the last ``<link>`` frame Pinocchio reads from the URDF, whose tree it
    walks depth first from the root link: the tip of the last branch (example-robot-data's
    UR5: ``tool0``, its Panda: ``panda_hand_tcp``). The chain is then the base to that link.

    :param urdf_xml: the URDF document.
    :param source: what the URDF is, for messages.
    :return: the link's name.
    :raises RobotDescriptionError: when the URDF cannot be parsed.
    """
    try:
        full = pin.buildModelFromXML(urdf_xml)
    except (RuntimeError, ValueError) as error:
        raise RobotDescriptionError(f'cannot parse {source}: {error}') from error
    return [frame.name for frame in full.frames if frame.type == pin.FrameType.BODY][-1]


@functools.lru_cache(maxsize=16)
def _cached(path: str, modified_ns: int, tcp_frame: str, source: str) -> RobotDescription:
    del modified_ns  # part of the cache key only: an edited file is read again
    text = pathlib.Path(path).read_text()
    return description_from_urdf(text, tcp_frame or last_link(text, source), source)


def load_description(urdf_file: str, tcp_frame: str) -> RobotDescription:
    """
    Return the arm a run names: the SR4C for an empty file name, else the URDF's chain.

    :param urdf_file: ``robot.urdf_file``: empty, a path or ``example-robot-data:<path>``.
    :param tcp_frame: ``robot.tcp_frame``: the tool frame (empty: ``tcp`` for the SR4C, the
        last link of a URDF, :func:`last_link`; the description names the frame taken).
    :return: the description (cached per file, its modification time and the frame).
    :raises RobotDescriptionError: naming what fails.
    """
    if not urdf_file:
        if tcp_frame and tcp_frame != TCP_FRAME:
            raise RobotDescriptionError(f'the SR4C has no tool frame {tcp_frame!r}, only '
                                        f'{TCP_FRAME!r}')
        return sr4c_description()
    path = urdf_path(urdf_file)
    return _cached(str(path.resolve()), path.stat().st_mtime_ns, tcp_frame, urdf_file)


def latched_description(text: str, run: RobotDescription) -> RobotDescription:
    """
    Return the arm a ``robot_description`` message gives, checked against the run's arm.

    The controller node builds its model from the URDF the simulator latches (as ROS
    controllers take their robot), not from the file it was configured with. The message's
    chain to the run's tool frame must have the run's joints, by name and in order (the
    per-joint keys of the run are for those). The SR4C's text must be the generated one: its
    description keeps Table 1's exact limits.

    :param text: the URDF text of the message.
    :param run: the run's arm (``RobotSection.description``).
    :return: the arm of the message.
    :raises RobotDescriptionError: when the text cannot give the run's arm, naming the joints.
    """
    source = 'robot_description'
    if run.sr4c:
        if text != run.urdf_xml:
            arm = description_from_urdf(text, run.tcp_frame, source)
            if arm.joint_names != run.joint_names:
                raise RobotDescriptionError(_joints_differ(arm.joint_names, run))
            raise RobotDescriptionError(
                f'{source} has the joints of the SR4C but not the URDF generated from the '
                "paper's tables (the run's arm)")
        return run
    arm = description_from_urdf(text, run.tcp_frame, source)
    if arm.joint_names != run.joint_names:
        raise RobotDescriptionError(_joints_differ(arm.joint_names, run))
    return arm


def _joints_differ(names: tuple[str, ...], run: RobotDescription) -> str:
    missing = [name for name in run.joint_names if name not in names]
    extra = [name for name in names if name not in run.joint_names]
    detail = (f'missing {", ".join(missing) or "none"}, not of the run '
              f'{", ".join(extra) or "none"}' if missing or extra else 'in another order')
    return (f'robot_description: the joints of the chain to {run.tcp_frame!r} '
            f'({", ".join(names)}) are not the run\'s ({", ".join(run.joint_names)}): {detail}')
