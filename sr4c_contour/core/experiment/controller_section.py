"""
The controller's section of a run (``controller.*``): the stack's settings and the law's gains.

Two kinds of keys:

- keys of the controller stack, the same for every law: ``controller.type``, the model error,
  the velocity source (filter, observer :class:`ObserverSection`, or its Kalman form
  :class:`KalmanSection`), the nominal friction model (:class:`FrictionModelSection`), the
  compensation switches (friction feed-forward, its online adaptation
  :class:`AdaptationSection`, disturbance compensation), the drive delay the controller
  assumes, the learning over laps (:class:`LearningSection`). These are structural (read-only
  while running).
- the gains of each registered law, ``controller.<law>.<field>``, generated from the fields of
  its :class:`~sr4c_contour.core.control.gains.Gains` dataclass (default, unit, range,
  description: declared once, there); live gains may change while running. The section keeps
  the values given for every law and builds the gains of the law in use once
  (:attr:`ControllerSection.gains`), with the law's rules between its fields.

The controller's friction model is its own: nothing here reads the plant's friction keys.
"""

from dataclasses import dataclass, field, replace
import enum
import math
from types import MappingProxyType
from typing import Any, ClassVar, Mapping

from sr4c_contour.core.control.friction import load_friction_model
from sr4c_contour.core.control.friction_adaptation import AdaptationSettings
from sr4c_contour.core.control.gains import Gains
from sr4c_contour.core.control.learning import (
    CUTOFF_RANGE_HZ, FILTER_ORDER_RANGE, LEARNING_GAIN_RANGE, LearningGains)
from sr4c_contour.core.control.registry import controller_class, controller_names
from sr4c_contour.core.errors import ControlError
from sr4c_contour.core.experiment.config_section import Section
from sr4c_contour.core.experiment.settings import ScenarioError, Setting, setting
from sr4c_contour.core.robot.joint_friction import DEFAULT_SMOOTHING_VELOCITY_RAD_S, JointFriction
from sr4c_contour.core.sim.plant_presets import (
    REALISTIC_COULOMB_NM, REALISTIC_ENCODER_COUNTS, REALISTIC_GEAR_RATIO,
    REALISTIC_VISCOUS_NM_S_RAD)

# The encoder step the controller is told by default: the realistic arm's (17-bit on the motor,
# 50:1 drive), a datasheet value a real controller knows; never read from the plant.
_ENCODER_STEP_RAD = 2.0 * math.pi / (REALISTIC_ENCODER_COUNTS * REALISTIC_GEAR_RATIO)


class VelocitySource(enum.StrEnum):
    """Where the law's joint velocity comes from (``controller.velocity_source``)."""

    FILTER = 'filter'
    OBSERVER = 'observer'
    KALMAN = 'kalman'

    @property
    def model_based(self) -> bool:
        """Return True when a model-based observer, placed or Kalman, gives the velocity."""
        return self is not VelocitySource.FILTER


@dataclass(frozen=True)
class ObserverSection(Section):
    """The model-based joint observer (``controller.observer.*``)."""

    prefix: ClassVar[str] = 'controller.observer'
    bandwidth_hz: float = setting(
        200.0, 'Pole of the per-joint observer (position, velocity, disturbance torque): all '
        'three poles at -2 pi f', 'Hz', minimum=1.0, maximum=2000.0)


@dataclass(frozen=True)
class KalmanSection(Section):
    """The observer's gains from a steady-state Kalman filter (``controller.kalman.*``)."""

    prefix: ClassVar[str] = 'controller.kalman'
    noise_std_rad: float = setting(
        1.0e-6, 'Encoder noise the Kalman observer is told (standard deviation on the joint '
        'angle, before the count)', 'rad', minimum=0.0, maximum=0.1)
    encoder_step_rad: float = setting(
        _ENCODER_STEP_RAD, 'One encoder count on the joint angle, as the Kalman observer is '
        'told (its quantisation is taken as uniform noise of variance step^2 / 12)', 'rad',
        minimum=0.0, maximum=0.1)
    disturbance_noise_nm: float = setting(
        0.01, "Process noise of the Kalman observer: the disturbance torque's random walk per "
        'square root of a second (larger: a faster disturbance estimate that passes more '
        'encoder noise)', 'N m/sqrt(s)', minimum=1e-9, maximum=1e4)


