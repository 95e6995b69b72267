"""The default fixed tool orientation of the TCP along the paper's paths."""

import math

import numpy as np

from sr4c_contour.core.robot.inverse_kinematics import KinematicsInputError

#: TCP orientation at q = 0 (world_R_tcp): the tool axis, z of the tcp frame, is along +x.
HOME_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tool_orientation(pitch_rad: float = math.pi / 4.0) -> np.ndarray:
    """
    Return the default fixed tool orientation: the home orientation pitched up about world y.

    At q = 0 the tool axis (z of the tcp frame) points along +x, normal to the paper's path
    plane x = 420 mm; holding that orientation puts the wrist into a singularity at the
    lemniscate's crossing. This returns ``Ry(-pitch_rad) @ HOME_ROTATION``: a positive pitch
    tilts the tool axis *up*, to ``(cos pitch, 0, sin pitch)`` (a right-handed rotation about
    +y by a positive angle would tilt +x down, hence the minus sign).

    Measured along the lemniscate of PAPER-NOTES.md (x = 420 mm, z0 = 715 mm, a = 100 mm, 316
    points) with seed :data:`~sr4c_contour.core.robot.inverse_kinematics.DEFAULT_SEED_Q`: pitch
    +45 deg (this default, tool axis up) gives cond(J) <= 11.7, smallest singular value 0.156 and
    joint 5 in [48.1, 61.0] deg, matching the notes' claim. Pitch -45 deg (tool axis down) is not
    the notes' orientation: from the same seed IK lands on the flipped wrist, joint 5 near -57
    deg, beyond its -30 deg lower limit.
    Tested in test/core/robot/test_kinematics.py.

    :param pitch_rad: upward tilt of the tool axis from +x, in rad.
    :return: world_R_tcp, a 3x3 rotation matrix.
    :raises KinematicsInputError: when the pitch is not finite.
    """
    if not math.isfinite(pitch_rad):
        raise KinematicsInputError(f'pitch_rad must be finite, got {pitch_rad!r}')
    return _rot_y(-pitch_rad) @ HOME_ROTATION
