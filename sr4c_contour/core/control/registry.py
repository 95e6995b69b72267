"""
The registry of control laws: ``controller.type`` -> class, open to user laws.

A law is a class with a ``name`` (its ``controller.type``), a ``gains_type`` (a
:class:`~sr4c_contour.core.control.gains.Gains` dataclass whose fields become the scenario keys
``controller.<name>.<field>``), an ``options`` tuple (constructor keywords that are not
gains), a constructor ``cls(model, gains, **options)`` and the
:class:`~sr4c_contour.core.control.references.Controller` methods ``reset``, ``compute`` and a
``gains`` property that can be assigned while running. :func:`register_controller` adds one;
the scenario schema, the ROS parameters and ``run_closed_loop`` pick it up from here.

The built-in laws:

- ``local_frame_ccc``: the paper's modified cross-coupled control in the local task frame
  (Section 3, Eqs. 24-33), with optional integral action on contour and tangential errors;
- ``cartesian_ct``: the same task-space inverse dynamics with isotropic world-frame gains;
- ``classic_ccc``: Koren's cross-coupled control, a contour-error loop (Eq. 7 vector) on top
  of per-axis Cartesian PD loops;
- ``joint_pd``: independent joint PD with gravity compensation tracking the IK of the setpoint.
"""

from typing import Any, Mapping

from sr4c_contour.core.control.gains import Gains
from sr4c_contour.core.control.laws.cartesian_ct import CartesianComputedTorqueController
from sr4c_contour.core.control.laws.classic_ccc import ClassicCrossCoupledController
from sr4c_contour.core.control.laws.joint_pd import JointPdGravityController
from sr4c_contour.core.control.laws.local_frame_ccc import LocalFrameCrossCoupledController
from sr4c_contour.core.control.references import Controller
from sr4c_contour.core.control.validation import ControllerNameError, GainError
from sr4c_contour.core.robot.model import RobotModel

_REGISTRY: dict[str, type] = {}
_VERSION = [0]
#: Names a law cannot take: the namespaces of the controller stack's own keys
#: (``controller.observer.*``, ``controller.friction_model.*``, ``controller.learning.*``).
RESERVED_NAMES = ('observer', 'friction_model', 'learning')


def register_controller(cls: type, *, replace: bool = False) -> type:
    """
    Register a control law under ``cls.name`` (usable as a class decorator).

    :param cls: the law's class (see the module docstring for what it must provide).
    :param replace: allow replacing a registered law of the same name.
    :return: ``cls``.
    :raises ControllerNameError: for a missing, taken or reserved name, or a name that is not
        a plain identifier (it becomes a parameter namespace).
    :raises GainError: when ``gains_type`` is not a :class:`Gains` dataclass.
    """
    name = getattr(cls, 'name', None)
    if not isinstance(name, str) or not name.isidentifier() or not name.islower():
        raise ControllerNameError(f'a controller needs a lower-case identifier as name, got '
                                  f'{name!r} on {getattr(cls, "__name__", cls)!r}')
    if name in RESERVED_NAMES:
        raise ControllerNameError(f'{name!r} names the controller keys {name}.*, not a law; '
                                  f'reserved: {", ".join(RESERVED_NAMES)}')
    if name in _REGISTRY and not replace and _REGISTRY[name] is not cls:
        raise ControllerNameError(f'controller {name!r} is registered already '
                                  f'({_REGISTRY[name].__name__}); pass replace=True')
    gains_type = getattr(cls, 'gains_type', None)
    if not (isinstance(gains_type, type) and issubclass(gains_type, Gains)):
        raise GainError(f'{cls.__name__}.gains_type must be a Gains dataclass, got '
                        f'{gains_type!r}')
    for method in ('reset', 'compute'):
        if not callable(getattr(cls, method, None)):
            raise ControllerNameError(f'{cls.__name__} has no {method}() method')
    _REGISTRY[name] = cls
    _VERSION[0] += 1
    return cls


def unregister_controller(name: str) -> None:
    """
    Remove a registered law (for tests and plug-ins that clean up).

    :param name: its ``controller.type``.
    :raises ControllerNameError: when it is not registered.
    """
    if name not in _REGISTRY:
        raise ControllerNameError(f'controller {name!r} is not registered')
    del _REGISTRY[name]
    _VERSION[0] += 1


def registry_version() -> int:
    """
    Return a counter that changes whenever the registry does (the schema caches on it).

    :return: the counter.
    """
    return _VERSION[0]


def controller_names() -> tuple[str, ...]:
    """
    Return the registered ``controller.type`` values, in registration order.

    :return: the names.
    """
    return tuple(_REGISTRY)


def controller_class(name: str) -> type:
    """
    Return the class registered under a name.

    :param name: a ``controller.type``.
    :return: the class.
    :raises ControllerNameError: for an unknown name (the message lists the allowed ones).
    """
    if name not in _REGISTRY:
        raise ControllerNameError(f'unknown controller {name!r}; allowed: '
                                  f'{", ".join(_REGISTRY)}')
    return _REGISTRY[name]


def gains_from_values(name: str, values: Mapping[str, Any]) -> Gains:
    """
    Build the gains of a law from field values (missing fields take their defaults).

    :param name: a ``controller.type``.
    :param values: gain values by field name.
    :return: the validated gains dataclass.
    :raises GainError: for an unknown field or a value out of range.
    """
    gains_type = controller_class(name).gains_type
    allowed = [spec.name for spec in gains_type.specs()]
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise GainError(f'unknown gain(s) {unknown} for controller {name!r}; allowed: '
                        f'{", ".join(allowed)}')
    return gains_type(**values)


def build_controller(name: str, model: RobotModel, **keywords: Any) -> Controller:
    """
    Build a registered law by name.

    Keyword arguments are the fields of the law's gains dataclass plus its ``options``
    (e.g. ``frame_rate_terms`` and ``frame_tracker_factory`` for ``local_frame_ccc``,
    ``gain_configuration_rad`` for ``joint_pd``).

    :param name: one of :func:`controller_names`.
    :param model: the controller's own robot model.
    :param keywords: gains and options by name.
    :return: the controller (not yet reset).
    :raises ControllerNameError: for an unknown name.
    :raises GainError: for an unknown keyword or a gain out of range.
    """
    cls = controller_class(name)
    options = {key: keywords.pop(key) for key in cls.options if key in keywords}
    gain_names = tuple(spec.name for spec in cls.gains_type.specs())
    unknown = sorted(set(keywords) - set(gain_names))
    if unknown:
        raise GainError(f'unknown keyword(s) {unknown} for controller {name!r}; allowed: '
                        f'{", ".join(gain_names + tuple(cls.options))}')
    return cls(model, cls.gains_type(**keywords), **options)


for _law in (LocalFrameCrossCoupledController, CartesianComputedTorqueController,
             ClassicCrossCoupledController, JointPdGravityController):
    register_controller(_law)
