"""
Gains of the control laws: one frozen dataclass per law, the one home of every gain.

Each field declares its default, unit, range and description (:func:`gain`); the dataclass
checks them (:class:`GainError`) and its :meth:`Gains.specs` lists them, from which the
scenario schema generates the keys ``controller.<law>.<field>`` and hence the ROS parameters
(:mod:`sr4c_contour.core.experiment.scenario`). Nothing else restates a range. A law's gains
are never reinterpreted for another law: each law has its own namespace.

Task-space gains are given as bandwidths, ``k_p = w^2`` and ``k_d = 2 zeta w`` with
``w = 2 pi f``. The sampled loops are only as good as their sample rate: a bandwidth ``f``
held by a zero-order hold of period ``T`` behaves like the continuous design while
``2 pi f T`` is small (at 1 kHz the 20 Hz default has ``w T = 0.13``; a critically damped
loop loses stability near ``w T ~ 1``, i.e. about 160 Hz at 1 kHz).
"""

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from sr4c_contour.core.control.learning import LoopModel
from sr4c_contour.core.control.validation import (
    as_array, check_gain, GainError, omega_of)
from sr4c_contour.core.robot.model import RobotModel

BANDWIDTH_RANGE_HZ = (0.1, 200.0)
DAMPING_RATIO_RANGE = (0.3, 2.0)
INTEGRAL_GAIN_RANGE_PER_S = (0.0, 1000.0)
INTEGRAL_LIMIT_RANGE_M = (1e-9, 0.1)
COUPLING_GAIN_RANGE = (0.0, 100.0)


@dataclass(frozen=True)
class GainSpec:
    """
    What one gain field declares: the source of its scenario key and ROS parameter.

    :param name: field name (with the unit in it).
    :param default: default value.
    :param unit: unit for descriptions ('' for dimensionless).
    :param minimum: smallest allowed value (None: no bound).
    :param maximum: largest allowed value (None: no bound).
    :param description: one line for ``--list-keys`` and the ROS descriptor.
    :param live: True when it may change while a run goes on.
    """

    name: str
    default: Any
    unit: str
    minimum: float | None
    maximum: float | None
    description: str
    live: bool = True


def gain(default: Any, description: str, unit: str = '',
         bounds: tuple[float, float] | None = None, live: bool = True) -> Any:
    """
    Declare one gain field of a :class:`Gains` dataclass.

    :param default: default value (a float, or a bool for a switch).
    :param description: one line.
    :param unit: unit.
    :param bounds: closed range (low, high); None for a bool.
    :param live: may change during a run.
    :return: a dataclass field carrying the declaration in its metadata.
    """
    return field(default=default, metadata={'description': description, 'unit': unit,
                                            'bounds': bounds, 'live': live})


@dataclass(frozen=True)
class Gains:
    """Base of the gains dataclasses: validates every field from its declaration."""

    def __post_init__(self) -> None:
        """
        Check every field against its declared range, then the relations between fields.

        :raises GainError: naming the field, the value and the allowed range.
        """
        for spec in self.specs():
            value = getattr(self, spec.name)
            if isinstance(spec.default, bool):
                if not isinstance(value, bool):
                    raise GainError(f'{spec.name} must be true or false, got {value!r}')
                continue
            object.__setattr__(self, spec.name, check_gain(
                spec.name, value, spec.minimum, spec.maximum, spec.unit))
        self._check_relations()

    def _check_relations(self) -> None:
        """Check constraints between fields (override)."""

    def learning_loop(self) -> LoopModel | None:
        """
        Return the nominal loop that learning over laps inverts, or None when there is none.

        Learning over laps (``controller.learning.*``) needs a law whose task-space error obeys
        ``eps'' + k_d eps' + k_p eps`` per local component; such a law's gains say which.

        :return: the loop model, or None (this law cannot learn).
        """
        return None

    @classmethod
    def specs(cls) -> tuple[GainSpec, ...]:
        """
        Return the declaration of every field, in field order.

        :return: one :class:`GainSpec` per field.
        """
        out = []
        for item in fields(cls):
            meta = item.metadata
            low, high = meta['bounds'] if meta.get('bounds') else (None, None)
            out.append(GainSpec(item.name, item.default, meta.get('unit', ''), low, high,
                                meta.get('description', ''), meta.get('live', True)))
        return tuple(out)

    def replaced(self, **changes: Any) -> 'Gains':
        """
        Return a copy with some fields changed (validated again).

        :param changes: new values by field name.
        :return: the new gains.
        :raises GainError: for an unknown field or a value out of range.
        """
        unknown = sorted(set(changes) - {spec.name for spec in self.specs()})
        if unknown:
            raise GainError(f'unknown gain(s) {unknown} of {type(self).__name__}; allowed: '
                            + ', '.join(spec.name for spec in self.specs()))
        return replace(self, **changes)


