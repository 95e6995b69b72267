"""
The task-space laws on a redundant arm (example-robot-data's Panda, 7 joints).

Oracles: Pinocchio's ABA (forward dynamics, never the package's formulas) for the task-space
acceleration a torque produces, ``J a + J-dot v``; a KKT system solved with numpy for the
least-kinetic-energy joint velocity; and a simulation of the arm with ABA for the posture.
"""

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.control.damped_inverse import mass_matrix
from sr4c_contour.core.control.redundancy import (
    null_space_transpose, PostureTask, redundant_terms, task_space_inertia, WeightedInverse)
from sr4c_contour.core.control.references import TaskReference
from sr4c_contour.core.control.registry import build_controller
from sr4c_contour.core.control.validation import ControllerInputError
from sr4c_contour.core.robot.description import load_description
from sr4c_contour.core.robot.model import RobotModel

PANDA = 'example-robot-data:panda_description/urdf/panda.urdf'
READY = np.array([-0.13, -0.45, 0.33, -2.64, -0.1, 2.98, 1.1])
TASK_LAWS = ('local_frame_ccc', 'classic_ccc', 'cartesian_ct')


@pytest.fixture(scope='module')
def panda() -> RobotModel:
    return RobotModel.from_description(load_description(PANDA, 'panda_hand_tcp'))


