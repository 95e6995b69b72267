"""
Simulated SR4C plant: forward dynamics with switchable non-idealities.

The plant integrates ``M(q) v-dot + h(q, v) = tau - f(v)`` at ``PlantConfig.rate_hz`` with the
torque command of one control step held over its substeps. Non-idealities, each switchable:

- joint friction ``f = B v + F_c sat(v / v_s)`` (viscous plus Coulomb), integrated implicitly;
- encoder quantisation and Gaussian measurement noise (seeded, deterministic);
- an actuator delay of whole control steps (a FIFO of commands);
- torque saturation.

Integrator: semi-implicit (symplectic) Euler, ``v+ = v + dt a(q, v)`` then
``q+ = pin.integrate(q, dt v+)``. It is first order but does not pump energy into the
undamped swinging arm as explicit Euler does, and one dynamics evaluation per substep keeps
the substep cheap; at 5-10 kHz its error is far below the effects under study (the tests
bound it against RK45). Friction is not treated explicitly: see :func:`solve_friction_step`.
The substep after the Pinocchio calls (friction solve, velocity and position update, bounds
test) is compiled once (:mod:`sr4c_contour.core.sim.friction`) instead of numpy glue per
substep (costs in bench/README.md).

The plant uses its ``RobotModel``'s ``data``; give it a model of its own. Model error belongs
to the controller's model (``RobotModel.scaled``), not to the plant.
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
import pinocchio as pin
from sr4c_contour.core.errors import SimError
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim import friction as kernels

Vector6 = tuple[float, float, float, float, float, float]

ENCODER_SIDES = ('motor', 'joint')
#: Active-set iterations of one friction step before the coordinate-descent fallback.
FRICTION_ITERATIONS = 20


class PlantConfigError(SimError):
    """A plant, friction or encoder parameter is outside its allowed range."""


class PlantError(SimError, RuntimeError):
    """The simulation cannot continue: joint limit, non-finite state or velocity blow-up."""


class PlantInputError(PlantError, ValueError):
    """An argument to the plant (torque, duration, state) has the wrong shape or value."""


def _vector6(name: str, value: Sequence[float], minimum: float = 0.0,
             strictly_positive: bool = False) -> Vector6:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantConfigError(f'{name} must be 6 numbers, got {value!r}') from error
    if array.shape != (6,):
        raise PlantConfigError(f'{name} must have 6 entries, got shape {array.shape}')
    bad = ~np.isfinite(array) | (array <= minimum if strictly_positive else array < minimum)
    if bad.any():
        relation = '>' if strictly_positive else '>='
        raise PlantConfigError(
            f'{name} must be finite and {relation} {minimum}, got {array.tolist()}')
    return tuple(float(x) for x in array)


def _number(name: str, value: float, minimum: float, maximum: float = math.inf,
            strictly_positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise PlantConfigError(f'{name} must be a number, got {value!r}')
    value = float(value)
    low_ok = value > minimum if strictly_positive else value >= minimum
    if not (math.isfinite(value) and low_ok and value <= maximum):
        bracket = '(' if strictly_positive else '['
        raise PlantConfigError(f'{name} = {value!r} is outside {bracket}{minimum}, {maximum}]')
    return value


def _integer(name: str, value: int, minimum: int, maximum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise PlantConfigError(f'{name} must be an integer, got {value!r}')
    if not minimum <= value <= maximum:
        raise PlantConfigError(f'{name} = {value} is outside [{minimum}, {maximum}]')
    return int(value)


@dataclass(frozen=True)
class FrictionConfig:
    """
    Joint friction ``f_i = B_i v_i + F_c,i sat(v_i / v_s)`` at the joint (output) side.

    ``sat`` is the unit saturation; ``smoothing_velocity_rad_s = 0`` gives exact set-valued
    Coulomb friction (stiction: a joint sticks while the other torques on it are below
    ``F_c``), a positive value replaces the jump by a linear ramp of width ``2 v_s``.
    """

    viscous_nm_s_rad: Vector6
    coulomb_nm: Vector6
    smoothing_velocity_rad_s: float = 0.0

    def __post_init__(self) -> None:
        """
        Validate and normalise the fields.

        :raises PlantConfigError: on negative or non-finite values or a wrong length.
        """
        object.__setattr__(self, 'viscous_nm_s_rad',
                           _vector6('friction.viscous_nm_s_rad', self.viscous_nm_s_rad))
        object.__setattr__(self, 'coulomb_nm', _vector6('friction.coulomb_nm', self.coulomb_nm))
        object.__setattr__(self, 'smoothing_velocity_rad_s',
                           _number('friction.smoothing_velocity_rad_s',
                                   self.smoothing_velocity_rad_s, 0.0, 10.0))


@dataclass(frozen=True)
class EncoderConfig:
    """
    Incremental or absolute position encoder.

    ``counts_per_revolution`` counts per revolution of the shaft it sits on; on the motor side
    the joint step is ``2 pi / (counts * gear_ratio)``, on the joint side ``2 pi / counts``
    (the gear ratio is then irrelevant). ``None`` counts means an unquantised reading.
    """

    counts_per_revolution: int | None
    gear_ratio: float = 1.0
    side: str = 'motor'

    def __post_init__(self) -> None:
        """
        Validate the fields.

        :raises PlantConfigError: on a count below 2, a non-positive gear ratio or an unknown
            side.
        """
        if self.counts_per_revolution is not None:
            _integer('encoder.counts_per_revolution', self.counts_per_revolution, 2, 2**40)
        object.__setattr__(self, 'gear_ratio',
                           _number('encoder.gear_ratio', self.gear_ratio, 0.0, 1e4,
                                   strictly_positive=True))
        if self.side not in ENCODER_SIDES:
            raise PlantConfigError(
                f'encoder.side must be one of {ENCODER_SIDES}, got {self.side!r}')

    @property
    def joint_step_rad(self) -> float:
        """
        Return the quantisation step on the joint angle (0 when unquantised).

        :return: step in rad.
        """
        if self.counts_per_revolution is None:
            return 0.0
        gear = self.gear_ratio if self.side == 'motor' else 1.0
        return 2.0 * math.pi / (self.counts_per_revolution * gear)


@dataclass(frozen=True)
class PlantConfig:
    """
    Simulated plant parameters.

    ``actuator_delay_steps`` counts control steps (calls of :meth:`SimulatedPlant.step`).
    ``joint_limit_margin_rad`` is how far beyond the joint limits the hard stops sit: the
    plant raises :class:`PlantError` when a joint passes its stop. ``blowup_speed_factor``
    times a joint's velocity limit is the speed taken as a numerical blow-up.
    """

    rate_hz: float
    friction: FrictionConfig | None = None
    encoder: EncoderConfig | None = None
    noise_std_rad: float = 0.0
    seed: int = 0
    actuator_delay_steps: int = 0
    torque_limits_nm: Vector6 | None = None
    joint_limit_margin_rad: float = 0.05
    blowup_speed_factor: float = 10.0

    def __post_init__(self) -> None:
        """
        Validate and normalise the fields.

        :raises PlantConfigError: naming the field and its allowed range.
        """
        object.__setattr__(self, 'rate_hz', _number('rate_hz', self.rate_hz, 0.0, 1e6,
                                                    strictly_positive=True))
        if self.friction is not None and not isinstance(self.friction, FrictionConfig):
            raise PlantConfigError(f'friction must be a FrictionConfig or None, '
                                   f'got {self.friction!r}')
        if self.encoder is not None and not isinstance(self.encoder, EncoderConfig):
            raise PlantConfigError(f'encoder must be an EncoderConfig or None, '
                                   f'got {self.encoder!r}')
        object.__setattr__(self, 'noise_std_rad',
                           _number('noise_std_rad', self.noise_std_rad, 0.0, 0.1))
        _integer('seed', self.seed, 0, 2**63 - 1)
        _integer('actuator_delay_steps', self.actuator_delay_steps, 0, 1000)
        if self.torque_limits_nm is not None:
            object.__setattr__(self, 'torque_limits_nm',
                               _vector6('torque_limits_nm', self.torque_limits_nm,
                                        strictly_positive=True))
        object.__setattr__(self, 'joint_limit_margin_rad',
                           _number('joint_limit_margin_rad', self.joint_limit_margin_rad,
                                   0.0, 1.0))
        object.__setattr__(self, 'blowup_speed_factor',
                           _number('blowup_speed_factor', self.blowup_speed_factor, 1.0, 1e3))

    @property
    def dt_s(self) -> float:
        """
        Return the integration step.

        :return: 1 / rate_hz in s.
        """
        return 1.0 / self.rate_hz


def ideal_plant_config(rate_hz: float, seed: int = 0) -> PlantConfig:
    """
    Return a plant without non-idealities: no friction, exact readings, no delay, no limits.

    :param rate_hz: integration rate.
    :param seed: noise seed (unused while the noise is zero; kept for a uniform interface).
    :return: the configuration.
    """
    return PlantConfig(rate_hz=rate_hz, seed=seed)


# Assumed values for a small 6-axis arm with 1-2 kg links (not from the paper, which gives
# none); see realistic_plant_config for the reasoning.
REALISTIC_GEAR_RATIO = 50.0
REALISTIC_ENCODER_COUNTS = 2**17
REALISTIC_VISCOUS_NM_S_RAD: Vector6 = (0.04, 0.04, 0.03, 0.01, 0.01, 0.01)
REALISTIC_COULOMB_FRACTION = 0.02
REALISTIC_COULOMB_NM: Vector6 = tuple(REALISTIC_COULOMB_FRACTION * limit
                                      for limit in EFFORT_LIMIT_NM)


def realistic_plant_config(rate_hz: float, seed: int = 0) -> PlantConfig:
    """
    Return a plant with typical non-idealities of a small harmonic-drive arm.

    All values are assumptions from typical datasheet ranges, not from the paper:

    - Encoders: 17-bit (131072 counts/rev) single-turn absolute encoders on the motors, 50:1
      harmonic drives (CSF/CSG-14..20 class units come in 50..160:1): joint step
      ``2 pi / (131072 * 50) = 9.6e-7 rad`` (about 0.5 um at the 0.5 m reach).
    - Measurement noise: 1.0e-6 rad standard deviation on the joint angle before the count
      (about one count of jitter); transmission error of the drive is not modelled.
    - Viscous friction (0.04, 0.04, 0.03, 0.01, 0.01, 0.01) N m s/rad at the joints: the
      0.01-0.05 N m s/rad of small harmonic drives at room temperature.
    - Coulomb friction 2 % of the rated torque (1-5 % is typical of harmonic drives):
      (0.4, 0.4, 0.24, 0.08, 0.08, 0.04) N m, exact stick-slip (no smoothing).
    - Actuator delay: one control step (drive bus and current loop).
    - Torque saturation at the rated torques ``EFFORT_LIMIT_NM`` = (20, 20, 12, 4, 4, 2) N m.

    The reflected rotor inertia (armature) of the drives is not part of this configuration: it
    belongs to the robot model the plant integrates (``RobotModel(armature_kg_m2=...)``, scenario
    key ``robot.armature_kg_m2``); without it the wrist links are very light (~5e-5 kg m^2 on
    joint 6).

    :param rate_hz: integration rate.
    :param seed: seed of the measurement noise.
    :return: the configuration.
    """
    return PlantConfig(
        rate_hz=rate_hz,
        friction=FrictionConfig(REALISTIC_VISCOUS_NM_S_RAD, REALISTIC_COULOMB_NM, 0.0),
        encoder=EncoderConfig(REALISTIC_ENCODER_COUNTS, REALISTIC_GEAR_RATIO, 'motor'),
        noise_std_rad=1.0e-6,
        seed=seed,
        actuator_delay_steps=1,
        torque_limits_nm=tuple(EFFORT_LIMIT_NM),
    )


def solve_friction_step(system: np.ndarray, rhs: np.ndarray, impulse_limit: np.ndarray,
                        smoothing_velocity_rad_s: float = 0.0,
                        regions: np.ndarray | None = None,
                        max_iterations: int = FRICTION_ITERATIONS
                        ) -> tuple[np.ndarray, np.ndarray, bool]:
    """
    Solve one implicit step with Coulomb friction: ``A v = b - p``, ``p_i = P_i sat(v_i/v_s)``.

    With ``A = M + dt B`` (viscous friction taken at the new velocity), ``b = M v + dt (tau -
    h)`` and ``P = dt F_c``, ``v`` is the velocity after the step and ``p`` the Coulomb
    impulse evaluated at that velocity (backward Euler). For ``v_s = 0``, ``sat`` is the set
    valued sign: a stuck joint (``v_i = 0``) takes any ``|p_i| <= P_i``. Why implicit: on the
    wrist (``M_66 ~ 5e-5 kg m^2``) an explicit Coulomb impulse ``dt F_c / M_66`` is about
    0.1 rad/s per 10 kHz substep, so an explicit (or tanh-smoothed, once-linearised) model
    flips the velocity sign every substep around zero: chatter. The implicit step is the
    minimiser of the strictly convex ``0.5 v'A v - b'v + sum_i phi_i(v_i)`` (``phi_i`` the
    Huber-type friction potential), unique and found exactly: a primal-dual active set method
    on the regions {-1 sliding back, 0 stuck or on the ramp, +1 sliding forward}, warm started
    from the previous substep's regions (one or two linear solves in practice), with a
    coordinate-descent fallback should the active sets cycle.

    :param system: ``A`` (n, n), symmetric positive definite.
    :param rhs: ``b`` (n,).
    :param impulse_limit: ``P`` (n,) >= 0; joints with 0 have no Coulomb friction.
    :param smoothing_velocity_rad_s: ``v_s`` >= 0.
    :param regions: warm start (n,) of -1/0/+1, or ``None`` (all stuck).
    :param max_iterations: active-set iterations before the fallback.
    :return: (velocity, regions, converged by active sets without fallback).
    :raises PlantError: when a step matrix is not positive definite.
    """
    system = np.ascontiguousarray(system, dtype=float)
    rhs = np.ascontiguousarray(rhs, dtype=float)
    limit = np.ascontiguousarray(impulse_limit, dtype=float)
    start = (np.zeros(rhs.size, dtype=np.int64) if regions is None
             else np.ascontiguousarray(regions, dtype=np.int64))
    v, new_regions, status = kernels.friction_solve(
        system, rhs, limit, float(smoothing_velocity_rad_s), start, int(max_iterations))
    if status == kernels.NOT_SPD:
        raise PlantError('the step matrix is not positive definite')
    return v, new_regions, status == kernels.CONVERGED


def safe_torque(model: RobotModel, q: np.ndarray, v: np.ndarray,
                damping_nm_s_rad: float | Sequence[float]) -> np.ndarray:
    """
    Return the brake torque ``g(q) - D v``: gravity compensation plus joint damping.

    Held for ``T`` seconds per sample (a control step), explicit damping of a joint of inertia
    ``M_ii`` is stable only for ``D_i T / M_ii < 2``; keep ``D_i T / M_ii`` well below 1 (see
    :func:`brake_damping`). With the plant's own model the arm then loses kinetic energy at
    the rate ``v' D v`` (the Coriolis terms do no work) and comes to rest.

    :param model: model used for the gravity torques.
    :param q: joint positions (6,) in rad.
    :param v: joint velocities (6,) in rad/s (measured or estimated).
    :param damping_nm_s_rad: joint damping, scalar or (6,), >= 0.
    :return: (6,) torques in N m.
    :raises PlantInputError: on a wrong shape, a non-finite value or negative damping.
    """
    q = _state_vector('q', q)
    v = _state_vector('v', v)
    damping = np.broadcast_to(np.asarray(damping_nm_s_rad, dtype=float), (6,))
    if not np.all(np.isfinite(damping)) or np.any(damping < 0.0):
        raise PlantInputError(f'damping must be finite and >= 0, got {damping.tolist()}')
    return model.gravity(q) - damping * v


def brake_damping(model: RobotModel, q: np.ndarray, time_constant_s: float) -> np.ndarray:
    """
    Return per-joint damping ``D_i = M_ii(q) / time_constant`` for :func:`safe_torque`.

    Each joint alone then decays with the given time constant; choose it at least ten times
    the hold time of the torque (the control period) for a stable, delay-tolerant brake.

    :param model: model used for the mass matrix.
    :param q: joint positions (6,) in rad.
    :param time_constant_s: decay time constant, > 0.
    :return: (6,) damping in N m s/rad.
    :raises PlantInputError: on a non-positive time constant.
    """
    if not (math.isfinite(time_constant_s) and time_constant_s > 0.0):
        raise PlantInputError(f'time_constant_s must be > 0, got {time_constant_s!r}')
    return np.diag(model.dynamics(_state_vector('q', q), np.zeros(6)).mass_matrix).copy() \
        / time_constant_s


def _state_vector(name: str, value: np.ndarray) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantInputError(f'{name} must be 6 numbers, got {value!r}') from error
    if array.shape != (6,):
        raise PlantInputError(f'{name} must have shape (6,), got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise PlantInputError(f'{name} has non-finite entries: {array.tolist()}')
    return array


class SimulatedPlant:
    """The SR4C arm integrated forward in time under torque commands."""

    def __init__(self, model: RobotModel, config: PlantConfig, q0: np.ndarray,
                 v0: np.ndarray | None = None, t0: float = 0.0,
                 tau_initial_nm: np.ndarray | None = None) -> None:
        """
        Place the arm at (q0, v0) at time t0.

        :param model: the plant's own model (its ``data`` is used for every substep).
        :param config: plant parameters.
        :param q0: initial joint positions (6,) in rad, inside the hard stops.
        :param v0: initial joint velocities (6,) in rad/s (default zero).
        :param t0: initial time in s.
        :param tau_initial_nm: torque in the delay line before the first commands arrive
            (default: gravity compensation at q0, a drive that was holding the arm).
        :raises PlantInputError: on a wrong shape, a non-finite value or q0 beyond the stops.
        """
        if not isinstance(config, PlantConfig):
            raise PlantInputError(f'config must be a PlantConfig, got {config!r}')
        self.model = model
        self.config = config
        self._pin_model = model.model
        self._pin_data = model.data
        self._dt = config.dt_s
        self._names = model.joint_names
        self._hard_lower = model.lower_limits_rad - config.joint_limit_margin_rad
        self._hard_upper = model.upper_limits_rad + config.joint_limit_margin_rad
        self._max_speed = config.blowup_speed_factor * model.velocity_limits_rad_s
        if model.model.nq != model.model.nv:
            # The compiled substep integrates q + dt v, which is pin.integrate only there.
            raise PlantInputError(
                f'the plant needs a model whose configuration is a vector space (nq == nv), '
                f'got nq = {model.model.nq}, nv = {model.model.nv}')
        q0 = _state_vector('q0', q0)
        v0 = np.zeros(6) if v0 is None else _state_vector('v0', v0)
        if not math.isfinite(t0):
            raise PlantInputError(f't0 must be finite, got {t0!r}')
        self._check_state(q0, v0, float(t0), PlantInputError)
        # Rows q and v; the substep kernels write the next state into the other buffer.
        self._state = np.array((q0, v0))
        self._next = np.empty_like(self._state)
        self._t0 = float(t0)
        self._substeps = 0
        friction = config.friction
        self._has_friction = friction is not None
        self._viscous_dt = (np.zeros(6) if friction is None
                            else np.array(friction.viscous_nm_s_rad) * self._dt)
        self._coulomb_impulse = (np.zeros(6) if friction is None
                                 else np.array(friction.coulomb_nm) * self._dt)
        self._smoothing = 0.0 if friction is None else friction.smoothing_velocity_rad_s
        self._regions = np.zeros(6, dtype=np.int64)
        self._constants = np.array((self._viscous_dt, self._coulomb_impulse, self._hard_lower,
                                    self._hard_upper, self._max_speed))
        self._limits = (None if config.torque_limits_nm is None
                        else np.array(config.torque_limits_nm))
        self._step = 0.0 if config.encoder is None else config.encoder.joint_step_rad
        self._rng = np.random.Generator(np.random.PCG64(config.seed))
        initial = (model.gravity(q0) if tau_initial_nm is None
                   else _state_vector('tau_initial_nm', tau_initial_nm))
        self._delay_line = deque(initial.copy() for _ in range(config.actuator_delay_steps))
        self._applied = initial.copy()
        self._failure: str | None = None
        self.control_steps = 0
        self.saturated_steps = 0
        self.saturation_counts = np.zeros(6, dtype=int)
        self.friction_fallbacks = 0

    @property
    def q(self) -> np.ndarray:
        """Return the true joint positions (6,) in rad (a copy)."""
        return self._state[0].copy()

    @property
    def v(self) -> np.ndarray:
        """Return the true joint velocities (6,) in rad/s (a copy)."""
        return self._state[1].copy()

    @property
    def t(self) -> float:
        """Return the simulation time in s."""
        return self._t0 + self._substeps * self._dt

    @property
    def substeps(self) -> int:
        """Return the number of integration substeps taken so far."""
        return self._substeps

    @property
    def applied_torque(self) -> np.ndarray:
        """Return the torque applied during the last control step, after delay and saturation."""
        return self._applied.copy()

    def measure(self) -> np.ndarray:
        """
        Read the encoders: true position plus seeded noise, then quantised to whole counts.

        The noise stands for shaft vibration and electrical jitter in front of the counter, so
        a reading is always a whole number of counts, as a real encoder's is.

        :return: measured joint positions (6,) in rad.
        """
        q = self._state[0]
        if self.config.noise_std_rad > 0.0:
            q = q + self._rng.normal(0.0, self.config.noise_std_rad, 6)
        if self._step > 0.0:
            # np.rint is what np.round does for 0 decimals, without its Python wrapper.
            q = np.rint(q / self._step) * self._step
        return q.copy()

    def substeps_for(self, duration_s: float) -> int:
        """
        Return the number of substeps in a duration.

        :param duration_s: duration in s.
        :return: the whole number of substeps.
        :raises PlantInputError: when the duration is not a positive whole number of substeps.
        """
        exact = duration_s * self.config.rate_hz if math.isfinite(duration_s) else math.nan
        count = round(exact) if math.isfinite(exact) else 0
        if count < 1 or abs(exact - count) > 1e-6:
            raise PlantInputError(
                f'duration_s = {duration_s!r} must be a positive whole number of plant steps '
                f'of {self._dt!r} s ({exact!r} steps)')
        return count

    def step(self, tau_command_nm: np.ndarray, duration_s: float) -> None:
        """
        Apply one control step: delay, saturate, hold and integrate the torque.

        :param tau_command_nm: commanded joint torques (6,) in N m.
        :param duration_s: length of the control step, a whole number of substeps.
        :raises PlantInputError: on a bad torque or duration (nothing is integrated).
        :raises PlantError: on a hard-stop violation, non-finite state or velocity blow-up;
            the state stays at the last valid substep and further steps raise again.
        """
        if self._failure is not None:
            raise PlantError(f'the plant stopped earlier: {self._failure}')
        command = _state_vector('tau_command_nm', tau_command_nm)
        count = self.substeps_for(duration_s)
        if self._delay_line:
            self._delay_line.append(command)
            command = self._delay_line.popleft()
        if self._limits is not None:
            clamped = np.clip(command, -self._limits, self._limits)
            saturated = clamped != command
            if saturated.any():
                self.saturated_steps += 1
                self.saturation_counts += saturated
            command = clamped
        self._applied = command
        self.control_steps += 1
        for _ in range(count):
            self._substep(command)

    def _substep(self, tau: np.ndarray) -> None:
        model, data, dt = self._pin_model, self._pin_data, self._dt
        state, out = self._state, self._next
        q, v = state
        if self._has_friction:
            status, inside = kernels.friction_substep(
                pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, v), tau, state,
                out, self._constants, self._regions, dt, self._smoothing, FRICTION_ITERATIONS)
            if status == kernels.NOT_SPD:
                raise PlantError('the step matrix is not positive definite at t = '
                                 f'{self.t:.6f} s')
            self.friction_fallbacks += status == kernels.FALLBACK
        else:
            inside = kernels.ideal_substep(pin.aba(model, data, q, v, tau), state, out,
                                           self._constants, dt)
        if not inside:
            # One combined test per substep in the kernel (NaN fails it); diagnose here. The
            # state stays at the last valid substep.
            self._check_state(out[0].copy(), out[1].copy(),
                              self._t0 + (self._substeps + 1) * dt, PlantError)
        self._state, self._next = out, state
        self._substeps += 1

    def _check_state(self, q: np.ndarray, v: np.ndarray, t: float, error: type) -> None:
        message = None
        for i, name in enumerate(self._names):
            if not (math.isfinite(q[i]) and math.isfinite(v[i])):
                message = (f'{name} state is not finite (q = {q[i]!r} rad, v = {v[i]!r} rad/s) '
                           f'at t = {t:.6f} s')
            elif not self._hard_lower[i] <= q[i] <= self._hard_upper[i]:
                message = (f'{name} position {q[i]:.6f} rad is beyond its hard stops '
                           f'[{self._hard_lower[i]:.6f}, {self._hard_upper[i]:.6f}] rad '
                           f'at t = {t:.6f} s')
            elif abs(v[i]) > self._max_speed[i]:
                message = (f'{name} velocity {v[i]:.6f} rad/s exceeds the blow-up bound '
                           f'{self._max_speed[i]:.6f} rad/s at t = {t:.6f} s')
            if message is not None:
                break
        if message is None:
            return
        if error is PlantError:
            self._failure = message
        raise error(message)
