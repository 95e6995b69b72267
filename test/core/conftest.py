"""Oracles shared by the core tests of arms from their URDF."""

import math
from typing import Callable

import numpy as np
import pytest

#: (a, alpha, d) of Universal Robots' published UR5 DH table, m and rad.
UR5_DH = (
    (0.0, math.pi / 2, 0.089159), (-0.425, 0.0, 0.0), (-0.39225, 0.0, 0.0),
    (0.0, math.pi / 2, 0.10915), (0.0, -math.pi / 2, 0.09465), (0.0, 0.0, 0.0823))


def _dh(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]])


def _ur5_dh_tool0(q: np.ndarray) -> np.ndarray:
    transform = np.diag([-1.0, -1.0, 1.0, 1.0])  # base_link -> base of the URDF: Rz(pi)
    for (a, alpha, d), theta in zip(UR5_DH, q):
        transform = transform @ _dh(a, alpha, d, theta)
    return transform


@pytest.fixture(scope='session')
def ur5_dh_tool0() -> Callable[[np.ndarray], np.ndarray]:
    """
    Return the UR5's tool0 pose in its URDF's base_link frame from the published DH chain.

    Standard DH ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` per joint, written here in plain numpy;
    example-robot-data's ``base_link`` is the DH base turned by pi about z, ``tool0`` the DH
    frame 6.

    :return: q (6,) -> 4x4 transform.
    """
    return _ur5_dh_tool0
