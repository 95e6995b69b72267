"""
Simulated SR4C plant: forward dynamics with switchable non-idealities.

The plant integrates ``M(q) v-dot + h(q, v) = tau - f(v)`` at ``PlantConfig.rate_hz`` with the
torque command of one control step held over its substeps. Non-idealities, each switchable:

- joint friction ``f = B v + F_c sat(v / v_s)`` (viscous plus Coulomb), integrated implicitly,
  optionally with a Stribeck term (static friction above Coulomb near rest,
  :mod:`~sr4c_contour.core.sim.stribeck`);
- encoder quantisation and Gaussian measurement noise (seeded, deterministic);
- an actuator delay of whole control steps (a FIFO of commands);
- torque saturation.

Integrator: semi-implicit (symplectic) Euler, ``v+ = v + dt a(q, v)`` then
``q+ = pin.integrate(q, dt v+)``. It is first order but does not pump energy into the
undamped swinging arm as explicit Euler does, and one dynamics evaluation per substep keeps
the substep cheap; at 5-10 kHz its error is far below the effects under study (the tests
bound it against RK45). Friction is not treated explicitly: see
:func:`~sr4c_contour.core.sim.friction_step.solve_friction_step`.
The substep after the Pinocchio calls (friction solve, velocity and position update, bounds
test) is compiled once (:mod:`sr4c_contour.core.sim.friction`) instead of numpy glue per
substep (costs in bench/README.md).

The plant uses its ``RobotModel``'s ``data``; give it a model of its own. Model error belongs
to the controller's model (``RobotModel.scaled``), not to the plant.

The parameters are :mod:`~sr4c_contour.core.sim.plant_config` (presets:
:mod:`~sr4c_contour.core.sim.plant_presets`); the safe-state brake is
:mod:`~sr4c_contour.core.sim.brake`.
"""

from collections import deque
import math

import numpy as np
import pinocchio as pin
from sr4c_contour.core.errors import SimError
from sr4c_contour.core.jit import kernel
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim import friction as kernels
from sr4c_contour.core.sim.plant_config import PlantConfig
from sr4c_contour.core.sim.stribeck import stribeck_substep

#: Active-set iterations of one friction step before the coordinate-descent fallback.
FRICTION_ITERATIONS = 20
_NO_NOISE = np.zeros(0)


@kernel
def encoder_reading(q, noise, step, out):
    """
    Read the encoders: ``q`` plus ``noise``, rounded to whole steps of ``step``.

    :param q: true joint positions (n,), rad.
    :param noise: noise of this reading (n,), rad, or an empty array for none.
    :param step: the joint-side quantisation step, rad; 0 for none.
    :param out: (n,) written: the reading, rad.
    """
    for i in range(q.shape[0]):
        x = q[i] + noise[i] if noise.shape[0] else q[i]
        # np.rint rounds half to even, as np.round does for 0 decimals.
        out[i] = np.rint(x / step) * step if step > 0.0 else x


#: Encoder readings whose noise is drawn in one call (the same numbers as one draw per
#: reading: the generator fills an array in order).
NOISE_BLOCK_READINGS = 1024


class PlantError(SimError, RuntimeError):
    """The simulation cannot continue: joint limit, non-finite state or velocity blow-up."""


class PlantInputError(PlantError, ValueError):
    """An argument to the plant (torque, duration, state) has the wrong shape or value."""


def state_vector(name: str, value: np.ndarray, size: int = 6) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantInputError(f'{name} must be {size} numbers, got {value!r}') from error
    if array.shape != (size,):
        raise PlantInputError(f'{name} must have shape ({size},), got {array.shape}')
    if not finite_vector(array):
        raise PlantInputError(f'{name} has non-finite entries: {array.tolist()}')
    return array


@kernel
def finite_vector(vector):
    """
    Tell whether every entry of a float vector is finite.

    :param vector: (n,) float array.
    :return: False at the first NaN or inf.
    """
    for i in range(vector.shape[0]):
        if not math.isfinite(vector[i]):
            return False
    return True


