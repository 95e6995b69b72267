"""
Tests of the compiled control kernels against independent oracles (numpy, LAPACK, Pinocchio).

The laws' step kernels are tested through the laws (test_controllers.py: Eq. 28, gravity at
rest, the closed-loop oracles); here the pieces they are made of: the Jacobi SVD and the damped
inverse against numpy's LAPACK SVD, log3 against Pinocchio's, the mass matrix against the
robot model's, the torque limits against numpy's clip.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.control.kernels import (
    limit_into, MAX_DAMPING, orientation_error, rotation_defects, SINGULAR_VALUE_THRESHOLD)
from sr4c_contour.core.control.task_space import DampedInverse, mass_matrix
from sr4c_contour.core.control.validation import ControllerInputError
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q
from sr4c_contour.core.robot.model import RobotModel


def _matrices():
    """Yield 6x6 matrices of every kind a Jacobian can be: regular, ill-conditioned, singular."""
    rng = np.random.default_rng(7)
    yield rng.normal(size=(6, 6))
    model = RobotModel()
    for _ in range(5):
        yield model.tcp_jacobian(rng.uniform(model.lower_limits_rad, model.upper_limits_rad))
    u, _, vt = np.linalg.svd(rng.normal(size=(6, 6)))
    for smallest in (1e-3, 1e-9, 0.0):
        yield u @ np.diag([3.0, 2.0, 1.0, 0.5, 0.2, smallest]) @ vt
    rank_four = rng.normal(size=(6, 4)) @ rng.normal(size=(4, 6))
    yield rank_four


@pytest.mark.parametrize('matrix', list(_matrices()))
def test_damped_inverse_matches_the_lapack_svd(matrix):
    """Singular values, s_min and the (damped) solution as numpy's SVD gives them."""
    inverse = DampedInverse(matrix)
    u, s, vt = np.linalg.svd(matrix)
    scale = s[0]
    np.testing.assert_allclose(np.sort(inverse.singular_values)[::-1], s, rtol=0.0,
                               atol=1e-13 * scale)
    assert inverse.s_min == pytest.approx(s[-1], rel=0.0, abs=1e-13 * scale)
    rhs = np.linspace(-1.0, 2.0, 6)
    s_min = s[-1]
    damping2 = (0.0 if s_min >= SINGULAR_VALUE_THRESHOLD else
                (1.0 - (s_min / SINGULAR_VALUE_THRESHOLD) ** 2) * MAX_DAMPING ** 2)
    expected = vt.T @ ((u.T @ rhs) * s / (s * s + damping2))
    if damping2 == 0.0:
        np.testing.assert_allclose(matrix @ inverse.solve(rhs), rhs, rtol=0.0, atol=1e-11)
    # Tolerance: the kernel forms V diag(1 / (s^2 + l^2)) (J V)^T rhs; J V carries rounding
    # of eps |J| in every column, which the smallest s^2 + l^2 amplifies (for l = 0 the
    # usual eps cond(J) |x| bound of a solve; with damping at most eps |J| |rhs| / l^2).
    amplification = np.max(1.0 / (s * s + damping2))
    tolerance = 4.0 * np.finfo(float).eps * scale * np.linalg.norm(rhs) * amplification
    np.testing.assert_allclose(inverse.solve(rhs), expected, rtol=0.0, atol=tolerance)


def test_damped_inverse_refuses_a_non_finite_jacobian():
    """A NaN in J does not converge: a ControllerInputError, not a silent NaN command."""
    matrix = np.eye(6)
    matrix[2, 3] = math.nan
    with pytest.raises(ControllerInputError, match='did not converge'):
        DampedInverse(matrix)


def _rotations():
    rng = np.random.default_rng(3)
    for _ in range(20):
        yield pin.exp3(rng.normal(size=3))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    for angle in (0.0, 1e-12, 1e-8, 1e-6, 1e-3, 0.5, 3.0, math.pi - 5e-3, math.pi - 1e-6):
        yield pin.exp3(angle * axis)
    for angle in (math.pi - 5e-3, math.pi - 1e-5):
        yield pin.exp3(angle * np.array([0.0, 0.0, 1.0]))


@pytest.mark.parametrize('rotation', list(_rotations()))
def test_orientation_error_is_pinocchios_log3(rotation):
    """log3(R_d R^T) as Pinocchio computes it, at every angle from 0 to near pi."""
    actual = pin.exp3(np.array([0.3, -0.2, 0.1]))
    desired = rotation @ actual
    out = np.empty(3)
    orientation_error(desired, actual, out)
    expected = pin.log3(desired @ actual.T)
    # Near pi the axis comes from the diagonal: precision sqrt(eps) there (both methods).
    angle = np.linalg.norm(expected)
    tolerance = 1e-12 if angle < math.pi - 1e-2 else 1e-6
    np.testing.assert_allclose(out, expected, rtol=0.0, atol=tolerance)
    # and it is a logarithm: exp3 of it gives R_d R^T back
    np.testing.assert_allclose(pin.exp3(out), desired @ actual.T, rtol=0.0, atol=1e-6)


def test_rotation_defects_measure_orthonormality_and_handedness():
    """R^T R - I and det R of a rotation, a scaled and a reflected one."""
    rotation = pin.exp3(np.array([0.4, 0.1, -0.7]))
    deviation, determinant = rotation_defects(rotation)
    assert deviation < 1e-15 and determinant == pytest.approx(1.0, abs=1e-15)
    deviation, determinant = rotation_defects(1.001 * rotation)
    assert deviation == pytest.approx(1.001 ** 2 - 1.0, rel=1e-12)
    assert rotation_defects(rotation @ np.diag([1.0, 1.0, -1.0]))[1] == pytest.approx(-1.0)


def test_mass_matrix_is_the_robot_models():
    """The symmetrised CRBA of the control code equals RobotModel.dynamics's (np.triu)."""
    model = RobotModel()
    rng = np.random.default_rng(11)
    for q in [DEFAULT_SEED_Q] + [rng.uniform(model.lower_limits_rad, model.upper_limits_rad)
                                 for _ in range(5)]:
        expected = model.dynamics(q, np.zeros(6)).mass_matrix
        np.testing.assert_array_equal(mass_matrix(model, q), expected)


def test_limit_into_is_numpy_clip_and_reports_saturation():
    """Clipping as np.clip; saturated only when some |tau| exceeds its limit strictly."""
    limits = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    out = np.empty(6)
    inside = np.array([1.0, -2.0, 0.5, 0.0, -4.9, 6.0])
    assert not limit_into(inside, limits, out)
    np.testing.assert_array_equal(out, inside)
    beyond = np.array([1.5, -2.5, 0.5, 0.0, -4.9, 7.0])
    assert limit_into(beyond, limits, out)
    np.testing.assert_array_equal(out, np.clip(beyond, -limits, limits))
