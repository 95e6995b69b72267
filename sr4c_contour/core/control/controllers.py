"""
Control laws of the experiment: measured state and setpoint in, joint torques out.

Every controller implements :class:`Controller`: ``reset(q0, t0)`` and
``compute(q, v, reference, dt_s) -> ControlOutput``. Each owns its own :class:`RobotModel`
(pass ``model.scaled(...)`` for model error), its own :class:`LocalFrameTracker`, clips its
torques to the model's effort limits (reporting ``saturated``) and raises
:class:`ControllerInputError` on malformed input. Gains are SI, in frozen dataclasses that
raise :class:`GainError` when out of range; task-space gains are given as bandwidths,
``k_p = w^2`` and ``k_d = 2 zeta w`` with ``w = 2 pi f``.

Conventions (shared with :mod:`sr4c_contour.core.geometry.local_frame`): e = X - X_d (actual minus
desired, the paper's Section 3); T has rows (b, n, t) and eps = T e = (eps_b, eps_n, eps_t);
the contour error vector is the part of e orthogonal to t. The orientation error is
``e_R = log3(R_d R^T)`` in world axes: it points from the actual to the desired orientation,
so it enters the command with a plus sign.

The controllers (names for :func:`build_controller`):

- ``local_frame_ccc``, :class:`LocalFrameCrossCoupledController`: the paper's modified
  cross-coupled control in the local task frame (Section 3, Eqs. 24-33).
- ``cartesian_ct``, :class:`CartesianComputedTorqueController`: the same task-space inverse
  dynamics with isotropic world-frame gains and no integral action.
- ``classic_ccc``, :class:`ClassicCrossCoupledController`: Koren's cross-coupled control, a
  contour-error loop (Eq. 7 vector) added on top of per-axis Cartesian PD loops.
- ``joint_pd``, :class:`JointPdGravityController`: independent joint PD with gravity
  compensation tracking the inverse kinematics of the setpoint.

The sampled loops are only as good as their sample rate: a bandwidth ``f`` held by a
zero-order hold of period ``T`` behaves like the continuous design while ``2 pi f T`` is small
(at 1 kHz the 20 Hz default has ``w T = 0.13``; a critically damped loop loses stability near
``w T ~ 1``, i.e. about 160 Hz at 1 kHz).
"""

from dataclasses import dataclass, field, fields
import math
from numbers import Real
from typing import Any, Callable, Optional, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack as _lapack

from sr4c_contour.core.errors import ControlError
from sr4c_contour.core.geometry.local_frame import LocalFrame, LocalFrameError, LocalFrameTracker
from sr4c_contour.core.robot.kinematics import (DEFAULT_SEED_Q, InverseKinematicsError,
                                                KinematicsInputError, solve_ik)
from sr4c_contour.core.robot.model import RobotModel

#: Below this smallest singular value of the (mixed-unit) TCP Jacobian the task-space
#: controllers switch from the exact inverse to a damped least-squares inverse. Along the
#: paper's lemniscate with the default tool pitch the smallest singular value stays above
#: 0.156 (see :mod:`sr4c_contour.core.robot.kinematics`), so the damping never acts there.
SINGULAR_VALUE_THRESHOLD = 0.01
#: Largest damping of the damped least-squares inverse, reached at an exact singularity.
MAX_DAMPING = 0.01
#: Below this |r'| (m per unit parameter) the path speed is treated as zero.
_MIN_PARAMETRIC_SPEED = 1e-12
_ROTATION_TOLERANCE = 1e-6

BANDWIDTH_RANGE_HZ = (0.1, 200.0)
DAMPING_RATIO_RANGE = (0.3, 2.0)
INTEGRAL_GAIN_RANGE_PER_S = (0.0, 1000.0)
INTEGRAL_LIMIT_RANGE_M = (1e-9, 0.1)
COUPLING_GAIN_RANGE = (0.0, 100.0)
JOINT_KP_RANGE_NM_PER_RAD = (0.0, 1e5)
JOINT_KD_RANGE_NM_S_PER_RAD = (0.0, 1e3)

#: Joint PD defaults: about 10 Hz, critically damped, per joint, from the diagonal of M at the
#: IK seed q = (0, 0, 0, 0, 0.6, 0) (M_ii = 0.107, 0.346, 0.064, 1.3e-3, 4.1e-4, 5e-5 kg m^2):
#: k_p = M_ii (2 pi 10 Hz)^2, k_d = 2 M_ii (2 pi 10 Hz), to three digits. Joint 2 carries the
#: arm and is stiffest (1.37 N m per mrad); the wrist is very light, so its gains are tiny.
DEFAULT_JOINT_KP_NM_PER_RAD = (422.0, 1368.0, 254.0, 5.18, 1.61, 0.197)
DEFAULT_JOINT_KD_NM_S_PER_RAD = (13.4, 43.5, 8.08, 0.165, 0.0512, 0.00628)


class ControllerInputError(ControlError):
    """A controller was given a state or a setpoint of the wrong shape or with NaN/inf."""


class GainError(ControlError):
    """A gain is missing, not a finite number, or outside its allowed range."""


class ControllerNameError(ControlError):
    """:func:`build_controller` was asked for a controller that does not exist."""


# ----------------------------------------------------------------------------- validation


def _array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float array of the given shape.

    :param value: array-like.
    :param shape: expected shape.
    :param name: name used in the error message.
    :return: a float64 array (a copy when a conversion was needed).
    :raises ControllerInputError: on a wrong shape or a non-finite entry.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ControllerInputError(f'{name} must be a numeric array of shape {shape}, '
                                   f'got {value!r}') from error
    if array.shape != shape:
        raise ControllerInputError(f'{name} must have shape {shape}, got shape {array.shape}')
    if not _all_finite(array):
        raise ControllerInputError(f'{name} has non-finite entries: {array.tolist()}')
    return array


def _all_finite(array: np.ndarray) -> bool:
    """Tell whether every entry is finite (math.isfinite: 0.3 us for 9 values, numpy 2 us)."""
    return all(map(math.isfinite, array.ravel().tolist()))


def _rotation_defects(rotation: np.ndarray) -> tuple[float, float]:
    """
    Return max |R^T R - I| and det R of a 3x3 matrix, on Python floats.

    :param rotation: (3, 3) finite array.
    :return: (deviation from orthonormality, determinant).
    """
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    columns = ((a, d, g), (b, e, h), (c, f, i))
    deviation = 0.0
    for j, x in enumerate(columns):
        for k in range(j, 3):
            y = columns[k]
            gram = x[0] * y[0] + x[1] * y[1] + x[2] * y[2]
            deviation = max(deviation, abs(gram - (1.0 if j == k else 0.0)))
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return deviation, determinant