@kernel
def saturate(command, limits, out, counts):
    """
    Clip a finite torque command to +-limits into out, counting each joint that was clipped.

    :param command: (n,) finite torques, N m.
    :param limits: (n,) positive limits, N m.
    :param out: (n,), written: the clipped torques.
    :param counts: (n,) int, incremented for each clipped joint.
    :return: whether any joint was clipped.
    """
    clipped = False
    for i in range(command.shape[0]):
        value, bound = command[i], limits[i]
        out[i] = min(max(value, -bound), bound)
        if out[i] != value:
            counts[i] += 1
            clipped = True
    return clipped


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
        joints = self._joints = model.nv
        for what, value in (('friction', config.friction), ('torque_limits_nm',
                                                            config.torque_limits_nm)):
            count = (None if value is None else
                     value.joint_count if what == 'friction' else len(value))
            if count is not None and count != joints:
                raise PlantInputError(f"the plant config's {what} is for {count} joints, the "
                                      f'arm has {joints}')
        q0 = state_vector('q0', q0, joints)
        v0 = np.zeros(joints) if v0 is None else state_vector('v0', v0, joints)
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
        self._viscous_dt = (np.zeros(joints) if friction is None
                            else np.array(friction.viscous_nm_s_per_rad) * self._dt)
        self._coulomb_impulse = (np.zeros(joints) if friction is None
                                 else np.array(friction.coulomb_nm) * self._dt)
        self._smoothing = 0.0 if friction is None else friction.smoothing_velocity_rad_s
        self._regions = np.zeros(joints, dtype=np.int64)
        # A Stribeck term (static friction S above Coulomb, decaying over v_St) when the
        # friction has one; its substep is stribeck.stribeck_substep, else friction_substep.
        self._stribeck = friction is not None and friction.has_stribeck
        self._constants = np.array((
            self._viscous_dt, self._coulomb_impulse, self._hard_lower, self._hard_upper,
            self._max_speed,
            np.array(friction.stribeck_nm) * self._dt if self._stribeck else np.zeros(joints),
            np.array(friction.stribeck_velocity_rad_s) if self._stribeck else np.zeros(joints)))
        self._limits = (None if config.torque_limits_nm is None
                        else np.array(config.torque_limits_nm))
        self._step = 0.0 if config.encoder is None else config.encoder.joint_step_rad
        self._noise_std = config.noise_std_rad
        # The control period of the last step and its substep count (the same every step).
        self._last_duration: tuple[float, int] = (math.nan, 0)
        self._rng = np.random.Generator(np.random.PCG64(config.seed))
        self._noise = np.empty((0, joints))
        self._noise_row = 0
        initial = (model.gravity(q0) if tau_initial_nm is None
                   else state_vector('tau_initial_nm', tau_initial_nm, joints))
        self._delay_line = deque(initial.copy() for _ in range(config.actuator_delay_steps))
        self._applied = initial.copy()
        self._failure: str | None = None
        self.control_steps = 0
        self.saturated_steps = 0
        self.saturation_counts = np.zeros(joints, dtype=int)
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
        noise = _NO_NOISE
        if self._noise_std > 0.0:
            if self._noise_row == len(self._noise):
                self._noise = self._rng.normal(0.0, self._noise_std,
                                               (NOISE_BLOCK_READINGS, self._joints))
                self._noise_row = 0
            noise = self._noise[self._noise_row]
            self._noise_row += 1
        reading = np.empty(self._joints)
        encoder_reading(self._state[0], noise, self._step, reading)
        return reading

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
        command = state_vector('tau_command_nm', tau_command_nm, self._joints)
        last_duration, count = self._last_duration
        if duration_s != last_duration:
            count = self.substeps_for(duration_s)
            self._last_duration = (duration_s, count)
        if self._delay_line:
            self._delay_line.append(command)
            command = self._delay_line.popleft()
        if self._limits is not None:
            clamped = np.empty(self._joints)
            if saturate(command, self._limits, clamped, self.saturation_counts):
                self.saturated_steps += 1
            command = clamped
        self._applied = command
        self.control_steps += 1
        self._substeps_with(command, count)

    def _substeps_with(self, tau: np.ndarray, count: int) -> None:
        """Integrate ``count`` substeps under the torque ``tau`` (the names bound once)."""
        model, data, dt = self._pin_model, self._pin_data, self._dt
        constants, regions, smoothing = self._constants, self._regions, self._smoothing
        friction = self._has_friction
        crba, nle, aba = pin.crba, pin.nonLinearEffects, pin.aba
        friction_substep = (stribeck_substep if self._stribeck else kernels.friction_substep)
        ideal_substep = kernels.ideal_substep
        # The substeps alternate between the two buffers: (state, out, q, v) of each parity,
        # the row views taken once per control step.
        first, second = self._state, self._next
        buffers = ((first, second, first[0], first[1]), (second, first, second[0], second[1]))
        start = self._substeps
        try:
            for i in range(count):
                state, out, q, v = buffers[i & 1]
                if friction:
                    status, inside = friction_substep(
                        crba(model, data, q), nle(model, data, q, v), tau, state, out,
                        constants, regions, dt, smoothing, FRICTION_ITERATIONS)
                    if status:
                        if status == kernels.NOT_SPD:
                            raise PlantError('the step matrix is not positive definite at '
                                             f't = {self.t:.6f} s')
                        if status == kernels.NOT_UNIQUE:
                            raise PlantError(
                                f'the Stribeck friction falls faster with speed than the '
                                f'inertia of a substep allows at t = {self.t:.6f} s (the '
                                'implicit step has no unique solution): raise the plant rate '
                                'or the Stribeck velocity')
                        self.friction_fallbacks += status == kernels.FALLBACK
                else:
                    inside = ideal_substep(aba(model, data, q, v, tau), state, out, constants,
                                           dt)
                if not inside:
                    # One combined test per substep in the kernel (NaN fails it); diagnose
                    # here. The state stays at the last valid substep.
                    self._check_state(out[0].copy(), out[1].copy(),
                                      self._t0 + (self._substeps + 1) * dt, PlantError)
                self._substeps += 1
        finally:
            # The state of the last substep done, whatever stopped the loop (its time too).
            self._state, self._next = buffers[(self._substeps - start) & 1][:2]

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
