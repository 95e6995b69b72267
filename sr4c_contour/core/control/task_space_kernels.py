"""
The compiled task-space inverse dynamics the task-space laws end their step with.

A law's step kernel (in its module under ``laws/``) computes its linear acceleration command
and calls :func:`task_space_tail`, which adds the orientation task and solves
``tau = M J^-1 (a_cmd - J-dot v) + h`` with the damped inverse of
:mod:`~sr4c_contour.core.control.kernels`, splits the torque into its terms and adds the
joint-space compensation. Everything goes into one output row (:data:`OUT_SIZE`), which the
Python side of :class:`~sr4c_contour.core.control.task_space.TaskSpaceController` cuts into the
fields of its :class:`~sr4c_contour.core.control.references.ControlOutput`.

A law's step runs inside :func:`task_space_step`, bound to the law's kernel: the local frame
(:func:`~sr4c_contour.core.geometry.local_frame_rules.frame_kernel`), its rates, the law and
the torque limits in one compiled call per control step.

The setpoint arrives packed (:attr:`TaskReference.packed`, layout ``REF_*`` below) and the
Pinocchio results as the arrays Pinocchio returns: one argument per array is what a compiled
call costs. A law kernel's arguments are ``(gains, ref, frame, rates, *RobotState,
*LawInputs, out)``: the two named tuples below say what each position is, so a caller builds
them by name and unpacks them into the call.
"""

import math
from typing import NamedTuple

import numpy as np

from sr4c_contour.core.control.kernels import (
    damped_solve, damping_squared, frame_rates, jacobi_svd, limit_into, orientation_error,
    rotation_defects, singular_values, symmetric_from_upper)
from sr4c_contour.core.geometry.local_frame import SOURCE_FRENET
from sr4c_contour.core.geometry.local_frame_rules import frame_kernel, FRAME_OK, SOURCES
from sr4c_contour.core.jit import bound_kernel, kernel

# Layout of TaskReference.packed: (start, stop) of each field.
REF_T, REF_U = 0, 1
REF_POSITION = (2, 5)
REF_VELOCITY = (5, 8)
REF_ACCELERATION = (8, 11)
REF_ROTATION = (11, 20)
REF_DERIVATIVES = (20, 29)
REF_ANGULAR_VELOCITY = (29, 32)
REF_ANGULAR_ACCELERATION = (32, 35)
REF_SIZE = 35

# Layout of the output row: (start, stop) of each field.
OUT_TAU_REQUESTED = (0, 6)
OUT_TRACKING_ERROR = (6, 9)
OUT_CONTOUR_COMPONENTS = (9, 12)
OUT_ORIENTATION_ERROR = (12, 15)
OUT_TASK_COMMAND = (15, 21)
OUT_INTEGRAL = (21, 24)
OUT_FEEDBACK = (24, 30)
OUT_FEEDFORWARD = (30, 36)
OUT_LEARNED = (36, 42)
OUT_MIN_SINGULAR_VALUE = 42
OUT_TAU = (43, 49)
OUT_SIZE = 49


class RobotState(NamedTuple):
    """
    The arm at (q, v) as a law's step kernel takes it: after the frame rates, in this order.

    :param position: TCP position X (3,), world, m.
    :param rotation: TCP rotation R (3, 3).
    :param twist: TCP twist (6,), linear first, LOCAL_WORLD_ALIGNED.
    :param jacobian: TCP Jacobian (6, 6), LOCAL_WORLD_ALIGNED.
    :param bias: J-dot v (6,), classical.
    :param mass_upper: M with (at least) its upper triangle (6, 6).
    :param nonlinear: h = C v + g (6,).
    """

    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray
    jacobian: np.ndarray
    bias: np.ndarray
    mass_upper: np.ndarray
    nonlinear: np.ndarray


class LawInputs(NamedTuple):
    """
    What a law's step kernel takes after the arm's state, in this order (before ``out``).

    :param compensation: joint torques added to the request (6,), N m.
    :param learned: learned linear feed-forward (3,).
    :param has_learned: whether ``learned`` is used.
    :param state: the law's state, updated in place (its integrals; may be empty).
    :param freeze: the previous command saturated (integrals hold).
    :param dt: control period, s.
    """

    compensation: np.ndarray
    learned: np.ndarray
    has_learned: bool
    state: np.ndarray
    freeze: bool
    dt: float


#: The frame code of a Frenet frame (:data:`SOURCES`): its rates need the torsion twist,
#: which :func:`task_space_step` leaves to the caller.
FRENET_CODE = SOURCES.index(SOURCE_FRENET)


