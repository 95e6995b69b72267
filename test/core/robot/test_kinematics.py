"""
Inverse kinematics, the default tool orientation and the path feasibility check.

Oracles: the numpy DH chain of Table 1 (every IK solution is re-checked with it, not with the
Pinocchio model the solver used), the pose of forward kinematics at a known q, the paper's
lemniscate with the claims of PAPER-NOTES.md.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.robot.inverse_kinematics import (
    DEFAULT_SEED_Q, InverseKinematicsError, KinematicsInputError, solve_ik)
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import check_path_feasibility, PathInfeasibleError
from sr4c_contour.core.robot.tables import dh_forward_kinematics
from sr4c_contour.core.robot.tool_orientation import HOME_ROTATION, tool_orientation

LEMNISCATE_X_M = 0.420
LEMNISCATE_Z0_M = 0.715
LEMNISCATE_A_M = 0.100
CROSSING_M = np.array([LEMNISCATE_X_M, 0.0, LEMNISCATE_Z0_M])


@pytest.fixture(scope='module')
def model() -> RobotModel:
    """Build the nominal robot once for the module."""
    return RobotModel()


def lemniscate(count: int = 316) -> tuple[np.ndarray, np.ndarray]:
    """Return (t, points (N, 3)) of Bernoulli's lemniscate, t_i = 2 pi i / (N - 1)."""
    t = 2.0 * math.pi * np.arange(count) / (count - 1)
    denominator = 1.0 + np.sin(t) ** 2
    y = LEMNISCATE_A_M * np.cos(t) / denominator
    z = LEMNISCATE_Z0_M + LEMNISCATE_A_M * np.sin(t) * np.cos(t) / denominator
    return t, np.column_stack([np.full(count, LEMNISCATE_X_M), y, z])


@pytest.fixture(scope='module')
def lemniscate_report(model):
    """Feasibility report of the paper's lemniscate with the default orientation."""
    t, points = lemniscate()
    return check_path_feasibility(model, points, tool_orientation(), parameters=t,
                                  parameter_name='t')


def _assert_pose_by_dh(q: np.ndarray, position_m: np.ndarray, rotation: np.ndarray,
                       tolerance: float) -> None:
    """Check a solution with the numpy DH chain, independent of the solver's model."""
    tcp = dh_forward_kinematics(q)[-1]
    assert np.linalg.norm(tcp[:3, 3] - position_m) <= tolerance
    assert np.linalg.norm(pin.log3(rotation @ tcp[:3, :3].T)) <= tolerance


def test_tool_orientation_pitches_the_tool_axis_up(model):
    """Pitch 0 is the q = 0 orientation; +45 deg tilts the tool axis to (1, 0, 1)/sqrt 2."""
    _, home = model.tcp_pose(np.zeros(6))
    np.testing.assert_allclose(tool_orientation(0.0), home, atol=1e-12)
    np.testing.assert_allclose(HOME_ROTATION, home, atol=1e-12)
    rotation = tool_orientation()
    np.testing.assert_allclose(rotation[:, 2], [math.sqrt(0.5), 0.0, math.sqrt(0.5)],
                               atol=1e-15)
    # The pitch is a rotation about world y: the y axis of the tool is unchanged.
    np.testing.assert_allclose(rotation[:, 1], home[:, 1], atol=1e-12)
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-15)
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(KinematicsInputError, match='pitch_rad'):
        tool_orientation(math.nan)


