"""
The damped inverse of the TCP Jacobian and the symmetric mass matrix, for the control code.

:class:`DampedInverse` solves ``J x = rhs`` with damped least squares near a singularity, with
the compiled one-sided Jacobi SVD of :mod:`~sr4c_contour.core.control.kernels` that the
task-space step kernels use too; :func:`mass_matrix` is CRBA's upper triangle made symmetric.
"""

import numpy as np
import pinocchio as pin

from sr4c_contour.core.control.kernels import (
    damped_solve, damping_squared, jacobi_svd, singular_values, symmetric_from_upper)
from sr4c_contour.core.control.validation import ControllerInputError
from sr4c_contour.core.robot.model import RobotModel


class DampedInverse:
    """
    Solve J x = rhs, with damped least squares near a singularity (one SVD, many solves).

    With the SVD ``J = U diag(s) V^T``, ``x = V diag(s / (s^2 + l^2)) U^T rhs`` where
    ``l^2 = (1 - (s_min / s0)^2) l_max^2`` below the threshold s0 and 0 above it, so away from
    singularities this is the exact inverse. The SVD is the compiled one-sided Jacobi of
    :mod:`~sr4c_contour.core.control.kernels`, the same the task-space step kernels use.

    :param jacobian: (6, 6).
    :raises ControllerInputError: when the SVD does not converge (e.g. a non-finite J).
    """

    def __init__(self, jacobian: np.ndarray) -> None:
        """Decompose J."""
        jacobian = np.ascontiguousarray(jacobian, dtype=float)
        self._av, self._v, self._s = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
        if jacobi_svd(jacobian, self._av, self._v) < 0:
            raise ControllerInputError(
                f'the SVD of the TCP Jacobian did not converge: {jacobian.tolist()}')
        self.s_min = singular_values(self._av, self._s)
        self._damping2 = damping_squared(self.s_min)

    @property
    def singular_values(self) -> np.ndarray:
        """Return the singular values of J (6,), in the order of V's columns (unsorted)."""
        return self._s.copy()

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """
        Return x with J x = rhs (damped near a singularity).

        :param rhs: (6,).
        :return: x (6,).
        """
        out = np.empty(6)
        damped_solve(self._av, self._v, self._s, self._damping2,
                     np.ascontiguousarray(rhs, dtype=float), out)
        return out


def damped_inverse_solve(jacobian: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    """
    Solve J x = rhs once (:class:`DampedInverse`).

    :param jacobian: (6, 6).
    :param rhs: (6,).
    :return: (x, smallest singular value).
    """
    inverse = DampedInverse(jacobian)
    return inverse.solve(rhs), inverse.s_min


def mass_matrix(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """
    Return M(q) of a model, symmetric (CRBA fills the upper triangle).

    :param model: the robot model.
    :param q: joint positions (6,), rad.
    :return: (6, 6) mass matrix, kg m^2.
    """
    mass = np.empty((model.nv, model.nv))
    symmetric_from_upper(pin.crba(model.model, model.data, q), mass)
    return mass