@kernel
def reference_defects(ref):
    """
    Check a packed setpoint: whether every entry is finite, and its rotation's defects.

    :param ref: packed setpoint (:data:`REF_SIZE`,).
    :return: (all finite, max |R^T R - I|, det R); the last two only when all are finite.
    """
    for i in range(ref.shape[0]):
        if not math.isfinite(ref[i]):
            return False, 0.0, 0.0
    deviation, determinant = rotation_defects(
        ref[REF_ROTATION[0]:REF_ROTATION[1]].reshape((3, 3)))
    return True, deviation, determinant


@kernel
def matrix_vector(matrix, vector, out):
    """
    Write matrix @ vector into out, summing in the order of the columns.

    :param matrix: (n, m).
    :param vector: (m,).
    :param out: (n,), written (may not alias vector).
    """
    for i in range(matrix.shape[0]):
        total = 0.0
        for j in range(matrix.shape[1]):
            total += matrix[i, j] * vector[j]
        out[i] = total


@kernel
def tracking_errors(ref, frame_matrix, position, twist, out, e_dot):
    """
    Write e = X - X_d and eps = T e into the output row, e' = X' - X_d' into e_dot.

    :param ref: packed setpoint (:data:`REF_SIZE`,).
    :param frame_matrix: T (3, 3), rows b, n, t.
    :param position: TCP position X (3,).
    :param twist: TCP twist (6,), linear first, LOCAL_WORLD_ALIGNED.
    :param out: output row, written at OUT_TRACKING_ERROR and OUT_CONTOUR_COMPONENTS.
    :param e_dot: (3,), written.
    """
    e0 = OUT_TRACKING_ERROR[0]
    for i in range(3):
        out[e0 + i] = position[i] - ref[REF_POSITION[0] + i]
        e_dot[i] = twist[i] - ref[REF_VELOCITY[0] + i]
    c0 = OUT_CONTOUR_COMPONENTS[0]
    for i in range(3):
        out[c0 + i] = (frame_matrix[i, 0] * out[e0] + frame_matrix[i, 1] * out[e0 + 1]
                       + frame_matrix[i, 2] * out[e0 + 2])


@kernel
def task_space_tail(linear, ref, rotation, twist, jacobian, bias, mass_upper, nonlinear,
                    kp_o, kd_o, learned, has_learned, compensation, out):
    """
    Orientation task, task-space inverse dynamics, torque terms and compensation.

    ``alpha = w_d' + k_p,o e_R + k_d,o (w_d - w)``, ``a_cmd = [linear (+ learned); alpha]``,
    ``a = J^-1 (a_cmd - J-dot v)`` (damped near a singularity), ``tau_law = M a + h``; the
    feedback term ``M J^-1 [linear - X_d''; alpha - w_d']``, the learned term
    ``M J^-1 [learned; 0]``, the feed-forward the rest of tau_law; the request
    ``tau_law + compensation``.

    :param linear: the law's linear acceleration command (3,), without the learned part.
    :param ref: packed setpoint.
    :param rotation: TCP rotation R (3, 3).
    :param twist: TCP twist (6,).
    :param jacobian: TCP Jacobian (6, 6).
    :param bias: J-dot v (6,), classical.
    :param mass_upper: M with (at least) its upper triangle (6, 6).
    :param nonlinear: h = C v + g (6,).
    :param kp_o: orientation stiffness, 1/s^2.
    :param kd_o: orientation damping, 1/s.
    :param learned: learned linear feed-forward (3,).
    :param has_learned: whether ``learned`` is used.
    :param compensation: joint torques added to the request (6,), N m.
    :param out: output row, written from OUT_ORIENTATION_ERROR on, and OUT_TAU_REQUESTED.
    :return: the Jacobi sweeps of the SVD (-1: it did not converge).
    """
    desired = ref[REF_ROTATION[0]:REF_ROTATION[1]].reshape((3, 3))
    o0 = OUT_ORIENTATION_ERROR[0]
    orientation_error(desired, rotation, out[o0:o0 + 3])
    task = out[OUT_TASK_COMMAND[0]:OUT_TASK_COMMAND[1]]
    feedback = np.empty(6)
    for i in range(3):
        task[i] = linear[i] + learned[i] if has_learned else linear[i]
        feedback[i] = linear[i] - ref[REF_ACCELERATION[0] + i]
        alpha = ref[REF_ANGULAR_ACCELERATION[0] + i]
        angular = (alpha + kp_o * out[o0 + i]
                   + kd_o * (ref[REF_ANGULAR_VELOCITY[0] + i] - twist[3 + i]))
        task[3 + i] = angular
        feedback[3 + i] = angular - alpha
    av, v, s = np.empty((6, 6)), np.empty((6, 6)), np.empty(6)
    sweeps = jacobi_svd(jacobian, av, v)
    s_min = singular_values(av, s)
    out[OUT_MIN_SINGULAR_VALUE] = s_min
    damping2 = damping_squared(s_min)
    mass = np.empty((6, 6))
    symmetric_from_upper(mass_upper, mass)
    rhs, solution = np.empty(6), np.empty(6)
    for i in range(6):
        rhs[i] = task[i] - bias[i]
    damped_solve(av, v, s, damping2, rhs, solution)
    tau_law, tau_feedback = np.empty(6), np.empty(6)
    matrix_vector(mass, solution, tau_law)
    damped_solve(av, v, s, damping2, feedback, solution)
    matrix_vector(mass, solution, tau_feedback)
    tau_learned = out[OUT_LEARNED[0]:OUT_LEARNED[1]]
    tau_learned[:] = 0.0
    if has_learned:
        for i in range(6):
            rhs[i] = learned[i] if i < 3 else 0.0
        damped_solve(av, v, s, damping2, rhs, solution)
        matrix_vector(mass, solution, tau_learned)
    for i in range(6):
        law = tau_law[i] + nonlinear[i]
        out[OUT_FEEDBACK[0] + i] = tau_feedback[i]
        out[OUT_FEEDFORWARD[0] + i] = law - tau_feedback[i] - tau_learned[i]
        out[OUT_TAU_REQUESTED[0] + i] = law + compensation[i]
    return sweeps