def test_ik_round_trip_on_random_reachable_poses(model):
    """Poses from FK of random q near the seed are solved to 1e-10 (checked by numpy DH)."""
    rng = np.random.default_rng(11)
    solved = 0
    while solved < 100:
        q_true = DEFAULT_SEED_Q + rng.normal(0.0, 0.3, 6)
        # Skip poses near a singularity: there q is ill-determined (error ~ residual / sigma).
        if np.linalg.svd(model.tcp_jacobian(q_true), compute_uv=False)[-1] < 0.02:
            continue
        position, rotation = model.tcp_pose(q_true)
        result = solve_ik(model, position, rotation, DEFAULT_SEED_Q)
        assert result.position_error_m <= 1e-10
        assert result.orientation_error_rad <= 1e-10
        assert result.iterations <= 100
        # The DH chain and the URDF model agree to ~1e-15, so 2e-10 bounds the residual twice.
        _assert_pose_by_dh(result.q, position, rotation, 2e-10)
        # Close to the seed, on the seed's branch, the solution is the q we started from;
        # residual 1e-10 over sigma_min >= 0.02 bounds the q error by 5e-9.
        np.testing.assert_allclose(result.q, q_true, atol=1e-8)
        solved += 1


def test_ik_from_the_singular_home_pose_still_converges(model):
    """Even seeded at q = 0 (wrist singular) the adaptive damping converges."""
    q_true = np.array([0.1, -0.2, 0.3, 0.2, 0.7, -0.1])
    position, rotation = model.tcp_pose(q_true)
    result = solve_ik(model, position, rotation, np.zeros(6))
    assert result.position_error_m <= 1e-10 and result.orientation_error_rad <= 1e-10
    _assert_pose_by_dh(result.q, position, rotation, 2e-10)


def test_ik_unreachable_point_raises_with_the_distance_left(model):
    """A point 2 m away cannot be reached: InverseKinematicsError names the distance left."""
    with pytest.raises(InverseKinematicsError, match=r'unreachable.* mm') as info:
        solve_ik(model, np.array([2.0, 0.0, 0.7]), tool_orientation())
    error = info.value
    assert error.reason == 'unreachable'
    # The arm reaches about 0.7 m from the shoulder: more than a metre is left.
    assert error.position_error_m > 1.0
    assert error.iterations <= 100


def test_ik_joint_limit_modes(model):
    """A pose that needs joint 2 at 85 deg (limit 80): reject names it, ignore returns it."""
    q_true = np.array([0.1, math.radians(85.0), 0.3, 0.2, 0.8, 0.1])
    position, rotation = model.tcp_pose(q_true)
    seed = q_true + 0.05
    result = solve_ik(model, position, rotation, seed, joint_limits='ignore')
    np.testing.assert_allclose(result.q, q_true, atol=1e-8)
    with pytest.raises(InverseKinematicsError,
                       match=r'joint 2 beyond its upper limit by 5 deg') as info:
        solve_ik(model, position, rotation, seed)
    assert info.value.reason == 'joint_limit' and info.value.joint == 2
    assert info.value.excess_rad == pytest.approx(math.radians(5.0), abs=1e-8)
    # Clipping keeps every iterate inside the limits, so this pose cannot be reached.
    with pytest.raises(InverseKinematicsError, match='unreachable') as info:
        solve_ik(model, position, rotation, seed, joint_limits='clip')
    assert model.within_limits(info.value.q).all()


def test_ik_clip_mode_solves_poses_inside_the_limits(model):
    """With clipping a pose inside the limits is still solved, from a seed outside them."""
    q_true = np.array([0.2, -0.3, 0.4, -0.2, 0.9, 0.3])
    position, rotation = model.tcp_pose(q_true)
    seed = q_true.copy()
    seed[4] = math.radians(-40.0)  # below joint 5's -30 deg limit: clipped first
    result = solve_ik(model, position, rotation, seed, joint_limits='clip')
    assert model.within_limits(result.q).all()
    _assert_pose_by_dh(result.q, position, rotation, 2e-10)


