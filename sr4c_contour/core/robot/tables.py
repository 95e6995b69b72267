"""
The SR4C arm as the paper tabulates it (Table 1: standard DH, Table 2: inertial parameters).

Units are converted to SI here, once: Table 1 is in mm and degrees, Table 2 in kg, m and kg m^2.

Conventions (checked in PAPER-NOTES.md, tested in test/core/test_robot_model.py):

- Standard DH, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` (Eq. 23 with ``a_i`` in the
  translation column, not ``alpha_i``).
- ``theta_i = q_i + offset_i`` with ``offset_2 = +pi/2``; then ``q = 0`` puts the tool centre
  point, the origin of frame {6}, at (420, 0, 715) mm with the tool axis along +x. Joint limits
  apply to ``q``.
- Table 2's centres of mass and inertias are expressed in the frame ``{i-1} Rz(theta_i) Tz(d_i)``
  (on joint axis i, shifted by ``d_i``), inertias about the centre of mass. In the distal DH
  frame {i} they would float outside the links.
"""

from dataclasses import dataclass
import math

import numpy as np

JOINT_NAMES: tuple[str, ...] = tuple(f'joint_{i}' for i in range(1, 7))


@dataclass(frozen=True)
class DhRow:
    """One row of Table 1 in SI units."""

    a_m: float
    alpha_rad: float
    d_m: float
    theta_offset_rad: float
    lower_rad: float
    upper_rad: float


@dataclass(frozen=True)
class LinkInertia:
    """One row of Table 2: mass, centre of mass and inertia about the centre of mass."""

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float, float, float, float]  # ixx iyy izz ixy ixz iyz

    def inertia_matrix(self) -> np.ndarray:
        """
        Return the symmetric 3x3 inertia matrix about the centre of mass.

        :return: inertia in kg m^2.
        """
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_kg_m2
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _deg(value: float) -> float:
    return math.radians(value)


# Table 1 (a, alpha, d in mm / degrees; limits in degrees on q).
DH_TABLE: tuple[DhRow, ...] = (
    DhRow(0.040, _deg(90.0), 0.330, 0.0, _deg(-180.0), _deg(180.0)),
    DhRow(0.315, _deg(0.0), 0.000, math.pi / 2.0, _deg(-130.0), _deg(80.0)),
    DhRow(0.070, _deg(90.0), 0.000, 0.0, _deg(-70.0), _deg(160.0)),
    DhRow(0.000, _deg(-90.0), 0.310, 0.0, _deg(-240.0), _deg(240.0)),
    DhRow(0.000, _deg(90.0), 0.000, 0.0, _deg(-30.0), _deg(200.0)),
    DhRow(0.000, _deg(0.0), 0.070, 0.0, _deg(-360.0), _deg(360.0)),
)

# Table 2 (kg, m, kg m^2).
INERTIA_TABLE: tuple[LinkInertia, ...] = (
    LinkInertia(1.2228, (0.0729, -0.0113, -0.0053),
                (0.0076, 0.0130, 0.0144, 0.0011, 0.0013, 0.0001)),
    LinkInertia(1.5967, (0.1211, -0.0124, 0.0068),
                (0.0071, 0.0464, 0.047, 0.0014, -0.0016, 0.00009)),
    LinkInertia(0.8378, (0.0367, -0.0024, -0.021),
                (0.0025, 0.0049, 0.0043, 0.00008, 0.0012, 0.00002)),
    LinkInertia(0.5312, (-0.0005, 0.0008, -0.1167),
                (0.011, 0.0111, 0.001, 0.0, 0.0, 0.00006)),
    LinkInertia(0.1376, (0.00015, 0.0, -0.0111),
                (0.00015, 0.00017, 0.0001, 0.0, 0.0, 0.0)),
    LinkInertia(0.0817, (0.0, 0.0, -0.0128),
                (0.00004, 0.00004, 0.00005, 0.0, 0.0, 0.0)),
)

# Nominal joint velocity and torque limits are not in the paper; these are documented
# defaults for a small 6-axis arm of this size (used for saturation and feasibility only).
VELOCITY_LIMIT_RAD_S: tuple[float, ...] = (3.0, 3.0, 3.0, 5.0, 5.0, 6.0)
EFFORT_LIMIT_NM: tuple[float, ...] = (20.0, 20.0, 12.0, 4.0, 4.0, 2.0)

GRAVITY_M_S2 = np.array([0.0, 0.0, -9.81])


def joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """
    Return the lower and upper joint limits on q.

    :return: (lower, upper) in rad.
    """
    lower = np.array([row.lower_rad for row in DH_TABLE])
    upper = np.array([row.upper_rad for row in DH_TABLE])
    return lower, upper


def dh_transform(a_m: float, alpha_rad: float, d_m: float, theta_rad: float) -> np.ndarray:
    """
    Return the standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha) of Eq. 23 (corrected).

    :param a_m: link length a_i.
    :param alpha_rad: link twist alpha_i.
    :param d_m: link offset d_i.
    :param theta_rad: joint angle theta_i (including the offset).
    :return: 4x4 homogeneous transform.
    """
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    ct, st = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([
        [ct, -ca * st, sa * st, a_m * ct],
        [st, ca * ct, -sa * ct, a_m * st],
        [0.0, sa, ca, d_m],
        [0.0, 0.0, 0.0, 1.0],
    ])


def dh_forward_kinematics(q: np.ndarray) -> list[np.ndarray]:
    """
    Chain the DH transforms of Table 1 with plain numpy (an oracle for the Pinocchio model).

    :param q: joint positions (6,) in rad.
    :return: the seven transforms base->{0}..{6}; the last one is the tool centre point.
    """
    transforms = [np.eye(4)]
    for row, qi in zip(DH_TABLE, np.asarray(q, dtype=float)):
        step = dh_transform(row.a_m, row.alpha_rad, row.d_m, qi + row.theta_offset_rad)
        transforms.append(transforms[-1] @ step)
    return transforms