@dataclass(frozen=True)
class AdaptationSection(Section):
    """Online adaptation of the friction feed-forward (``controller.adaptation.*``)."""

    prefix: ClassVar[str] = 'controller.adaptation'
    memory_s: float = setting(
        2.0, 'Memory T of the recursive least squares (forgetting exp(-dt / T) per sample)',
        's', minimum=1e-3, maximum=1e6)
    prior_std_fraction: float = setting(
        0.5, "Standard deviation of the nominal model (the estimate's prior) relative to its "
        'values', minimum=1e-6, maximum=100.0)
    sample_noise_nm: float = setting(
        0.01, "Noise of one friction sample (the feed-forward minus the DOB's estimate)", 'N m',
        minimum=1e-9, maximum=100.0)
    min_speed_rad_s: float = setting(
        0.01, 'A joint slower than this is not taken as sliding: no sample, estimate frozen',
        'rad/s', minimum=1e-9, maximum=100.0)
    reversal_guard_s: float = setting(
        0.1, 'How long a joint must have slid before its samples count (away from reversals '
        'and stops)', 's', minimum=0.0, maximum=100.0)
    max_factor: float = setting(
        3.0, 'The estimate is bounded to [0, max_factor x the nominal model]', minimum=1.0,
        maximum=100.0)
    settled_observer_hz: float = setting(
        0.0, 'Observer poles of a joint once its estimate has taken memory_s worth of '
        'informative samples (0: keep controller.observer.bandwidth_hz); a slower DOB feeds '
        'back less measurement noise once the feed-forward is right; placed observer only',
        'Hz', minimum=0.0, maximum=2000.0)

    def estimator_settings(self) -> AdaptationSettings:
        """
        Return the estimator's settings.

        :return: the settings of :class:`~sr4c_contour.core.control.friction_adaptation.
            FrictionAdaptation`.
        """
        return AdaptationSettings(
            memory_s=self.memory_s, prior_std_fraction=self.prior_std_fraction,
            sample_noise_nm=self.sample_noise_nm, min_speed_rad_s=self.min_speed_rad_s,
            reversal_guard_s=self.reversal_guard_s, max_factor=self.max_factor)


@dataclass(frozen=True)
class FrictionModelSection(Section):
    """The controller's nominal friction model (``controller.friction_model.*``)."""

    prefix: ClassVar[str] = 'controller.friction_model'
    coulomb_nm: tuple[float, ...] = setting(
        REALISTIC_COULOMB_NM, "Nominal Coulomb friction of the controller's model, per joint "
        '(ignored when controller.friction_model.file is set)', 'N m', minimum=0.0,
        maximum=100.0, per_joint=True)
    viscous_nm_s_per_rad: tuple[float, ...] = setting(
        REALISTIC_VISCOUS_NM_S_RAD, "Nominal viscous friction of the controller's model, per "
        'joint (ignored when controller.friction_model.file is set)', 'N m s/rad', minimum=0.0,
        maximum=100.0, per_joint=True)
    smoothing_velocity_rad_s: float = setting(
        DEFAULT_SMOOTHING_VELOCITY_RAD_S, 'Velocity scale of the smooth sign tanh(v / v_s) of '
        'the Coulomb feed-forward (small: a slowly reversing joint needs the whole Coulomb step '
        'within a few periods)', 'rad/s', minimum=1e-6, maximum=1.0)
    file: str = setting('', 'Friction model YAML written by identify_friction (per joint '
                        'coulomb_nm, viscous_nm_s_per_rad); empty: use the values above',
                        names_file=True)

    def model(self) -> JointFriction:
        """
        Return the nominal model: read from the file if one is named (once), else the keys.

        :return: the model.
        :raises FrictionModelError: when the file cannot be read or is invalid.
        """
        if not self.file:
            return JointFriction(self.coulomb_nm, self.viscous_nm_s_per_rad,
                                 self.smoothing_velocity_rad_s)
        loaded = self.__dict__.get('_loaded')
        if loaded is None:
            loaded = load_friction_model(self.file, self.smoothing_velocity_rad_s)
            object.__setattr__(self, '_loaded', loaded)
        return loaded