@pytest.mark.parametrize('kwargs, match', [
    ({'position_m': np.zeros(2)}, 'position_m'),
    ({'position_m': np.array([0.4, math.nan, 0.7])}, 'non-finite'),
    ({'rotation': np.eye(3) * 2.0}, 'rotation matrix'),
    ({'rotation': np.diag([1.0, 1.0, -1.0])}, 'det'),
    ({'rotation': np.eye(2)}, r'shape \(3, 3\)'),
    ({'q_seed': np.zeros(5)}, 'q_seed'),
    ({'joint_limits': 'wrap'}, 'joint_limits'),
    ({'tolerance_m': 0.0}, 'tolerance_m'),
    ({'damping': -1.0}, 'damping'),
    ({'max_iterations': 0}, 'max_iterations'),
])
def test_ik_rejects_bad_input(model, kwargs, match):
    """Badly shaped or invalid arguments raise KinematicsInputError naming the argument."""
    arguments = {'position_m': CROSSING_M, 'rotation': tool_orientation(),
                 'q_seed': DEFAULT_SEED_Q}
    arguments.update(kwargs)
    keys = ('position_m', 'rotation', 'q_seed')
    position, rotation, seed = (arguments.pop(key) for key in keys)
    with pytest.raises(KinematicsInputError, match=match):
        solve_ik(model, position, rotation, seed, **arguments)


def test_lemniscate_is_feasible_with_the_default_orientation(model, lemniscate_report):
    """PAPER-NOTES.md: cond(J) <= 12 and joint 5 within [48, 61] deg along the whole path."""
    report = lemniscate_report
    _, points = lemniscate()
    assert report.q.shape == (316, 6)
    # Measured: max cond 11.67, min singular value 0.156, joint 5 in [48.13, 60.95] deg.
    assert report.max_condition_number <= 12.0
    low, high = report.joint_range_rad(5)
    assert math.radians(48.0) <= low and high <= math.radians(61.0)
    assert report.min_singular_value > 0.15
    # The reported numbers are those of the Jacobian at the reported q (numpy's own cond).
    jacobians = [model.tcp_jacobian(q).copy() for q in report.q]
    np.testing.assert_allclose(report.condition_numbers, np.linalg.cond(jacobians), rtol=1e-9)
    # "Every joint far from its limits": measured >= 57.8 deg (joint 3).
    assert report.min_joint_margin_rad > math.radians(45.0)
    # One continuous branch: consecutive samples are < 2 mm apart, so joints move little.
    assert report.max_joint_step_rad < 0.02
    for q, point in zip(report.q, points):
        _assert_pose_by_dh(q, point, tool_orientation(), 2e-10)


def test_far_point_raises_with_index_and_reason(model):
    """A path with a point at x = 2 m is refused, naming the index, t, point and the reason."""
    t, points = lemniscate()
    points[100] = [2.0, 0.0, 0.7]
    with pytest.raises(PathInfeasibleError,
                       match=r'index 100 \(t = 1\.99\d*\), point \[2000\.0, 0\.0, 700\.0\] mm: '
                             r'unreachable, IK did not converge \(1\d\d\d(\.\d+)? mm') as info:
        check_path_feasibility(model, points, tool_orientation(), parameters=t,
                               parameter_name='t')
    error = info.value
    assert error.index == 100 and error.reason == 'unreachable'
    assert error.parameter == pytest.approx(t[100])
    np.testing.assert_array_equal(error.point_m, [2.0, 0.0, 0.7])


def test_tool_normal_to_the_plane_is_flagged_near_the_crossing(model):
    """Holding the tool normal to the plane x = 420 mm: the wrist is singular at the crossing."""
    t, points = lemniscate()
    report = check_path_feasibility(model, points, HOME_ROTATION, min_singular_value=0.0)
    worst = report.worst_singular_index
    # Measured: sigma_min 2.3e-4 (cond 7.5e3) at the sample nearest the crossing (1.4 mm off).
    assert np.linalg.norm(points[worst] - CROSSING_M) < 2e-3
    assert report.min_singular_value < 1e-3
    assert abs(report.q[worst, 4]) < math.radians(1.0)  # joint 5 near 0: wrist aligned
    with pytest.raises(PathInfeasibleError, match=r'near a singularity') as info:
        check_path_feasibility(model, points, HOME_ROTATION, min_singular_value=1e-3,
                               parameters=t, parameter_name='t')
    error = info.value
    assert error.reason == 'singular'
    assert worst in error.offending_indices
    assert np.linalg.norm(error.point_m - CROSSING_M) < 5e-3
    assert f'index {error.index} (t = ' in str(error)
    # The default threshold (0.02) flags it too, while the pitched orientation passes it.
    with pytest.raises(PathInfeasibleError, match='below the margin 0.02'):
        check_path_feasibility(model, points, HOME_ROTATION)