def _frozen(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return a validated read-only copy of ``value``."""
    array = np.array(_array(value, shape, name), dtype=float)
    array.setflags(write=False)
    return array


def _scalar(value: Any, name: str) -> float:
    """Return ``value`` as a finite float or raise :class:`ControllerInputError`."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ControllerInputError(f'{name} must be a finite number, got {value!r}')
    return float(value)


def _check_gain(name: str, value: Any, low: float, high: float, unit: str = '') -> float:
    """
    Validate one scalar gain against its closed range.

    :param name: gain name used in the message.
    :param value: the gain.
    :param low: smallest allowed value.
    :param high: largest allowed value.
    :param unit: unit for the message.
    :return: the gain as a float.
    :raises GainError: when it is not a finite number in [low, high].
    """
    suffix = f' {unit}' if unit else ''
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise GainError(f'{name} must be a finite number in [{low:g}, {high:g}]{suffix}, '
                        f'got {value!r}')
    if not low <= value <= high:
        raise GainError(f'{name} = {value!r}{suffix} is outside the allowed range '
                        f'[{low:g}, {high:g}]{suffix}')
    return float(value)


def _omega(bandwidth_hz: float) -> float:
    return 2.0 * math.pi * bandwidth_hz


# ------------------------------------------------------------------------ setpoint / output


@dataclass(frozen=True, eq=False, kw_only=True)
class TaskReference:
    """
    The setpoint of one control period: desired TCP motion, tool orientation and path geometry.

    Every array is validated (shape, finite) and stored read-only; construct it with keywords.

    :param t_s: time of the setpoint, s.
    :param path_u: path parameter u of the desired point.
    :param position_m: desired TCP position X_d (3,), world, m.
    :param velocity_m_s: X_d' (3,), m/s.
    :param acceleration_m_s2: X_d'' (3,), m/s^2.
    :param rotation: desired tool orientation world_R_tcp (3, 3).
    :param path_derivatives: rows r'(u), r''(u), r'''(u) (3, 3) at ``path_u``, for the local
        frame and its rates (the units are those of u; only their ratios with the velocity
        matter).
    :param angular_velocity_rad_s: desired tool angular velocity (3,), world, rad/s.
    :param angular_acceleration_rad_s2: its derivative (3,), rad/s^2.
    :param plane_normal: unit normal of the path plane for planar paths, used as the fixed
        binormal of the local frame, or None for the (sign-continuous) Frenet frame.
    :raises ControllerInputError: on a wrong shape, a non-finite entry or a rotation that is
        not orthonormal with det +1 (within 1e-6).
    """

    t_s: float
    path_u: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    rotation: np.ndarray
    path_derivatives: np.ndarray
    angular_velocity_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_acceleration_rad_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    plane_normal: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        """Validate and freeze every field."""
        object.__setattr__(self, 't_s', _scalar(self.t_s, 'reference.t_s'))
        object.__setattr__(self, 'path_u', _scalar(self.path_u, 'reference.path_u'))
        for name, shape in (('position_m', (3,)), ('velocity_m_s', (3,)),
                            ('acceleration_m_s2', (3,)), ('rotation', (3, 3)),
                            ('path_derivatives', (3, 3)), ('angular_velocity_rad_s', (3,)),
                            ('angular_acceleration_rad_s2', (3,))):
            object.__setattr__(self, name, _frozen(getattr(self, name), shape,
                                                   f'reference.{name}'))
        deviation, determinant = _rotation_defects(self.rotation)
        if deviation > _ROTATION_TOLERANCE or determinant <= 0.0:
            raise ControllerInputError(
                f'reference.rotation must be a rotation matrix (R^T R = I within '
                f'{_ROTATION_TOLERANCE:g}, det +1), got deviation {deviation:.3g}, '
                f'det {determinant:.6g}')
        if self.plane_normal is not None:
            normal = _frozen(self.plane_normal, (3,), 'reference.plane_normal')
            x, y, z = normal.tolist()
            if not math.sqrt(x * x + y * y + z * z) > 0.0:
                raise ControllerInputError('reference.plane_normal must be non-zero, got '
                                           f'{normal.tolist()}')
            object.__setattr__(self, 'plane_normal', normal)

    @classmethod
    def _trusted(cls, *, t_s: float, path_u: float, position_m: np.ndarray,
                 velocity_m_s: np.ndarray, acceleration_m_s2: np.ndarray, rotation: np.ndarray,
                 path_derivatives: np.ndarray,
                 plane_normal: Optional[np.ndarray] = None) -> 'TaskReference':
        """
        Build a reference from values its caller computed itself, with a cheaper check.

        Private to the in-process closed loop
        (:func:`sr4c_contour.core.experiment.closed_loop.run_closed_loop`): its setpoints come
        from the
        package's own curve and time law, so the shapes are right by construction, and the
        rotation and plane normal are the run's, checked by the public constructor at the
        first step. Only finiteness is checked, by one sum (finite only if every term is);
        when that fails the public constructor runs and raises its usual error. Everything
        else (read-only copies, zero angular terms) is as with the public constructor; it
        saves ~14 us per step. Anything received from outside goes through the public one.

        :param t_s: as for the public constructor.
        :param path_u: as for the public constructor.
        :param position_m: (3,) float array.
        :param velocity_m_s: (3,) float array.
        :param acceleration_m_s2: (3,) float array.
        :param rotation: (3, 3) rotation matrix already accepted once.
        :param path_derivatives: (3, 3) float array.
        :param plane_normal: (3,) non-zero float array already accepted once, or None.
        :return: the reference.
        :raises ControllerInputError: as the public constructor, on a non-finite value.
        """
        arrays = [position_m, velocity_m_s, acceleration_m_s2, rotation, path_derivatives]
        if plane_normal is not None:
            arrays.append(plane_normal)
        total = float(t_s) + float(path_u)
        for array in arrays:
            total += sum(array.ravel().tolist())
        if not math.isfinite(total):
            return cls(t_s=t_s, path_u=path_u, position_m=position_m, velocity_m_s=velocity_m_s,
                       acceleration_m_s2=acceleration_m_s2, rotation=rotation,
                       path_derivatives=path_derivatives, plane_normal=plane_normal)
        reference = object.__new__(cls)
        set_field = object.__setattr__
        set_field(reference, 't_s', float(t_s))
        set_field(reference, 'path_u', float(path_u))
        for name, value in (('position_m', position_m), ('velocity_m_s', velocity_m_s),
                            ('acceleration_m_s2', acceleration_m_s2), ('rotation', rotation),
                            ('path_derivatives', path_derivatives),
                            ('plane_normal', plane_normal)):
            if value is not None:
                value = np.array(value, dtype=float)
                value.setflags(write=False)
            set_field(reference, name, value)
        set_field(reference, 'angular_velocity_rad_s', _ZERO3)
        set_field(reference, 'angular_acceleration_rad_s2', _ZERO3)
        return reference


@dataclass(frozen=True, eq=False)
class ControlOutput:
    """
    Result of one :meth:`Controller.compute` call: the torque command and what a logger wants.

    :param tau_nm: joint torques to apply (6,), N m, clipped to the effort limits.
    :param tau_requested_nm: the torques before clipping (6,), N m.
    :param saturated: True when any joint was clipped.
    :param tracking_error_m: e = X - X_d (3,), world, m.
    :param contour_components_m: eps = T e = (eps_b, eps_n, eps_t) (3,), m.
    :param frame: the local frame T was built from.
    :param orientation_error_rad: e_R = log3(R_d R^T) (3,), world, rad.
    :param task_acceleration_cmd: commanded [X''; w'] (6,) for the task-space controllers
        (zeros for the joint PD), m/s^2 and rad/s^2.
    :param contour_integral_m_s: the world-frame contour-error integral fed back (3,), m s
        (zeros without integral action).
    :param min_singular_value: smallest singular value of the TCP Jacobian at q.
    :param q_desired_rad: joint setpoint of the joint PD (6,), None for task-space control.
    """

    tau_nm: np.ndarray
    tau_requested_nm: np.ndarray
    saturated: bool
    tracking_error_m: np.ndarray
    contour_components_m: np.ndarray
    frame: LocalFrame
    orientation_error_rad: np.ndarray
    task_acceleration_cmd: np.ndarray
    contour_integral_m_s: np.ndarray
    min_singular_value: float
    q_desired_rad: Optional[np.ndarray] = None

    @property
    def contour_error_m(self) -> float:
        """
        Return |(eps_b, eps_n)|, the tangent-line contour error estimate (Eq. 7).

        :return: contour error in m.
        """
        return float(math.hypot(self.contour_components_m[0], self.contour_components_m[1]))


@runtime_checkable
class Controller(Protocol):
    """State and setpoint in, joint torques out."""

    name: str

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Forget the internal state (integrals, frame history, IK warm start) before a run.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        """

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference,
                dt_s: float) -> ControlOutput:
        """
        Compute the torque command for one control period.

        :param q: measured joint positions (6,), rad.
        :param v: measured joint velocities (6,), rad/s.
        :param reference: setpoint of this period.
        :param dt_s: control period, s (used by integral action).
        :return: the command and diagnostics.
        """


# ---------------------------------------------------------------------------------- gains


@dataclass(frozen=True)
class LocalFrameGains:
    """
    Gains of :class:`LocalFrameCrossCoupledController` (ranges checked, :class:`GainError`).

    :param contour_bandwidth_hz: natural frequency of the contour loop (normal and binormal,
        k_b = k_n), 0.1..200 Hz; default 20.
    :param tangent_bandwidth_hz: natural frequency of the tangential loop, 0.1..200 Hz;
        default 10.
    :param damping_ratio: damping ratio of both translational loops, 0.3..2; default 1.
    :param contour_integral_gain_per_s: k_i in 1/s, 0 = off, 0..1000 and below the
        Routh-Hurwitz bound 2 zeta w_c. The integral enters as ``-k_p,c k_i z`` with z the
        integral of the contour error vector, so the normal loop is the PID
        ``k_p,c (eps + k_i int eps) + k_d,c eps'`` with characteristic polynomial
        ``s^3 + k_d s^2 + k_p s + k_p k_i`` (stable iff k_i < k_d = 2 zeta w_c); k_i ~ w_c / 5
        adds a slow pole near -k_i without disturbing the PD response much. Default 0.
    :param integral_limit_m: anti-windup bound: the integral may command at most the
        equivalent of this contour offset, ``|k_i z| <= limit``, 1e-9..0.1 m; default 1 mm.
    :param orientation_bandwidth_hz: natural frequency of the tool orientation loop,
        0.1..200 Hz; default 10.
    :param orientation_damping_ratio: its damping ratio, 0.3..2; default 1.
    """

    contour_bandwidth_hz: float = 20.0
    tangent_bandwidth_hz: float = 10.0
    damping_ratio: float = 1.0
    contour_integral_gain_per_s: float = 0.0
    integral_limit_m: float = 1e-3
    orientation_bandwidth_hz: float = 10.0
    orientation_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        """Check every gain against its range."""
        _check_gain('contour_bandwidth_hz', self.contour_bandwidth_hz, *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('tangent_bandwidth_hz', self.tangent_bandwidth_hz, *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('damping_ratio', self.damping_ratio, *DAMPING_RATIO_RANGE)
        _check_gain('contour_integral_gain_per_s', self.contour_integral_gain_per_s,
                    *INTEGRAL_GAIN_RANGE_PER_S, '1/s')
        _check_gain('integral_limit_m', self.integral_limit_m, *INTEGRAL_LIMIT_RANGE_M, 'm')
        _check_gain('orientation_bandwidth_hz', self.orientation_bandwidth_hz,
                    *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('orientation_damping_ratio', self.orientation_damping_ratio,
                    *DAMPING_RATIO_RANGE)
        bound = 2.0 * self.damping_ratio * _omega(self.contour_bandwidth_hz)
        if self.contour_integral_gain_per_s >= bound:
            raise GainError(
                f'contour_integral_gain_per_s = {self.contour_integral_gain_per_s!r} 1/s makes '
                f'the contour loop unstable: it must be below 2 zeta w_c = {bound:.6g} 1/s '
                f'(Routh-Hurwitz for contour_bandwidth_hz = {self.contour_bandwidth_hz!r}, '
                f'damping_ratio = {self.damping_ratio!r}); about w_c / 5 = {bound / 10:.3g} '
                f'is a sensible value')

    @property
    def contour_kp_per_s2(self) -> float:
        """Return k_p,c = w_c^2 in 1/s^2."""
        return _omega(self.contour_bandwidth_hz) ** 2

    @property
    def contour_kd_per_s(self) -> float:
        """Return k_d,c = 2 zeta w_c in 1/s."""
        return 2.0 * self.damping_ratio * _omega(self.contour_bandwidth_hz)

    @property
    def tangent_kp_per_s2(self) -> float:
        """Return k_p,t = w_t^2 in 1/s^2."""
        return _omega(self.tangent_bandwidth_hz) ** 2

    @property
    def tangent_kd_per_s(self) -> float:
        """Return k_d,t = 2 zeta w_t in 1/s."""
        return 2.0 * self.damping_ratio * _omega(self.tangent_bandwidth_hz)

    @property
    def orientation_kp_per_s2(self) -> float:
        """Return k_p,o = w_o^2 in 1/s^2."""
        return _omega(self.orientation_bandwidth_hz) ** 2

    @property
    def orientation_kd_per_s(self) -> float:
        """Return k_d,o = 2 zeta_o w_o in 1/s."""
        return 2.0 * self.orientation_damping_ratio * _omega(self.orientation_bandwidth_hz)


@dataclass(frozen=True)
class CartesianGains:
    """
    Gains of :class:`CartesianComputedTorqueController`: isotropic, the same on every axis.

    :param bandwidth_hz: natural frequency of the position loop on every world axis,
        0.1..200 Hz; default 20 (the local-frame controller's contour bandwidth).
    :param damping_ratio: 0.3..2; default 1.
    :param orientation_bandwidth_hz: 0.1..200 Hz; default 10.
    :param orientation_damping_ratio: 0.3..2; default 1.
    """

    bandwidth_hz: float = 20.0
    damping_ratio: float = 1.0
    orientation_bandwidth_hz: float = 10.0
    orientation_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        """Check every gain against its range."""
        _check_gain('bandwidth_hz', self.bandwidth_hz, *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('damping_ratio', self.damping_ratio, *DAMPING_RATIO_RANGE)
        _check_gain('orientation_bandwidth_hz', self.orientation_bandwidth_hz,
                    *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('orientation_damping_ratio', self.orientation_damping_ratio,
                    *DAMPING_RATIO_RANGE)


@dataclass(frozen=True)
class ClassicCccGains:
    """
    Gains of :class:`ClassicCrossCoupledController`.

    The per-axis loops act on every world axis; the coupling loop acts on the contour error
    vector only, so the normal-plane stiffness is ``w_a^2 + W_c w_cc^2`` (with the defaults,
    two 10 Hz loops and W_c = 1: about 14 Hz) and the tangential one ``w_a^2``.

    :param axis_bandwidth_hz: natural frequency of each per-axis PD loop, 0.1..200 Hz;
        default 10.
    :param damping_ratio: of the per-axis loops, 0.3..2; default 1.
    :param coupling_gain: W_c, dimensionless, 0..100 (0 = plain per-axis PD); default 1.
    :param coupling_bandwidth_hz: natural frequency of the contour-error compensator
        C_c(s) = K_p,c + K_d,c s, 0.1..200 Hz; default 10.
    :param coupling_damping_ratio: of the compensator, 0.3..2; default 1.
    :param orientation_bandwidth_hz: 0.1..200 Hz; default 10.
    :param orientation_damping_ratio: 0.3..2; default 1.
    """

    axis_bandwidth_hz: float = 10.0
    damping_ratio: float = 1.0
    coupling_gain: float = 1.0
    coupling_bandwidth_hz: float = 10.0
    coupling_damping_ratio: float = 1.0
    orientation_bandwidth_hz: float = 10.0
    orientation_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        """Check every gain against its range."""
        _check_gain('axis_bandwidth_hz', self.axis_bandwidth_hz, *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('damping_ratio', self.damping_ratio, *DAMPING_RATIO_RANGE)
        _check_gain('coupling_gain', self.coupling_gain, *COUPLING_GAIN_RANGE)
        _check_gain('coupling_bandwidth_hz', self.coupling_bandwidth_hz,
                    *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('coupling_damping_ratio', self.coupling_damping_ratio,
                    *DAMPING_RATIO_RANGE)
        _check_gain('orientation_bandwidth_hz', self.orientation_bandwidth_hz,
                    *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('orientation_damping_ratio', self.orientation_damping_ratio,
                    *DAMPING_RATIO_RANGE)


@dataclass(frozen=True)
class JointPdGains:
    """
    Gains of :class:`JointPdGravityController`, per joint.

    :param kp_nm_per_rad: stiffness of joints 1..6, N m/rad, each in 0..1e5; default
        :data:`DEFAULT_JOINT_KP_NM_PER_RAD` (about 10 Hz on the diagonal of M).
    :param kd_nm_s_per_rad: damping of joints 1..6, N m s/rad, each in 0..1e3; default
        :data:`DEFAULT_JOINT_KD_NM_S_PER_RAD` (critical damping at 10 Hz).
    """

    kp_nm_per_rad: tuple[float, ...] = DEFAULT_JOINT_KP_NM_PER_RAD
    kd_nm_s_per_rad: tuple[float, ...] = DEFAULT_JOINT_KD_NM_S_PER_RAD

    def __post_init__(self) -> None:
        """Check the shapes and ranges and store the gains as tuples of floats."""
        for name, (low, high), unit in (
                ('kp_nm_per_rad', JOINT_KP_RANGE_NM_PER_RAD, 'N m/rad'),
                ('kd_nm_s_per_rad', JOINT_KD_RANGE_NM_S_PER_RAD, 'N m s/rad')):
            values = getattr(self, name)
            if np.ndim(values) != 1 or len(values) != 6:
                raise GainError(f'{name} must have 6 entries (one per joint), got {values!r}')
            checked = tuple(_check_gain(f'{name}[{index}]', value, low, high, unit)
                            for index, value in enumerate(values))
            object.__setattr__(self, name, checked)

    @classmethod
    def from_bandwidth(cls, model: RobotModel, q: np.ndarray, bandwidth_hz: float = 10.0,
                       damping_ratio: float = 1.0) -> 'JointPdGains':
        """
        Derive per-joint gains from the diagonal of M(q): k_p = M_ii w^2, k_d = 2 zeta M_ii w.

        :param model: robot model giving M.
        :param q: configuration (6,), rad.
        :param bandwidth_hz: natural frequency, 0.1..200 Hz.
        :param damping_ratio: 0.3..2.
        :return: the gains.
        :raises GainError: for a bandwidth or damping ratio out of range.
        :raises ControllerInputError: for a malformed q.
        """
        _check_gain('joint_bandwidth_hz', bandwidth_hz, *BANDWIDTH_RANGE_HZ, 'Hz')
        _check_gain('damping_ratio', damping_ratio, *DAMPING_RATIO_RANGE)
        q = _array(q, (6,), 'q')
        inertia = np.diag(model.dynamics(q, np.zeros(6)).mass_matrix)
        omega = _omega(bandwidth_hz)
        return cls(tuple(inertia * omega ** 2), tuple(2.0 * damping_ratio * omega * inertia))


# ------------------------------------------------------------------------- path kinematics


@dataclass(frozen=True)
class FrameKinematics:
    """
    Rates of the unit tangent of the desired path, from r', r'', r''' and the time law.

    The angular velocity is that of the rotation-minimising frame, ``w = t x t'``: it turns t
    along the path without twisting about it. For a planar path whose binormal is the plane
    normal this *is* the local frame's angular velocity (kappa |v| b); for a Frenet frame it
    differs by the torsion twist about t, which does not change the gain matrix
    ``T^T diag(k, k, k_t) T`` (it depends on t only).

    :param tangent: unit tangent r'/|r'| (3,); zeros when |r'| vanishes.
    :param u_dot: du/dt.
    :param u_ddot: d^2u/dt^2.
    :param tangent_rate: dt/dt (3,), 1/s.
    :param tangent_acceleration: d^2t/dt^2 (3,), 1/s^2.
    :param angular_velocity: w = t x t' (3,), rad/s.
    :param angular_acceleration: w' = t x t'' (3,), rad/s^2.
    """

    tangent: np.ndarray
    u_dot: float
    u_ddot: float
    tangent_rate: np.ndarray
    tangent_acceleration: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray


_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return a x b for 3-vectors (numpy's general ``cross`` costs about 15 us a call)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


# The per-step 3-vector algebra below runs on Python floats: numpy costs 0.4-1 us per
# operation on a (3,) array, several times the arithmetic. The operations and their order are
# those of the array expressions they replace (written in the comments).

def _fcross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _fdot(a: tuple, b: tuple) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def frame_kinematics(path_derivatives: np.ndarray, velocity_m_s: np.ndarray,
                     acceleration_m_s2: np.ndarray) -> FrameKinematics:
    """
    Differentiate the unit tangent of the desired path with respect to time.

    With ``v_d = r' u'`` and ``a_d = r'' u'^2 + r' u''``: ``u' = v_d . r' / |r'|^2``,
    ``u'' = (a_d - r'' u'^2) . r' / |r'|^2``. With ``Q = I - t t^T`` and ``s = |r'|``,
    ``t_u = Q r'' / s`` and ``t_uu = (Q r''' - t (t_u . r'') - 2 (t . r'') t_u) / s``; then
    ``t' = t_u u'`` and ``t'' = t_uu u'^2 + t_u u''``. (u''' is not needed: it only moves the
    point along t.) Where |r'| vanishes (rest points of rest-to-rest paths) every rate is zero.

    :param path_derivatives: rows r', r'', r''' (3, 3).
    :param velocity_m_s: X_d' (3,).
    :param acceleration_m_s2: X_d'' (3,).
    :return: the rates.
    """
    (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = np.asarray(path_derivatives,
                                                          dtype=float).tolist()
    speed = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    if speed <= _MIN_PARAMETRIC_SPEED:
        return FrameKinematics(_ZERO3, 0.0, 0.0, _ZERO3, _ZERO3, _ZERO3, _ZERO3)
    vx, vy, vz = np.asarray(velocity_m_s, dtype=float).tolist()
    ax, ay, az = np.asarray(acceleration_m_s2, dtype=float).tolist()
    speed2 = speed ** 2
    tx, ty, tz = x1 / speed, y1 / speed, z1 / speed
    u_dot = (vx * x1 + vy * y1 + vz * z1) / speed2
    # (a_d - r'' u'^2) . r'
    u_dot2 = u_dot ** 2
    u_ddot = ((ax - x2 * u_dot2) * x1 + (ay - y2 * u_dot2) * y1 + (az - z2 * u_dot2) * z1) \
        / speed2
    t_r2 = tx * x2 + ty * y2 + tz * z2
    ux, uy, uz = (x2 - t_r2 * tx) / speed, (y2 - t_r2 * ty) / speed, (z2 - t_r2 * tz) / speed
    # t_uu = (r3 - (t . r3) t - t (t_u . r2) - 2 (t . r2) t_u) / s, with r2 = r'', r3 = r'''
    t_r3 = tx * x3 + ty * y3 + tz * z3
    tu_r2 = ux * x2 + uy * y2 + uz * z2
    twice = 2.0 * t_r2
    uux = (x3 - t_r3 * tx - tx * tu_r2 - twice * ux) / speed
    uuy = (y3 - t_r3 * ty - ty * tu_r2 - twice * uy) / speed
    uuz = (z3 - t_r3 * tz - tz * tu_r2 - twice * uz) / speed
    t = (tx, ty, tz)
    rate = (ux * u_dot, uy * u_dot, uz * u_dot)
    acceleration = (uux * u_dot2 + ux * u_ddot, uuy * u_dot2 + uy * u_ddot,
                    uuz * u_dot2 + uz * u_ddot)
    return FrameKinematics(np.array(t), u_dot, u_ddot, np.array(rate), np.array(acceleration),
                           np.array(_fcross(t, rate)), np.array(_fcross(t, acceleration)))


# ---------------------------------------------------------------------------- integral action


class ContourIntegrator:
    """
    Integral of the contour error that does not jump when the Frenet normal flips.

    The state z is a *world-frame* vector. Each step adds the contour error vector
    ``Q e dt`` (``Q = I - t t^T``, the part of e orthogonal to the tangent), projects z onto
    the current normal plane (so what was integrated while the tangent pointed elsewhere is not
    fed back along the tangent), and clamps ``|k_i z|`` to the anti-windup bound. The feedback
    is z itself, a world vector.

    Why not integrate eps_b and eps_n: at an inflection point (the lemniscate's crossing) the
    Frenet normal and binormal flip sign. A stored scalar integral of eps_n would then push
    the wrong way and the torque would jump (PAPER-NOTES.md, pitfalls). Q = b b^T + n n^T is
    invariant under (b, n) -> (-b, -n) and t is continuous through the inflection, so z and
    the torque do not see the flip at all, whichever frame tracker is used.

    :param gain_per_s: k_i in 1/s (0 disables the integral: the state stays zero).
    :param limit_m: anti-windup bound on |k_i z| in m.
    """

    def __init__(self, gain_per_s: float, limit_m: float) -> None:
        """Store the gain and bound; the state starts at zero."""
        self.gain_per_s = float(gain_per_s)
        self.limit_m = float(limit_m)
        self._z = np.zeros(3)

    @property
    def state_m_s(self) -> np.ndarray:
        """Return a copy of z, the integrated contour error vector (3,), m s."""
        return self._z.copy()

    def reset(self) -> None:
        """Set the integral to zero."""
        self._z = np.zeros(3)

    def update(self, e: np.ndarray, tangent: np.ndarray, dt_s: float,
               freeze: bool = False) -> np.ndarray:
        """
        Integrate one step and return the integral to feed back.

        :param e: tracking error (3,), world, m.
        :param tangent: unit tangent of the desired path (3,).
        :param dt_s: step, s.
        :param freeze: True to skip the integration (conditional anti-windup while the
            torques saturate); the projection still follows the tangent.
        :return: z (3,), m s, orthogonal to the tangent, with |k_i z| <= limit.
        """
        if self.gain_per_s == 0.0:
            return self._z
        z = self._z
        if not freeze:
            z = z + (e - float(tangent @ e) * tangent) * dt_s
        z = z - float(tangent @ z) * tangent
        bound = self.limit_m / self.gain_per_s
        norm = math.sqrt(float(z @ z))
        if norm > bound:
            z = z * (bound / norm)
        self._z = z
        return z


# ----------------------------------------------------------------- task-space controller base


def _damped_inverse_solve(jacobian: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, float]:
    """
    Solve J x = rhs, with damped least squares near a singularity.

    With the SVD ``J = U diag(s) V^T``, ``x = V diag(s / (s^2 + l^2)) U^T rhs`` where
    ``l^2 = (1 - (s_min / s0)^2) l_max^2`` below the threshold s0 and 0 above it, so away from
    singularities this is the exact inverse.

    :param jacobian: (6, 6).
    :param rhs: (6,).
    :return: (x, smallest singular value).
    """
    u, s, vt, info = _lapack.dgesdd(jacobian)
    if info != 0:
        raise ControllerInputError(f'the SVD of the TCP Jacobian failed (LAPACK info {info})')
    s_min = float(s[-1])
    if s_min >= SINGULAR_VALUE_THRESHOLD:
        return vt.T @ ((u.T @ rhs) / s), s_min
    damping2 = (1.0 - (s_min / SINGULAR_VALUE_THRESHOLD) ** 2) * MAX_DAMPING ** 2
    return vt.T @ ((u.T @ rhs) * s / (s * s + damping2)), s_min


class _ModelBasedController:
    """Shared plumbing: model, gains, frame tracker, input checks, torque limits."""

    name = 'abstract'
    _gains_type: type = object

    def __init__(self, model: RobotModel,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        if not isinstance(model, RobotModel):
            raise ControllerInputError(f'model must be a RobotModel, got {type(model).__name__}')
        self.model = model
        self._gains: Any = None
        self._tracker_factory = frame_tracker_factory
        self._tracker: Any = None
        self._plane_key: Optional[tuple[float, ...]] = None
        self._plane_values: Optional[list[float]] = None
        self._saturated = False
        self._t0 = 0.0

    @property
    def gains(self) -> Any:
        """
        Return the gains in use (a frozen dataclass).

        Assigning new gains takes effect at the next :meth:`compute`; integral and frame
        state are kept (live retuning).

        :return: the gains.
        """
        return self._gains

    @gains.setter
    def gains(self, gains: Any) -> None:
        if not isinstance(gains, self._gains_type):
            raise GainError(f'gains of {self.name} must be {self._gains_type.__name__}, got '
                            f'{type(gains).__name__}')
        self._gains = gains
        self._apply_gains(gains)

    def _apply_gains(self, gains: Any) -> None:
        """Derive the cached gain values from the gains dataclass."""

    def _reset_common(self, q0: np.ndarray, t0: float) -> np.ndarray:
        q0 = _array(q0, (6,), 'q0')
        self._t0 = _scalar(t0, 't0')
        self._tracker = None
        self._plane_key = None
        self._plane_values = None
        self._saturated = False
        return q0

    def _check_inputs(self, q: Any, v: Any, reference: Any, dt_s: Any
                      ) -> tuple[np.ndarray, np.ndarray, float]:
        q = _array(q, (6,), 'q')
        v = _array(v, (6,), 'v')
        dt_s = _scalar(dt_s, 'dt_s')
        if not dt_s > 0.0:
            raise ControllerInputError(f'dt_s must be positive, got {dt_s!r}')
        if not isinstance(reference, TaskReference):
            raise ControllerInputError(f'reference must be a TaskReference, got '
                                       f'{type(reference).__name__}')
        return q, v, dt_s

    def _frame(self, reference: TaskReference) -> LocalFrame:
        """Update the owned frame tracker, rebuilding it when the plane normal changes."""
        normal = reference.plane_normal
        values = None if normal is None else normal.tolist()
        if self._tracker is None or values != self._plane_values:
            # The rounded unit normal decides whether the tracker must restart; the same
            # values give the same key, so it is only recomputed when they change.
            key = None if normal is None else tuple(
                np.round(normal / np.linalg.norm(normal), 12))
            if self._tracker is None or key != self._plane_key:
                self._tracker = self._tracker_factory(normal)
                self._plane_key = key
            self._plane_values = values
        r1, r2, r3 = reference.path_derivatives
        try:
            return self._tracker.update(r1, r2, r3)
        except LocalFrameError as error:
            raise ControllerInputError(f'reference.path_derivatives at u = '
                                       f'{reference.path_u}: {error}') from error

    def _limit(self, tau: np.ndarray) -> tuple[np.ndarray, bool]:
        limits = self.model.effort_limits_nm
        # np.minimum/np.maximum: np.clip's Python wrapper costs 2 us on 6 values.
        clipped = np.minimum(np.maximum(tau, -limits), limits)
        saturated = bool((np.abs(tau) > limits).any())
        self._saturated = saturated
        return clipped, saturated


class _TaskSpaceController(_ModelBasedController):
    """
    Task-space inverse dynamics: tau = M J^-1 (a_cmd - J-dot v) + h(q, v), by RNEA.

    Subclasses choose the linear acceleration command; the orientation command is shared.
    """

    def _set_orientation_gains(self, bandwidth_hz: float, damping_ratio: float) -> None:
        omega = _omega(bandwidth_hz)
        self._kp_o = omega ** 2
        self._kd_o = 2.0 * damping_ratio * omega

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Forget the frame history and the integral state.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        :raises ControllerInputError: on a malformed q0 or t0.
        """
        self._reset_common(q0, t0)
        self._reset_state()

    def _reset_state(self) -> None:
        """Reset controller-specific state (integrals)."""

    def _linear_command(self, e: np.ndarray, e_dot: np.ndarray, reference: TaskReference,
                        frame: LocalFrame, rates: FrameKinematics, dt_s: float
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Return (X'' command (3,), integral state fed back (3,))."""
        raise NotImplementedError

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference,
                dt_s: float) -> ControlOutput:
        """
        Compute the torques of one control period.

        :param q: measured joint positions (6,), rad.
        :param v: measured joint velocities (6,), rad/s.
        :param reference: setpoint of this period.
        :param dt_s: control period, s.
        :return: the command and diagnostics.
        :raises ControllerInputError: on malformed input.
        """
        q, v, dt_s = self._check_inputs(q, v, reference, dt_s)
        frame = self._frame(reference)
        state = self.model.tcp_state(q, v)
        e = state.position_m - reference.position_m
        e_dot = state.linear_velocity_m_s - reference.velocity_m_s
        rates = frame_kinematics(reference.path_derivatives, reference.velocity_m_s,
                                 reference.acceleration_m_s2)
        linear, integral = self._linear_command(e, e_dot, reference, frame, rates, dt_s)
        orientation_error = pin.log3(reference.rotation @ state.rotation.T)
        angular = (reference.angular_acceleration_rad_s2 + self._kp_o * orientation_error
                   + self._kd_o * (reference.angular_velocity_rad_s
                                   - state.angular_velocity_rad_s))
        task_cmd = np.concatenate([linear, angular])
        a, s_min = _damped_inverse_solve(state.jacobian, task_cmd - state.bias_acceleration)
        tau_requested = self.model.inverse_dynamics(q, v, a)
        tau, saturated = self._limit(tau_requested)
        return ControlOutput(
            tau_nm=tau, tau_requested_nm=tau_requested, saturated=saturated,
            tracking_error_m=e, contour_components_m=frame.matrix @ e, frame=frame,
            orientation_error_rad=orientation_error, task_acceleration_cmd=task_cmd,
            contour_integral_m_s=np.array(integral), min_singular_value=s_min)


# ------------------------------------------------------------------------------ controllers


class LocalFrameCrossCoupledController(_TaskSpaceController):
    """
    The paper's modified cross-coupled control in the local task frame (Section 3).

    Task-space inverse dynamics with the full 6x6 TCP Jacobian (position and tool
    orientation): ``tau = M(q) J^-1 (a_cmd - J-dot v) + h(q, v)`` (computed by RNEA). For a
    square invertible J this is algebraically Eqs. 25/28, ``tau = J^T F`` with
    ``F = M_X a_cmd + C_X X' + G_X``, ``M_X = J^-T M J^-1``,
    ``C_X X' = J^-T (C - M J^-1 J-dot) J^-1 X'`` and ``G_X = J^-T G``: multiplying out gives
    ``M J^-1 a_cmd - M J^-1 J-dot q' + C q' + G``. Near a singularity J^-1 becomes a damped
    least-squares inverse (:data:`SINGULAR_VALUE_THRESHOLD`), which the paper's pseudo-inverse
    of Eq. 27 also hints at.

    Linear command, with e = X - X_d, T rows (b, n, t) from the owned frame tracker and
    K = diag(k_b, k_n, k_t), k_b = k_n = the contour gains::

        a_cmd = X_d'' - T^T (K_d T e' + K_p T e) - k_p,c k_i z   (+ frame-rate terms)

    The gain matrix ``T^T K T = k_c I + (k_t - k_c) t t^T`` couples the world axes through the
    path geometry: that is the cross-coupling. It depends on t only, so the flip of n and b at
    an inflection point does not reach the torque. z is the world-frame contour-error integral
    of :class:`ContourIntegrator` (see there for why it is not the integral of eps_n).

    Frame-rate terms: the paper's error dynamics (Eqs. 30-33, corrected: e = T^T eps,
    e' = T'^T eps + T^T eps', e'' = T''^T eps + 2 T'^T eps' + T^T eps'') contain the rotation
    of the frame. With the frame's angular velocity w (:func:`frame_kinematics`; T' = -T [w]x)
    the command that makes ``eps'' + K_d eps' + K_p eps = 0`` hold exactly in the frame is::

        e''_cmd = -T^T K_d T (e' - w x e) - T^T K_p T e + w' x e + 2 w x e' - w x (w x e)

    The added terms are O(kappa |v| |e'|, kappa |v| k_d |e|, (kappa |v|)^2 |e|): on the paper's
    lemniscate at 100 mm/s, kappa |v| <= 3.4 rad/s against k_d of hundreds, i.e. a few percent
    of the feedback, and zero on the path (e = e' = 0). ``frame_rate_terms=True`` (default)
    includes them, so eps_n and eps_t decay exactly at their own bandwidths on a curved path;
    ``False`` gives the plain world-frame law ``-T^T K_d T e' - T^T K_p T e``.

    Orientation task: ``e_R = log3(R_d R^T)`` (world), ``alpha = w_d' + k_p,o e_R +
    k_d,o (w_d - w)``.

    :param model: the controller's own robot model (may differ from the plant's).
    :param gains: :class:`LocalFrameGains`; default gains when None.
    :param frame_rate_terms: include the frame-rate terms above.
    :param frame_tracker_factory: ``factory(plane_normal) -> tracker`` with
        ``update(d1, d2, d3) -> LocalFrame``; default :class:`LocalFrameTracker`.
    """

    name = 'local_frame_ccc'
    _gains_type = LocalFrameGains

    def __init__(self, model: RobotModel, gains: Optional[LocalFrameGains] = None, *,
                 frame_rate_terms: bool = True,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.frame_rate_terms = bool(frame_rate_terms)
        self._integrator = ContourIntegrator(0.0, INTEGRAL_LIMIT_RANGE_M[1])
        self.gains = LocalFrameGains() if gains is None else gains

    def _apply_gains(self, gains: LocalFrameGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        self._kp_c, self._kd_c = gains.contour_kp_per_s2, gains.contour_kd_per_s
        self._kp_t, self._kd_t = gains.tangent_kp_per_s2, gains.tangent_kd_per_s
        self._ki = gains.contour_integral_gain_per_s
        self._integrator.gain_per_s = gains.contour_integral_gain_per_s
        self._integrator.limit_m = gains.integral_limit_m
        if self._ki == 0.0:
            self._integrator.reset()

    def _reset_state(self) -> None:
        self._integrator.reset()

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        t = frame.tangent.tolist()
        ev, edv = e.tolist(), e_dot.tolist()
        if self.frame_rate_terms:
            w = rates.angular_velocity.tolist()
            w_x_e = _fcross(w, ev)
            e_rel = [edv[i] - w_x_e[i] for i in range(3)]
        else:
            e_rel = edv
        # T^T K T x = k_c x + (k_t - k_c) (t . x) t, i.e. the array expression
        # -(kd_c e_rel + (kd_t - kd_c) (t . e_rel) t + kp_c e + (kp_t - kp_c) (t . e) t)
        kd_c, kp_c = self._kd_c, self._kp_c
        along_d = (self._kd_t - kd_c) * _fdot(t, e_rel)
        along_p = (self._kp_t - kp_c) * _fdot(t, ev)
        feedback = [-(kd_c * e_rel[i] + along_d * t[i] + kp_c * ev[i] + along_p * t[i])
                    for i in range(3)]
        if self.frame_rate_terms:
            # + w' x e + 2 w x e' - w x (w x e)
            a = _fcross(rates.angular_acceleration.tolist(), ev)
            b = _fcross(w, edv)
            c = _fcross(w, w_x_e)
            feedback = [feedback[i] + (a[i] + 2.0 * b[i] - c[i]) for i in range(3)]
        z = self._integrator.update(e, frame.tangent, dt_s, freeze=self._saturated)
        linear = reference.acceleration_m_s2 + np.array(feedback) \
            - self._kp_c * self._ki * z
        return linear, z


class CartesianComputedTorqueController(_TaskSpaceController):
    """
    Cartesian computed torque with isotropic gains: the baseline without cross-coupling.

    The same task-space inverse dynamics as :class:`LocalFrameCrossCoupledController`, with
    ``a_cmd = X_d'' - k_d e' - k_p e`` on every world axis (k_t = k_n = k_b), no integral and
    no frame-rate terms. The local frame is still tracked, for the reported eps.

    :param model: the controller's own robot model.
    :param gains: :class:`CartesianGains`; default gains when None.
    :param frame_tracker_factory: as for :class:`LocalFrameCrossCoupledController`.
    """

    name = 'cartesian_ct'
    _gains_type = CartesianGains

    def __init__(self, model: RobotModel, gains: Optional[CartesianGains] = None, *,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.gains = CartesianGains() if gains is None else gains

    def _apply_gains(self, gains: CartesianGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        omega = _omega(gains.bandwidth_hz)
        self._kp, self._kd = omega ** 2, 2.0 * gains.damping_ratio * omega

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        return reference.acceleration_m_s2 - self._kd * e_dot - self._kp * e, _ZERO3


class ClassicCrossCoupledController(_TaskSpaceController):
    """
    Koren's classic cross-coupled control on top of per-axis Cartesian PD loops.

    The contour error estimate is the Eq. 7 vector, the part of e orthogonal to the tangent,
    ``eps_c = Q e`` with ``Q = I - t t^T``; its rate ``eps_c' = Q e' + Q' e`` with
    ``Q' = -(t' t^T + t t'^T)``. It is fed back through the coupling gain W_c and the
    compensator ``C_c = K_p,c + K_d,c s`` and distributed over the axes (the vector form of
    Koren's coupling gains C_x = -sin(theta), C_y = cos(theta))::

        a_cmd = X_d'' - K_d e' - K_p e - W_c (K_p,c eps_c + K_d,c eps_c')

    then the same task-space inverse dynamics and orientation task as the other task-space
    controllers.

    :param model: the controller's own robot model.
    :param gains: :class:`ClassicCccGains`; default gains when None.
    :param frame_tracker_factory: as for :class:`LocalFrameCrossCoupledController`.
    """

    name = 'classic_ccc'
    _gains_type = ClassicCccGains

    def __init__(self, model: RobotModel, gains: Optional[ClassicCccGains] = None, *,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.gains = ClassicCccGains() if gains is None else gains

    def _apply_gains(self, gains: ClassicCccGains) -> None:
        self._set_orientation_gains(gains.orientation_bandwidth_hz,
                                    gains.orientation_damping_ratio)
        omega_a, omega_c = _omega(gains.axis_bandwidth_hz), _omega(gains.coupling_bandwidth_hz)
        self._kp, self._kd = omega_a ** 2, 2.0 * gains.damping_ratio * omega_a
        self._kp_c = gains.coupling_gain * omega_c ** 2
        self._kd_c = gains.coupling_gain * 2.0 * gains.coupling_damping_ratio * omega_c

    def _linear_command(self, e, e_dot, reference, frame, rates, dt_s):
        t, t_dot = frame.tangent, rates.tangent_rate
        eps_c = e - float(t @ e) * t
        eps_c_dot = (e_dot - float(t @ e_dot) * t
                     - t_dot * float(t @ e) - t * float(t_dot @ e))
        linear = (reference.acceleration_m_s2 - self._kd * e_dot - self._kp * e
                  - self._kp_c * eps_c - self._kd_c * eps_c_dot)
        return linear, _ZERO3


class JointPdGravityController(_ModelBasedController):
    """
    Independent joint PD with gravity compensation, tracking the IK of the setpoint.

    Each period: ``q_d = IK(X_d, R_d)`` warm-started from the previous q_d (from q0 after
    :meth:`reset`), ``v_d = J(q_d)^-1 [X_d'; w_d]`` and
    ``tau = g(q) + K_p (q_d - q) + K_d (v_d - v)``, diagonal K_p, K_d. There is no
    acceleration feedforward, so the tracking error grows with the path acceleration: the
    weakest baseline, as in industrial practice.

    :param model: the controller's own robot model.
    :param gains: :class:`JointPdGains`; defaults when None.
    :param joint_bandwidth_hz: instead of ``gains``: derive them from the diagonal of M
        (:meth:`JointPdGains.from_bandwidth`), 0.1..200 Hz, at ``gain_configuration_rad`` if
        given, else at q0 on every :meth:`reset` (before the first reset: at the IK seed
        :data:`DEFAULT_SEED_Q`).
    :param damping_ratio: damping ratio for ``joint_bandwidth_hz``, 0.3..2.
    :param gain_configuration_rad: configuration (6,) at which ``joint_bandwidth_hz`` is
        turned into gains, once; None to follow q0 at every reset.
    :param frame_tracker_factory: as for :class:`LocalFrameCrossCoupledController` (the frame
        only serves the reported eps).
    :raises GainError: on gains out of range.
    """

    name = 'joint_pd'
    _gains_type = JointPdGains

    def __init__(self, model: RobotModel, gains: Optional[JointPdGains] = None, *,
                 joint_bandwidth_hz: Optional[float] = None, damping_ratio: float = 1.0,
                 gain_configuration_rad: Optional[np.ndarray] = None,
                 frame_tracker_factory: Callable[..., Any] = LocalFrameTracker) -> None:
        """Store the model and gains."""
        super().__init__(model, frame_tracker_factory)
        self.joint_bandwidth_hz = joint_bandwidth_hz
        self.damping_ratio = float(damping_ratio)
        self._follow_q0 = False
        if joint_bandwidth_hz is not None:
            if gains is not None:
                raise GainError('give either gains or joint_bandwidth_hz, not both')
            self._follow_q0 = gain_configuration_rad is None
            where = DEFAULT_SEED_Q if gain_configuration_rad is None else gain_configuration_rad
            gains = JointPdGains.from_bandwidth(model, where, joint_bandwidth_hz, damping_ratio)
        self.gains = JointPdGains() if gains is None else gains
        self._q_seed: Optional[np.ndarray] = None

    def _apply_gains(self, gains: JointPdGains) -> None:
        self._kp = np.array(gains.kp_nm_per_rad)
        self._kd = np.array(gains.kd_nm_s_per_rad)

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Warm-start the IK from q0 and, with ``joint_bandwidth_hz`` alone, derive gains at q0.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        :raises ControllerInputError: on a malformed q0 or t0.
        """
        q0 = self._reset_common(q0, t0)
        self._q_seed = q0.copy()
        if self._follow_q0:
            self.gains = JointPdGains.from_bandwidth(self.model, q0, self.joint_bandwidth_hz,
                                                     self.damping_ratio)

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference,
                dt_s: float) -> ControlOutput:
        """
        Compute the torques of one control period.

        :param q: measured joint positions (6,), rad.
        :param v: measured joint velocities (6,), rad/s.
        :param reference: setpoint of this period.
        :param dt_s: control period, s.
        :return: the command and diagnostics (``q_desired_rad`` is the IK solution).
        :raises ControllerInputError: on malformed input or an unreachable setpoint.
        """
        q, v, dt_s = self._check_inputs(q, v, reference, dt_s)
        if self._q_seed is None:
            self.reset(q, reference.t_s)
        frame = self._frame(reference)
        try:
            q_d = solve_ik(self.model, reference.position_m, reference.rotation, self._q_seed,
                           joint_limits='ignore').q
        except (InverseKinematicsError, KinematicsInputError) as error:
            raise ControllerInputError(f'the setpoint at t = {reference.t_s} s cannot be '
                                       f'mapped to joint space: {error}') from error
        self._q_seed = q_d
        jacobian_d = self.model.tcp_jacobian(q_d)
        v_d, _ = _damped_inverse_solve(
            jacobian_d, np.concatenate([reference.velocity_m_s, reference.angular_velocity_rad_s]))
        state = self.model.tcp_state(q, v)
        tau_requested = self.model.gravity(q) + self._kp * (q_d - q) + self._kd * (v_d - v)
        tau, saturated = self._limit(tau_requested)
        e = state.position_m - reference.position_m
        s_min = float(np.linalg.svd(state.jacobian, compute_uv=False)[-1])
        return ControlOutput(
            tau_nm=tau, tau_requested_nm=tau_requested, saturated=saturated,
            tracking_error_m=e, contour_components_m=frame.matrix @ e, frame=frame,
            orientation_error_rad=pin.log3(reference.rotation @ state.rotation.T),
            task_acceleration_cmd=np.zeros(6), contour_integral_m_s=np.zeros(3),
            min_singular_value=s_min, q_desired_rad=q_d.copy())


# --------------------------------------------------------------------------------- factory

_REGISTRY: dict[str, tuple[type, type]] = {
    LocalFrameCrossCoupledController.name: (LocalFrameCrossCoupledController, LocalFrameGains),
    CartesianComputedTorqueController.name: (CartesianComputedTorqueController, CartesianGains),
    ClassicCrossCoupledController.name: (ClassicCrossCoupledController, ClassicCccGains),
    JointPdGravityController.name: (JointPdGravityController, JointPdGains),
}

#: Names accepted by :func:`build_controller` (the scenario's ``controller.type`` values).
CONTROLLER_NAMES: tuple[str, ...] = tuple(_REGISTRY)

#: Keyword options that are not gains, per controller.
_OPTIONS: dict[str, tuple[str, ...]] = {
    'local_frame_ccc': ('frame_rate_terms', 'frame_tracker_factory'),
    'cartesian_ct': ('frame_tracker_factory',),
    'classic_ccc': ('frame_tracker_factory',),
    'joint_pd': ('joint_bandwidth_hz', 'damping_ratio', 'gain_configuration_rad',
                 'frame_tracker_factory'),
}


def build_controller(name: str, model: RobotModel, **gains: Any) -> Controller:
    """
    Build a controller by name.

    Keyword arguments are the fields of the controller's gains dataclass
    (:class:`LocalFrameGains`, :class:`CartesianGains`, :class:`ClassicCccGains`,
    :class:`JointPdGains`) plus its options: ``frame_rate_terms`` (local_frame_ccc),
    ``joint_bandwidth_hz``, ``damping_ratio`` and ``gain_configuration_rad`` (joint_pd),
    ``frame_tracker_factory`` (all).

    :param name: one of :data:`CONTROLLER_NAMES`.
    :param model: the controller's own robot model.
    :param gains: gains and options by name.
    :return: the controller (not yet reset).
    :raises ControllerNameError: for an unknown name (the message lists the allowed ones).
    :raises GainError: for an unknown keyword or a gain out of range.
    """
    if name not in _REGISTRY:
        raise ControllerNameError(f'unknown controller {name!r}; allowed: '
                                  f'{", ".join(CONTROLLER_NAMES)}')
    cls, gains_cls = _REGISTRY[name]
    gain_names = tuple(f.name for f in fields(gains_cls))
    options = {key: gains.pop(key) for key in _OPTIONS[name] if key in gains}
    unknown = sorted(set(gains) - set(gain_names))
    if unknown:
        raise GainError(f'unknown keyword(s) {unknown} for controller {name!r}; allowed: '
                        f'{", ".join(gain_names + _OPTIONS[name])}')
    if name == 'joint_pd' and options.get('joint_bandwidth_hz') is not None:
        if gains:
            raise GainError(f'joint_pd takes either joint_bandwidth_hz or the per-joint gains '
                            f'{sorted(gains)}, not both')
        return cls(model, **options)
    return cls(model, gains_cls(**gains), **options)