def _states(model: RobotModel, count: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = READY + rng.uniform(-0.3, 0.3, model.nv)
        yield q, rng.normal(0.0, 0.5, model.nv), rng.normal(0.0, 5.0, model.nv)


def _task_acceleration(model: RobotModel, q, v, tau) -> np.ndarray:
    """Return J a + J-dot v with a from Pinocchio's ABA."""
    accel = pin.aba(model.model, model.data, q, v, tau)
    state = model.tcp_state(q, v)
    return state.jacobian @ accel + state.bias_acceleration


def test_the_projected_torque_gives_no_task_acceleration(panda):
    """J M^-1 N^T tau0 = 0: ABA with and without N^T tau0 gives the same TCP acceleration."""
    for q, v, tau0 in _states(panda, 20):
        jacobian, mass = panda.tcp_jacobian(q), mass_matrix(panda, q)
        lam, inverse_mass_jt = task_space_inertia(jacobian, mass)
        projected = null_space_transpose(jacobian, lam, inverse_mass_jt) @ tau0
        tau = panda.gravity(q)
        difference = (_task_acceleration(panda, q, v, tau + projected)
                      - _task_acceleration(panda, q, v, tau))
        # the same tau0 unprojected moves the TCP by metres per s^2: the test can fail
        moved = (_task_acceleration(panda, q, v, tau + tau0)
                 - _task_acceleration(panda, q, v, tau))
        assert np.linalg.norm(moved) > 1.0
        assert np.linalg.norm(difference) < 1e-10 * np.linalg.norm(moved)
        # and it does move the joints (the posture task is not projected away entirely)
        assert np.linalg.norm(pin.aba(panda.model, panda.data, q, v, tau + projected)
                              - pin.aba(panda.model, panda.data, q, v, tau)) > 1e-3


def test_the_weighted_inverse_is_the_least_kinetic_energy_solution(panda):
    """J_bar rhs solves J x = rhs with the least x^T M x (a KKT system as the oracle)."""
    rng = np.random.default_rng(5)
    for q, _, _ in _states(panda, 10):
        jacobian, mass = panda.tcp_jacobian(q), mass_matrix(panda, q)
        rhs = rng.normal(size=6)
        kkt = np.block([[mass, jacobian.T], [jacobian, np.zeros((6, 6))]])
        oracle = np.linalg.solve(kkt, np.concatenate([np.zeros(panda.nv), rhs]))[:panda.nv]
        x = WeightedInverse(jacobian, mass).solve(rhs)
        np.testing.assert_allclose(jacobian @ x, rhs, rtol=0.0, atol=1e-10)
        np.testing.assert_allclose(x, oracle, rtol=0.0, atol=1e-9 * np.linalg.norm(oracle))


def _hold_reference(model: RobotModel, q: np.ndarray, offset_m: np.ndarray = np.zeros(3)
                    ) -> TaskReference:
    """Return a setpoint at the TCP pose of q (+ an offset), at rest, on a path along y."""
    position, rotation = model.tcp_pose(q)
    return TaskReference(
        t_s=0.0, path_u=0.0, position_m=position + offset_m, velocity_m_s=np.zeros(3),
        acceleration_m_s2=np.zeros(3), rotation=rotation,
        path_derivatives=np.array([[0.0, 0.1, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        plane_normal=np.array([1.0, 0.0, 0.0]))


@pytest.mark.parametrize('name', TASK_LAWS)
def test_every_task_law_commands_its_task_acceleration_on_the_panda(panda, name):
    """ABA of the command gives back a_cmd; the posture torque leaves it unchanged."""
    q0 = READY
    for q, v, _ in _states(panda, 5, seed=11):
        v = 0.1 * v
        reference = _hold_reference(panda, q, offset_m=np.array([3e-4, -2e-4, 1e-4]))
        outputs = []
        for rest in (q0, q0 + 0.4):
            controller = build_controller(name, panda)
            controller.posture = PostureTask(tuple(rest), bandwidth_hz=2.0)
            controller.reset(q0, 0.0)
            out = controller.compute(q, v, reference, 1e-3)
            assert not out.saturated
            achieved = _task_acceleration(panda, q, v, out.tau_nm)
            scale = max(1.0, np.abs(out.task_acceleration_cmd).max())
            np.testing.assert_allclose(achieved, out.task_acceleration_cmd, rtol=0.0,
                                       atol=1e-9 * scale)
            np.testing.assert_allclose(out.terms.total(), out.tau_requested_nm, rtol=0.0,
                                       atol=1e-9)
            outputs.append(out)
        # another rest posture changes the torque, not the task acceleration
        assert np.linalg.norm(outputs[0].tau_nm - outputs[1].tau_nm) > 1e-3
        np.testing.assert_allclose(outputs[0].task_acceleration_cmd,
                                   outputs[1].task_acceleration_cmd, rtol=0.0, atol=1e-12)


def test_the_posture_converges_to_rest_by_a_pure_self_motion(panda):
    """
    Hold the TCP still; the rest posture is q0 moved along a self-motion: the arm goes there.

    The arm is simulated with Pinocchio's ABA (semi-implicit Euler, 1 kHz) under the
    controller's torque; the TCP stays put while the joints travel to the rest posture.
    """
    q0 = READY.copy()
    jacobian = panda.tcp_jacobian(q0)
    self_motion = np.linalg.svd(jacobian)[2][-1]  # the kernel of J at q0
    # rest posture: 0.2 rad along the self-motion manifold (integrated, so J-consistent)
    rest = q0.copy()
    for _ in range(200):
        direction = np.linalg.svd(panda.tcp_jacobian(rest))[2][-1]
        rest = rest + 0.001 * np.sign(direction @ self_motion) * direction
    start_position, _ = panda.tcp_pose(q0)
    end_position, _ = panda.tcp_pose(rest)
    assert np.linalg.norm(end_position - start_position) < 1e-5
    controller = build_controller('local_frame_ccc', panda)
    controller.posture = PostureTask(tuple(rest), bandwidth_hz=2.0, damping_ratio=1.0)
    controller.reset(q0, 0.0)
    reference = _hold_reference(panda, q0)
    q, v, dt = q0.copy(), np.zeros(panda.nv), 1e-3
    drift = 0.0
    for _ in range(3000):
        tau = controller.compute(q, v, reference, dt).tau_nm
        v = v + dt * pin.aba(panda.model, panda.data, q, v, tau)
        q = q + dt * v
        drift = max(drift, float(np.linalg.norm(panda.tcp_position(q) - start_position)))
    initial = np.linalg.norm(rest - q0)
    assert initial > 0.15
    assert np.linalg.norm(rest - q) < 0.05 * initial
    assert drift < 1e-4  # the TCP held to well under the self-motion's 0.2 rad


def test_redundant_terms_refuse_a_missing_posture_and_bad_values(panda):
    q, v = READY, np.zeros(7)
    with pytest.raises(ControllerInputError, match='reset'):
        redundant_terms(panda.tcp_jacobian(q), mass_matrix(panda, q), q, v, None)
    with pytest.raises(ControllerInputError, match='bandwidth_hz must be > 0'):
        PostureTask(tuple(q), bandwidth_hz=0.0)
    with pytest.raises(ControllerInputError, match='rest posture has 6 joints, the arm 7'):
        redundant_terms(panda.tcp_jacobian(q), mass_matrix(panda, q), q, v,
                        PostureTask(tuple(q[:6])))
