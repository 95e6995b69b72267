"""
The arm's link frames from Pinocchio: the TF tree for viewers and a stick figure for plots.

The tree is read from the model, not restated: every movable joint gives a transform from its
parent link to its child link (``liMi``, which depends on q), and every fixed frame that is
not a joint's own link (the tool centre point ``tcp``) a static transform from the link it is
fixed to. Link names are the URDF's (``base_link``, ``link_1`` ... ``link_6``, ``tcp``), so
the tree is the one robot_state_publisher builds from ``robot_description``.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from sr4c_contour.core.robot.model import RobotModel


@dataclass(frozen=True)
class FrameTransform:
    """
    One edge of the TF tree: the pose of ``child`` in ``parent``.

    :param parent: parent frame id.
    :param child: child frame id.
    :param translation_m: (3,) position of the child origin in the parent frame.
    :param quaternion_xyzw: (4,) unit quaternion of the child orientation, ROS order x y z w.
    """

    parent: str
    child: str
    translation_m: np.ndarray
    quaternion_xyzw: np.ndarray


def _transform(parent: str, child: str, placement: pin.SE3) -> FrameTransform:
    quaternion = pin.Quaternion(placement.rotation).normalized()
    return FrameTransform(parent, child, placement.translation.copy(),
                          np.array(quaternion.coeffs()))


class ArmFrames:
    """Link transforms and stick-figure points of the arm at a joint configuration q."""

    def __init__(self, model: RobotModel | None = None) -> None:
        """
        Read the tree from the model.

        :param model: the robot (default: the nominal SR4C model, built from the URDF).
        """
        self.robot = RobotModel() if model is None else model
        pin_model = self.robot.model
        self._data = pin_model.createData()
        body = {}
        for frame in pin_model.frames:
            if frame.type == pin.FrameType.BODY:
                body.setdefault(frame.parentJoint, frame.name)
        self._moving = [(body[pin_model.parents[j]], body[j], j)
                        for j in range(1, pin_model.njoints)]
        self.static: tuple[FrameTransform, ...] = tuple(
            _transform(body[frame.parentJoint], frame.name, frame.placement)
            for frame in pin_model.frames
            if frame.type == pin.FrameType.BODY and body[frame.parentJoint] != frame.name)
        """The transforms that do not depend on q (link_6 -> tcp)."""
        self.moving_links: tuple[tuple[str, str], ...] = tuple(
            (parent, child) for parent, child, _ in self._moving)
        """(parent, child) of every joint-driven transform, base to tool."""

    def joint_transforms(self, q: np.ndarray) -> list[FrameTransform]:
        """
        Return the transform of every movable joint at q (parent link -> child link).

        :param q: joint positions (6,) in rad.
        :return: one transform per joint, base to tool.
        :raises RobotModelError: for a q of the wrong shape or with non-finite entries.
        """
        q = self.robot.check_configuration(q)
        pin.forwardKinematics(self.robot.model, self._data, q)
        return [_transform(parent, child, self._data.liMi[j]) for parent, child, j in self._moving]

    def stick_points(self, q: np.ndarray) -> np.ndarray:
        """
        Return a polyline through the arm, base to tool centre point, in the base frame.

        Each link is drawn as the URDF draws it: from its origin along its z axis to the height
        of the next joint, then across to the next joint's origin (so offsets a_i show as
        elbows); the last point is the tool centre point (the tcp frame is fixed to link_6).

        :param q: joint positions (6,) in rad.
        :return: (1 + 2 * 6, 3) points in m (repeated points where an offset is zero).
        :raises RobotModelError: for a q of the wrong shape or with non-finite entries.
        """
        q = self.robot.check_configuration(q)
        model, data = self.robot.model, self._data
        pin.forwardKinematics(model, data, q)
        points = [np.zeros(3)]
        for _, _, j in self._moving:
            last = j == model.njoints - 1
            nxt = (model.frames[self.robot.tcp_frame_id].placement.translation if last
                   else model.jointPlacements[j + 1].translation)
            points.append(data.oMi[j].act(np.array([0.0, 0.0, nxt[2]])))
            points.append(data.oMi[j].act(np.asarray(nxt, dtype=float)))
        return np.array(points)