@dataclass(frozen=True)
class LearningSection(Section):
    """Learning over the laps of a closed path (``controller.learning.*``)."""

    prefix: ClassVar[str] = 'controller.learning'
    gain: float = setting(
        0.0, 'Learning gain gamma of the feed-forward learned over the laps of a closed path '
        '(fraction of the repeating error removed per lap; 0 = off); local_frame_ccc and '
        'cartesian_ct', minimum=LEARNING_GAIN_RANGE[0], maximum=LEARNING_GAIN_RANGE[1])
    cutoff_hz: float = setting(20.0, 'Cut-off of the zero-phase Q-filter of the learning '
                               '(-6 dB)', 'Hz', minimum=CUTOFF_RANGE_HZ[0],
                               maximum=CUTOFF_RANGE_HZ[1])
    filter_order: int = setting(2, 'Order of the Butterworth Q-filter (run forwards and '
                                'backwards)', minimum=FILTER_ORDER_RANGE[0],
                                maximum=FILTER_ORDER_RANGE[1])

    @property
    def on(self) -> bool:
        """Tell whether the controller learns (a gain above 0)."""
        return self.gain != 0.0

    def gains(self) -> LearningGains:
        """
        Return the learning's gains.

        :return: gamma, cut-off and filter order.
        """
        return LearningGains(learning_gain=self.gain, cutoff_hz=self.cutoff_hz,
                             filter_order=self.filter_order)


def gain_settings(name: str) -> tuple[Setting, ...]:
    """
    Return the settings ``controller.<name>.<field>`` of one registered law's gains.

    :param name: a ``controller.type``.
    :return: one setting per gain field.
    """
    out = []
    for spec in controller_class(name).gains_type.specs():
        default: Any = spec.default
        if not isinstance(default, bool):
            default = float(default)
        out.append(Setting(f'controller.{name}.{spec.name}', default, spec.description,
                           spec.unit, minimum=spec.minimum, maximum=spec.maximum,
                           read_only=not spec.live))
    return tuple(out)