def _bandwidth(default: float, what: str) -> Any:
    return gain(default, f'Natural frequency of {what}', 'Hz', BANDWIDTH_RANGE_HZ)


def _damping(default: float, what: str) -> Any:
    return gain(default, f'Damping ratio of {what}', '', DAMPING_RATIO_RANGE)


def _routh_bound(name: str, value: float, zeta: float, bandwidth_hz: float,
                 bandwidth_name: str) -> None:
    bound = 2.0 * zeta * omega_of(bandwidth_hz)
    if value >= bound:
        raise GainError(
            f'{name} = {value!r} 1/s makes its loop unstable: it must be below 2 zeta w = '
            f'{bound:.6g} 1/s (Routh-Hurwitz for {bandwidth_name} = {bandwidth_hz!r}, '
            f'damping_ratio = {zeta!r}); about w / 5 = {bound / 10:.3g} is a sensible value')


@dataclass(frozen=True)
class LocalFrameGains(Gains):
    """
    Gains of the local-frame cross-coupled law (``local_frame_ccc``).

    The integrals enter as ``-k_p k_i z``, so each loop is the PID
    ``k_p (eps + k_i int eps) + k_d eps'`` with characteristic polynomial
    ``s^3 + k_d s^2 + k_p s + k_p k_i`` (stable iff k_i < k_d = 2 zeta w); k_i ~ w / 5 adds a
    slow pole near -k_i without disturbing the PD response much.
    """

    contour_bandwidth_hz: float = _bandwidth(
        20.0, 'the contour loop (normal and binormal, k_b = k_n)')
    tangent_bandwidth_hz: float = _bandwidth(10.0, 'the tangential loop')
    damping_ratio: float = _damping(1.0, 'both translational loops')
    contour_integral_gain_per_s: float = gain(
        0.0, 'Integral gain k_i on the contour error (0 = off), below 2 zeta w_c', '1/s',
        INTEGRAL_GAIN_RANGE_PER_S)
    tangent_integral_gain_per_s: float = gain(
        0.0, 'Integral gain on the tangential error (0 = off), below 2 zeta w_t', '1/s',
        INTEGRAL_GAIN_RANGE_PER_S)
    integral_limit_m: float = gain(
        1e-3, 'Anti-windup bound: each integral commands at most this offset, |k_i z|', 'm',
        INTEGRAL_LIMIT_RANGE_M)
    orientation_bandwidth_hz: float = _bandwidth(10.0, 'the tool orientation loop')
    orientation_damping_ratio: float = _damping(1.0, 'the tool orientation loop')

    def learning_loop(self) -> LoopModel:
        """
        Return the loops learning inverts: the contour gains on b and n, the tangent gains on t.

        :return: the loop model.
        """
        return LoopModel.from_bandwidths(self.contour_bandwidth_hz, self.tangent_bandwidth_hz,
                                         self.damping_ratio)

    def _check_relations(self) -> None:
        _routh_bound('contour_integral_gain_per_s', self.contour_integral_gain_per_s,
                     self.damping_ratio, self.contour_bandwidth_hz, 'contour_bandwidth_hz')
        _routh_bound('tangent_integral_gain_per_s', self.tangent_integral_gain_per_s,
                     self.damping_ratio, self.tangent_bandwidth_hz, 'tangent_bandwidth_hz')

    @property
    def contour_kp_per_s2(self) -> float:
        """Return k_p,c = w_c^2 in 1/s^2."""
        return omega_of(self.contour_bandwidth_hz) ** 2

    @property
    def contour_kd_per_s(self) -> float:
        """Return k_d,c = 2 zeta w_c in 1/s."""
        return 2.0 * self.damping_ratio * omega_of(self.contour_bandwidth_hz)

    @property
    def tangent_kp_per_s2(self) -> float:
        """Return k_p,t = w_t^2 in 1/s^2."""
        return omega_of(self.tangent_bandwidth_hz) ** 2

    @property
    def tangent_kd_per_s(self) -> float:
        """Return k_d,t = 2 zeta w_t in 1/s."""
        return 2.0 * self.damping_ratio * omega_of(self.tangent_bandwidth_hz)

    @property
    def orientation_kp_per_s2(self) -> float:
        """Return k_p,o = w_o^2 in 1/s^2."""
        return omega_of(self.orientation_bandwidth_hz) ** 2

    @property
    def orientation_kd_per_s(self) -> float:
        """Return k_d,o = 2 zeta_o w_o in 1/s."""
        return 2.0 * self.orientation_damping_ratio * omega_of(self.orientation_bandwidth_hz)