def test_tool_pitched_down_leaves_joint_5_limit(model):
    """Pitching the tool 45 deg down instead puts joint 5 beyond its -30 deg lower limit."""
    t, points = lemniscate()
    with pytest.raises(PathInfeasibleError,
                       match=r'index 0 \(u = 0\), point \[420\.0, 100\.0, 715\.0\] mm: joint 5 '
                             r'beyond its lower limit by 2\d\.\d+ deg') as info:
        check_path_feasibility(model, points, tool_orientation(-math.pi / 4.0),
                               parameters=t)
    assert info.value.reason == 'joint_limit'


def test_joint_margin_is_enforced(model, lemniscate_report):
    """A margin larger than the path keeps is reported as 'within x deg of its limit'."""
    _, points = lemniscate()
    kept = lemniscate_report.min_joint_margin_rad
    joint = lemniscate_report.worst_margin_joint
    pattern = rf'joint {joint} within [\d.]+ deg of its (upper|lower) limit'
    with pytest.raises(PathInfeasibleError, match=pattern) as info:
        check_path_feasibility(model, points, tool_orientation(),
                               joint_margin_rad=kept + math.radians(1.0))
    error = info.value
    # The message names the first offending sample and the worst one.
    assert error.index == error.offending_indices[0]
    assert lemniscate_report.worst_margin_index in error.offending_indices
    assert (f'the worst at index {lemniscate_report.worst_margin_index} (joint {joint}, '
            in str(error))
    # Just below the kept margin the same path passes.
    check_path_feasibility(model, points, tool_orientation(),
                           joint_margin_rad=kept - math.radians(0.01))


def test_feasibility_rejects_bad_input(model):
    """Shapes of positions, rotations and parameters are checked."""
    _, points = lemniscate(10)
    with pytest.raises(KinematicsInputError, match='positions_m'):
        check_path_feasibility(model, points[:, :2], tool_orientation())
    with pytest.raises(KinematicsInputError, match=r'\(10, 3, 3\)'):
        check_path_feasibility(model, points, np.zeros((9, 3, 3)))
    bad = np.broadcast_to(tool_orientation(), (10, 3, 3)).copy()
    bad[4] *= 2.0
    with pytest.raises(KinematicsInputError, match=r'rotation\[4\]'):
        check_path_feasibility(model, points, bad)
    with pytest.raises(KinematicsInputError, match='parameters'):
        check_path_feasibility(model, points, tool_orientation(), parameters=np.zeros(3))
    with pytest.raises(KinematicsInputError, match='joint_margin_rad'):
        check_path_feasibility(model, points, tool_orientation(), joint_margin_rad=-0.1)


def test_per_point_rotations_are_followed(model):
    """With (N, 3, 3) rotations each sample gets its own orientation."""
    _, points = lemniscate(20)
    pitches = np.linspace(math.pi / 5.0, math.pi / 3.0, 20)
    rotations = np.array([tool_orientation(pitch) for pitch in pitches])
    report = check_path_feasibility(model, points, rotations)
    for q, point, rotation in zip(report.q, points, rotations):
        _assert_pose_by_dh(q, point, rotation, 2e-10)


def test_tcp_position_is_the_position_of_tcp_pose_bit_for_bit(model):
    """tcp_position (the TCP frame only) gives the same bits as tcp_pose (every frame)."""
    joints = np.random.default_rng(8).uniform(-3.0, 3.0, (200, 6))
    positions = [model.tcp_position(q) for q in joints]
    for q, position in zip(joints, positions):
        assert np.array_equal(position, model.tcp_pose(q)[0])
    # Copies, not views of the model's workspace: later calls left each one alone.
    assert len({p.tobytes() for p in positions}) == 200