@dataclass(frozen=True)
class ControllerSection(Section):
    """
    The controller of a run: its stack's settings, the values of every law's gains.

    :attr:`gains` is the law in use's :class:`~sr4c_contour.core.control.gains.Gains`, built
    once from ``law_values[type]`` with the law's rules between its fields; the other laws'
    values are kept (each in its range) so that a run's keys round-trip.
    """

    prefix: ClassVar[str] = 'controller'
    type: str = setting('local_frame_ccc', "Control law: the paper's modified cross-coupled "
                        'control in the local task frame, a baseline, or a registered user law')
    model_mass_scale: float = setting(
        1.0, "Controller model masses and inertias relative to the plant's (model error)",
        minimum=0.1, maximum=10.0)
    velocity_source: VelocitySource = setting(
        VelocitySource.FILTER, 'Joint velocity fed to the law: backward difference and '
        'first-order filter of the measured positions, the model-based observer (poles '
        'placed at controller.observer.bandwidth_hz), or the same observer with steady-state '
        'Kalman gains (controller.kalman.*)')
    velocity_filter_hz: float = setting(
        200.0, 'Cut-off of the filtered velocity estimate from measured positions', 'Hz',
        minimum=1.0, maximum=10000.0)
    observer: ObserverSection = field(default_factory=ObserverSection)
    kalman: KalmanSection = field(default_factory=KalmanSection)
    disturbance_compensation: bool = setting(
        False, "Feed the observer's disturbance torque estimate back (disturbance observer, "
        'DOB); runs the observer')
    friction_feedforward: bool = setting(
        False, 'Add the nominal friction model at the desired joint velocity, evaluated ahead '
        'by the assumed drive delay')
    actuator_delay_steps: int = setting(
        1, 'Delay of the drives the controller assumes, in control steps (its commands reach '
        'the joints this many steps later)', 'steps', minimum=0, maximum=100)
    friction_adaptation: bool = setting(
        False, "Estimate the feed-forward's Coulomb and viscous friction per joint during the "
        "run (recursive least squares on the DOB's disturbance estimate against the velocity, "
        'controller.adaptation.*), starting from the nominal model; needs '
        'controller.friction_feedforward; runs the observer')
    adaptation: AdaptationSection = field(default_factory=AdaptationSection)
    friction_model: FrictionModelSection = field(default_factory=FrictionModelSection)
    learning: LearningSection = field(default_factory=LearningSection)
    law_values: Mapping[str, Mapping[str, Any]] = field(default_factory=dict, repr=False)
    gains: Gains = field(init=False, compare=False)

    def __post_init__(self) -> None:
        """
        Validate the fields and every law's values; build the gains of the law in use.

        :raises ScenarioError: naming the key, the value and what is allowed.
        """
        super().__post_init__()
        names = controller_names()
        if self.type not in names:
            raise ScenarioError(f"'controller.type' is {self.type!r}; allowed values: "
                                f'{", ".join(names)}')
        given = self.law_values
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise ScenarioError(f'gains of unknown controller(s) {unknown}; allowed: '
                                f'{", ".join(names)}')
        values = {}
        for name in names:
            own = dict(given.get(name, {}))
            law = {}
            for item in gain_settings(name):
                field_name = item.key.rsplit('.', 1)[1]
                law[field_name] = item.validate(own.pop(field_name, item.default))
            if own:
                raise ScenarioError(f'unknown gain(s) {sorted(own)} of controller {name!r}; '
                                    f'allowed: {", ".join(law)}')
            values[name] = MappingProxyType(law)
        object.__setattr__(self, 'law_values', MappingProxyType(values))
        try:
            gains = controller_class(self.type).gains_type(**values[self.type])
        except ControlError as error:
            raise ScenarioError(f'controller.{self.type}: {error}') from error
        object.__setattr__(self, 'gains', gains)
        if self.friction_adaptation and not self.friction_feedforward:
            raise ScenarioError("'controller.friction_adaptation' adapts the friction "
                                "feed-forward: it needs 'controller.friction_feedforward' true")
        if (self.adaptation.settled_observer_hz > 0.0
                and self.velocity_source is VelocitySource.KALMAN):
            raise ScenarioError("'controller.adaptation.settled_observer_hz' places the "
                                "observer's poles: it needs controller.velocity_source "
                                f'observer, got {self.velocity_source.value!r}')
        if self.learning.on and gains.learning_loop() is None:
            able = [name for name in names
                    if controller_class(name).gains_type().learning_loop() is not None]
            raise ScenarioError(
                f"'controller.learning.gain' = {self.learning.gain} needs controller.type "
                f'{" or ".join(able)}, got {self.type!r}')

    @classmethod
    def settings(cls) -> tuple[Setting, ...]:
        """
        Return every controller setting: the stack's, then each registered law's gains.

        ``controller.type``'s choices are the registered laws at the time of the call.

        :return: the settings.
        """
        stack = tuple(replace(s, choices=controller_names()) if s.key == 'controller.type'
                      else s for s in super().settings())
        return stack + tuple(s for name in controller_names() for s in gain_settings(name))

    def flat(self) -> dict[str, Any]:
        """
        Return the stack's keys, then every law's gain keys, with plain values.

        :return: dotted key -> value.
        """
        out = super().flat()
        for name, law in self.law_values.items():
            out.update({f'controller.{name}.{key}': value for key, value in law.items()})
        return out

    @classmethod
    def _arguments(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        arguments = super()._arguments(values)
        arguments['law_values'] = _law_values(values)
        return arguments

    def replaced(self, values: Mapping[str, Any]) -> 'ControllerSection':
        """
        Return a copy with some keys changed (validated again); the others are kept.

        :param values: dotted key -> new value.
        :return: the new section, or this one when no key of it changed.
        """
        stack = super().replaced(values)
        gains = _law_values(values)
        if not gains:
            return stack
        merged = {name: {**law, **gains.get(name, {})} for name, law in self.law_values.items()}
        return replace(stack, law_values=merged)


def _law_values(values: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Return the gain values among dotted keys, by law and field."""
    out: dict[str, dict[str, Any]] = {}
    for name in controller_names():
        prefix = f'controller.{name}.'
        law = {key[len(prefix):]: value for key, value in values.items()
               if key.startswith(prefix)}
        if law:
            out[name] = law
    return out