@dataclass(frozen=True)
class CartesianGains(Gains):
    """Gains of Cartesian computed torque (``cartesian_ct``): the same on every world axis."""

    bandwidth_hz: float = _bandwidth(20.0, 'the position loop on every world axis')
    damping_ratio: float = _damping(1.0, 'the position loop')
    orientation_bandwidth_hz: float = _bandwidth(10.0, 'the tool orientation loop')
    orientation_damping_ratio: float = _damping(1.0, 'the tool orientation loop')

    def learning_loop(self) -> LoopModel:
        """
        Return the loops learning inverts: the isotropic gains on every local component.

        :return: the loop model.
        """
        return LoopModel.from_bandwidths(self.bandwidth_hz, self.bandwidth_hz,
                                         self.damping_ratio)


@dataclass(frozen=True)
class ClassicCccGains(Gains):
    """
    Gains of Koren's classic cross-coupled control (``classic_ccc``).

    The per-axis loops act on every world axis; the coupling loop acts on the contour error
    vector only, so the normal-plane stiffness is ``w_a^2 + W_c w_cc^2`` (with the defaults,
    10 and 20 Hz and W_c = 1: about 22 Hz) and the tangential one ``w_a^2``.
    """

    axis_bandwidth_hz: float = _bandwidth(10.0, 'each per-axis PD loop')
    damping_ratio: float = _damping(1.0, 'the per-axis loops')
    coupling_gain: float = gain(1.0, 'Cross-coupling gain W_c (0 = plain per-axis PD)', '',
                                COUPLING_GAIN_RANGE)
    coupling_bandwidth_hz: float = _bandwidth(
        20.0, 'the contour-error compensator C_c(s) = K_p,c + K_d,c s')
    coupling_damping_ratio: float = _damping(1.0, 'the contour-error compensator')
    orientation_bandwidth_hz: float = _bandwidth(10.0, 'the tool orientation loop')
    orientation_damping_ratio: float = _damping(1.0, 'the tool orientation loop')


@dataclass(frozen=True)
class JointPdGains(Gains):
    """
    Gains of joint PD with gravity compensation (``joint_pd``), as a bandwidth per joint.

    The per-joint gains follow from the diagonal of M at the gain configuration:
    ``k_p = M_ii w^2``, ``k_d = 2 zeta M_ii w`` (:func:`joint_pd_gains`).
    """

    bandwidth_hz: float = _bandwidth(10.0, 'every joint loop (gains from the diagonal of M)')
    damping_ratio: float = _damping(1.0, 'every joint loop')


def joint_pd_gains(model: RobotModel, q: np.ndarray, gains: JointPdGains
                   ) -> tuple[np.ndarray, np.ndarray]:
    """
    Return per-joint stiffness and damping from the diagonal of M(q).

    :param model: robot model giving M.
    :param q: configuration (6,), rad.
    :param gains: bandwidth and damping ratio.
    :return: (k_p in N m/rad, k_d in N m s/rad), each (6,).
    :raises ControllerInputError: for a malformed q.
    """
    q = as_array(q, (model.nv,), 'q')
    inertia = np.diag(model.dynamics(q, np.zeros(model.nv)).mass_matrix)
    omega = omega_of(gains.bandwidth_hz)
    return inertia * omega ** 2, 2.0 * gains.damping_ratio * omega * inertia