def task_space_step(gains, ref, plane, has_plane, previous, has_previous, rules, frame, rates,
                    position, rotation, twist, jacobian, bias, mass_upper, nonlinear,
                    compensation, learned, has_learned, state, freeze, dt, limits, out):
    """
    One control step of a task-space law: local frame, frame rates, the law, torque limits.

    Bound to a law's step kernel as the global ``law_step`` (:func:`bound_step`). The frame
    comes from ``frame_kernel`` on the setpoint's r', r'', r''' with the tracker's state
    (``LocalFrameTracker.kernel_arguments``), the rates from ``frame_rates``; then the law's
    kernel and ``limit_into`` (the limited torque at :data:`OUT_TAU`). When the frame kernel
    refuses the point, or the frame is a Frenet frame (whose rates need the torsion twist,
    computed in Python), it returns before the law runs and nothing but ``frame`` is written:
    the caller then takes its general path, which raises the frame's error or adds the twist.

    The law's arguments (``gains``, ``ref``, then ``position`` to ``dt``) are those of its
    kernel (:func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step`);
    the frame and its rates, which that kernel takes, are made here:

    :param plane: unit plane normal (3,) (read only with ``has_plane``).
    :param has_plane: whether the path is planar.
    :param previous: the previous frame's matrix (3, 3) (read only with ``has_previous``).
    :param has_previous: whether there is a previous frame.
    :param rules: (4,) the frame kernel's options (``kernel_rules``).
    :param frame: (3, 3), written: the frame T, rows b, n, t.
    :param rates: (5, 3), written: the frame rates.
    :param limits: the effort limits (6,), N m.
    :param out: the output row (:data:`OUT_SIZE`,), the limited torque at :data:`OUT_TAU`.
    :return: (frame status ``FRAME_*``, the SVD's Jacobi sweeps (-1: no convergence),
        saturated, signed curvature, binormal source code, tangent order).
    """
    d = ref[REF_DERIVATIVES[0]:REF_DERIVATIVES[1]].reshape((3, 3))
    status, curvature, source, order, _ = frame_kernel(
        d, True, plane, has_plane, previous, has_previous, rules[0], rules[1], rules[2],
        rules[3], frame)
    if status != FRAME_OK or source == FRENET_CODE:
        return status, 0, False, curvature, source, order
    frame_rates(d, ref[REF_VELOCITY[0]:REF_VELOCITY[1]],
                ref[REF_ACCELERATION[0]:REF_ACCELERATION[1]], rates)
    sweeps = law_step(gains, ref, frame, rates, position, rotation, twist,  # noqa: F821
                      jacobian, bias, mass_upper, nonlinear, compensation, learned,
                      has_learned, state, freeze, dt, out)
    saturated = limit_into(out[OUT_TAU_REQUESTED[0]:OUT_TAU_REQUESTED[1]], limits,
                           out[OUT_TAU[0]:OUT_TAU[1]])
    return status, sweeps, saturated, curvature, source, order


def bound_step(law_step):
    """
    Return :func:`task_space_step` compiled with ``law_step`` as the law (once per kernel).

    The compiled copy is named after the kernel's module and name, so two laws share it only
    when they share their kernel. (As for every kernel, numba's cache checks the source of
    this module only: a law kernel outside the core must be cached apart, see
    :mod:`sr4c_contour.core.jit`.)

    :param law_step: a law's compiled step kernel (the arguments of
        :func:`~sr4c_contour.core.control.laws.local_frame_ccc.local_frame_ccc_step`).
    :return: the compiled step.
    """
    function = law_step.py_func
    name = f'{function.__module__}.{function.__qualname__}'.replace('.', '_')
    return bound_kernel(task_space_step, f'{name}_task_space_step', law_step=law_step)
