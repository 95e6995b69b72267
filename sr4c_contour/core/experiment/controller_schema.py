"""
The run settings of the controller: generated from the controller registry and its gains.

Two kinds of keys:

- keys of the controller stack, the same for every law: ``controller.type``, the model error,
  the velocity source (filter or observer), the nominal friction model and the compensation
  switches (friction feed-forward, disturbance compensation), the drive delay the controller
  assumes. These are structural (read-only while running).
- the gains of each registered law, ``controller.<law>.<field>``, generated from the fields of
  its :class:`~sr4c_contour.core.control.gains.Gains` dataclass (default, unit, range,
  description: declared once, there); live gains may change while running.

The controller's friction model is its own: nothing here reads the plant's friction keys.
"""

from typing import Any

from sr4c_contour.core.control.friction import DEFAULT_SMOOTHING_VELOCITY_RAD_S
from sr4c_contour.core.control.learning import (
    CUTOFF_RANGE_HZ, FILTER_ORDER_RANGE, LEARNING_GAIN_RANGE)
from sr4c_contour.core.control.registry import controller_class, controller_names
from sr4c_contour.core.experiment.settings import _s, Setting
from sr4c_contour.core.sim.plant_presets import REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD

VELOCITY_SOURCES = ('filter', 'observer')
LEARNING_LAWS = ('local_frame_ccc', 'cartesian_ct')
"""The laws learning over laps can invert: it learns in the local frame, with their gains."""


def learning_law_error(values: dict[str, Any]) -> str | None:
    """
    Tell why learning over laps cannot run with a run's law, if it cannot.

    :param values: the validated run settings (dotted keys).
    :return: the reason (naming the key, the value and the laws that can), or None.
    """
    gain, kind = values['controller.learning.gain'], values['controller.type']
    if gain == 0.0 or kind in LEARNING_LAWS:
        return None
    return (f"'controller.learning.gain' = {gain} needs controller.type "
            f"{' or '.join(LEARNING_LAWS)} (learning over laps works in the local task frame), "
            f'got {kind!r}; set controller.learning.gain to 0 for it')


def stack_settings() -> tuple[Setting, ...]:
    """
    Return the settings of the controller stack (the same for every law).

    :return: the settings, ``controller.type`` first.
    """
    return (
        _s('controller.type', 'local_frame_ccc', "Control law: the paper's modified "
           'cross-coupled control in the local task frame, a baseline, or a registered user '
           'law', choices=controller_names()),
        _s('controller.model_mass_scale', 1.0, 'Controller model masses and inertias relative '
           "to the plant's (model error)", minimum=0.1, maximum=10.0),
        _s('controller.velocity_source', 'filter', 'Joint velocity fed to the law: backward '
           'difference and first-order filter of the measured positions, or the model-based '
           'observer', choices=VELOCITY_SOURCES),
        _s('controller.velocity_filter_hz', 200.0, 'Cut-off of the filtered velocity estimate '
           'from measured positions', 'Hz', minimum=1.0, maximum=10000.0),
        _s('controller.observer.bandwidth_hz', 200.0, 'Pole of the per-joint observer '
           '(position, velocity, disturbance torque): all three poles at -2 pi f', 'Hz',
           minimum=1.0, maximum=2000.0),
        _s('controller.disturbance_compensation', False, "Feed the observer's disturbance "
           'torque estimate back (disturbance observer, DOB); runs the observer'),
        _s('controller.friction_feedforward', False, 'Add the nominal friction model at the '
           'desired joint velocity, evaluated ahead by the assumed drive delay'),
        _s('controller.actuator_delay_steps', 1, 'Delay of the drives the controller assumes, '
           'in control steps (its commands reach the joints this many steps later)', 'steps',
           minimum=0, maximum=100),
        _s('controller.friction_model.coulomb_nm', list(REALISTIC_COULOMB_NM), 'Nominal '
           "Coulomb friction of the controller's model, per joint (ignored when "
           'controller.friction_model.file is set)', 'N m', length=6, minimum=0.0,
           maximum=100.0),
        _s('controller.friction_model.viscous_nm_s_per_rad', list(REALISTIC_VISCOUS_NM_S_RAD),
           "Nominal viscous friction of the controller's model, per joint (ignored when "
           'controller.friction_model.file is set)', 'N m s/rad', length=6, minimum=0.0,
           maximum=100.0),
        _s('controller.friction_model.smoothing_velocity_rad_s',
           DEFAULT_SMOOTHING_VELOCITY_RAD_S, 'Velocity scale of the smooth sign tanh(v / v_s) '
           'of the Coulomb feed-forward (small: a slowly reversing joint needs the whole '
           'Coulomb step within a few periods)', 'rad/s', minimum=1e-6, maximum=1.0),
        _s('controller.friction_model.file', '', 'Friction model YAML written by '
           'identify_friction (per joint coulomb_nm, viscous_nm_s_per_rad); empty: use the '
           'values above'),
        _s('controller.learning.gain', 0.0, 'Learning gain gamma of the feed-forward learned '
           'over the laps of a closed path (fraction of the repeating error removed per lap; '
           '0 = off); local_frame_ccc and cartesian_ct', minimum=LEARNING_GAIN_RANGE[0],
           maximum=LEARNING_GAIN_RANGE[1]),
        _s('controller.learning.cutoff_hz', 20.0, 'Cut-off of the zero-phase Q-filter of the '
           'learning (-6 dB)', 'Hz', minimum=CUTOFF_RANGE_HZ[0], maximum=CUTOFF_RANGE_HZ[1]),
        _s('controller.learning.filter_order', 2, 'Order of the Butterworth Q-filter (run '
           'forwards and backwards)', minimum=FILTER_ORDER_RANGE[0],
           maximum=FILTER_ORDER_RANGE[1]),
    )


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
        out.append(_s(f'controller.{name}.{spec.name}', default, spec.description, spec.unit,
                      minimum=spec.minimum, maximum=spec.maximum, read_only=not spec.live))
    return tuple(out)


def controller_settings() -> tuple[Setting, ...]:
    """
    Return every controller setting: the stack's, then each registered law's gains.

    :return: the settings.
    """
    gains = tuple(setting for name in controller_names() for setting in gain_settings(name))
    return stack_settings() + gains


def gain_values(config: Any, name: str) -> dict[str, Any]:
    """
    Return the gain field values of one law from a run configuration.

    :param config: a :class:`~sr4c_contour.core.experiment.scenario.RunConfig`.
    :param name: a ``controller.type``.
    :return: ``{field: value}`` for :func:`~sr4c_contour.core.control.registry.
        gains_from_values`.
    """
    prefix = f'controller.{name}.'
    return {spec.name: config[prefix + spec.name]
            for spec in controller_class(name).gains_type.specs()}
