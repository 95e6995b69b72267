"""
A section of the run configuration: a frozen dataclass whose fields are settings.

A section class names its key prefix (``prefix = 'time_law'``) and declares each field with
:func:`~sr4c_contour.core.experiment.settings.setting`; a field may also be a section of its
own (``controller.observer``), declared with ``field(default_factory=ObserverSection)``. From
the declarations the class lists its settings (:meth:`Section.settings`, the keys
``<prefix>.<field>`` in field order), validates and normalises every field when an instance is
made (an enum field takes its member or its value, a tuple field any sequence of numbers), and
turns an instance into the flat mapping of its keys and back (:meth:`Section.flat`,
:meth:`Section.from_flat`). Adding a key is adding one declared field.
"""

from dataclasses import dataclass, fields, replace
import enum
from typing import Any, Callable, ClassVar, Iterator, Mapping, TypeVar

from sr4c_contour.core.experiment.settings import (
    DECLARATION, Declaration, flat_value, ScenarioError, Setting)

S = TypeVar('S', bound='Section')


@dataclass(frozen=True)
class FieldSetting:
    """
    One declared field of a section: its name, its setting and how a value becomes typed.

    :param name: the field name.
    :param setting: the setting of its key.
    :param typed: turns a validated (flat) value into the field's value.
    """

    name: str
    setting: Setting
    typed: Callable[[Any], Any]


def _typed(default: Any) -> Callable[[Any], Any]:
    if isinstance(default, enum.Enum):
        return type(default)
    if isinstance(default, tuple):
        return tuple
    return lambda value: value


def field_setting(prefix: str, item: Any) -> FieldSetting:
    """
    Build the setting of one declared dataclass field.

    :param prefix: the section's key prefix.
    :param item: the dataclass field (its metadata holds the :class:`Declaration`).
    :return: the field's setting.
    """
    declared: Declaration = item.metadata[DECLARATION]
    default = item.default
    choices = tuple(member.value for member in type(default)) if isinstance(
        default, enum.Enum) else ()
    return FieldSetting(item.name, Setting(
        f'{prefix}.{item.name}', flat_value(default), declared.description, declared.unit,
        declared.minimum, declared.maximum, choices, declared.per_joint,
        read_only=not declared.live, names_file=declared.names_file), _typed(default))


class Section:
    """
    Base of the sections of a run configuration (see the module docstring).

    Subclasses are frozen dataclasses with a ``prefix`` class variable.
    """

    prefix: ClassVar[str] = ''

    @classmethod
    def declared(cls) -> tuple[FieldSetting, ...]:
        """
        Return the declared fields of this section (not those of its subsections).

        :return: one :class:`FieldSetting` per field declared with ``setting()``.
        """
        cached = cls.__dict__.get('_declared_cache')
        if cached is None:
            cached = tuple(field_setting(cls.prefix, item) for item in fields(cls)
                           if DECLARATION in item.metadata)
            setattr(cls, '_declared_cache', cached)
        return cached

    @classmethod
    def subsections(cls) -> tuple[tuple[str, type], ...]:
        """
        Return the fields that are sections of their own, with their classes.

        :return: (field name, section class) in field order.
        """
        return tuple((item.name, item.default_factory) for item in fields(cls)
                     if isinstance(item.default_factory, type)
                     and issubclass(item.default_factory, Section))

    @classmethod
    def settings(cls) -> tuple[Setting, ...]:
        """
        Return every setting of the section, subsections included, in field order.

        :return: the settings.
        """
        own = {f.name: f.setting for f in cls.declared()}
        nested = dict(cls.subsections())
        out: list[Setting] = []
        for item in fields(cls):
            if item.name in own:
                out.append(own[item.name])
            elif item.name in nested:
                out.extend(nested[item.name].settings())
        return tuple(out)

    def __post_init__(self) -> None:
        """
        Validate and normalise every declared field; check the type of every subsection.

        :raises ScenarioError: naming the key, the value and what is allowed.
        """
        for declared in self.declared():
            value = declared.setting.validate(flat_value(getattr(self, declared.name)))
            object.__setattr__(self, declared.name, declared.typed(value))
        for name, cls in self.subsections():
            if not isinstance(getattr(self, name), cls):
                raise ScenarioError(f'{self.prefix}.{name} must be a {cls.__name__}, got '
                                    f'{type(getattr(self, name)).__name__}')

    def flat(self) -> dict[str, Any]:
        """
        Return the section as its keys and plain values, in the order of :meth:`settings`.

        :return: dotted key -> value (enum members as strings, tuples as lists).
        """
        own = {f.name: f for f in self.declared()}
        out: dict[str, Any] = {}
        for item in fields(self):
            if item.name in own:
                out[own[item.name].setting.key] = flat_value(getattr(self, item.name))
            elif isinstance(getattr(self, item.name), Section):
                out.update(getattr(self, item.name).flat())
        return out

    def items(self) -> Iterator[tuple[Setting, Any]]:
        """
        Yield every setting of the section (subsections included) with its typed value.

        :return: (setting, value) pairs in the order of :meth:`settings`.
        """
        own = {f.name: f for f in self.declared()}
        for item in fields(self):
            if item.name in own:
                yield own[item.name].setting, getattr(self, item.name)
            elif isinstance(getattr(self, item.name), Section):
                yield from getattr(self, item.name).items()

    @classmethod
    def from_flat(cls: type[S], values: Mapping[str, Any]) -> S:
        """
        Build the section from dotted keys; keys it does not have take their defaults.

        :param values: dotted key -> value (other sections' keys are ignored).
        :return: the validated section.
        :raises ScenarioError: for an invalid value.
        """
        return cls(**cls._arguments(values))

    @classmethod
    def _arguments(cls, values: Mapping[str, Any]) -> dict[str, Any]:
        arguments: dict[str, Any] = {}
        for declared in cls.declared():
            if declared.setting.key in values:
                arguments[declared.name] = values[declared.setting.key]
        for name, section in cls.subsections():
            arguments[name] = section.from_flat(values)
        return arguments

    def replaced(self: S, values: Mapping[str, Any]) -> S:
        """
        Return a copy with some keys changed (validated again); the others are kept.

        :param values: dotted key -> new value (keys of other sections are ignored).
        :return: the new section, or this one when no key of it changed.
        :raises ScenarioError: for an invalid value.
        """
        changes: dict[str, Any] = {}
        for declared in self.declared():
            if declared.setting.key in values:
                changes[declared.name] = values[declared.setting.key]
        for name, _ in self.subsections():
            current = getattr(self, name)
            updated = current.replaced(values)
            if updated is not current:
                changes[name] = updated
        return replace(self, **changes) if changes else self
