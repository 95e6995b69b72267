"""
One configurable value of a run (:class:`Setting`), its declaration in a section, the error.

A setting knows its key, type (from its default), unit, range or choices and description; it
validates a value from a file or a ROS parameter and describes itself for ``--list-keys`` and
the ROS parameter descriptors. A section of the run configuration declares each of its fields
with :func:`setting` (default, description, unit, range; the choices of an enum field come from
its enum), and :class:`~sr4c_contour.core.experiment.config_section.Section` turns the
declarations into settings keyed ``<section>.<field>``: one declaration per key.
"""

from dataclasses import dataclass, field
import enum
import math
from typing import Any

from sr4c_contour.core.errors import ExperimentError


class ScenarioError(ExperimentError):
    """A scenario file or run configuration is invalid; the message names the key."""


@dataclass(frozen=True)
class Setting:
    """
    One configurable value: type, default, unit, allowed range or choices, description.

    ``per_joint`` marks a list with one entry per joint of the arm: its length is checked
    against the arm's joint count by the run configuration, in one place
    (:class:`~sr4c_contour.core.experiment.run_config.RunConfig`), never written into the
    setting. ``names_file`` marks a file name, relative to a scenario file's directory when
    given in one.
    """

    key: str
    default: Any
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    per_joint: bool = False
    read_only: bool = True     # structural settings cannot change while a run is going
    names_file: bool = False

    @property
    def kind(self) -> type:
        """Return the Python type of the value (bool, int, float, str or list)."""
        return type(self.default)

    def describe(self) -> str:
        """
        Return the description with unit and allowed values, for docs and ROS descriptors.

        :return: a one-line description.
        """
        parts = [self.description]
        if self.unit:
            parts.append(f'[{self.unit}]')
        if self.choices:
            parts.append('one of: ' + ', '.join(self.choices))
        if self.minimum is not None or self.maximum is not None:
            parts.append(f'range [{self.minimum}, {self.maximum}]')
        return ' '.join(parts)

    def validate(self, value: Any, where: str = '', joints: int | None = None) -> Any:
        """
        Check one value against the setting and return it normalised.

        :param value: the value from a file or a parameter.
        :param where: context for the error message (file, run name).
        :param joints: the arm's joint count, which a per-joint list must match (None: not
            checked here).
        :return: the value with the setting's type (int given for a float is accepted).
        :raises ScenarioError: naming the key, the value and what is allowed.
        """
        prefix = f'{where}: ' if where else ''
        name = f'{prefix}{self.key!r}'
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise ScenarioError(f'{name} must be true or false, got {value!r}')
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ScenarioError(f'{name} must be a string, got {value!r}')
            if self.choices and value not in self.choices:
                raise ScenarioError(
                    f'{name} is {value!r}; allowed values: {", ".join(self.choices)}')
            return str(value)
        if kind is list:
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ScenarioError(f'{name} must be a list of numbers, got {value!r}')
            if self.per_joint and joints is not None:
                check_joint_count(name, value, joints)
            values = [float(v) for v in value]
            for v in values:
                self._check_range(v, name)
            return values
        if kind is int:
            if not isinstance(value, int) or isinstance(value, bool):
                raise ScenarioError(f'{name} must be an integer, got {value!r}')
            self._check_range(value, name)
            return int(value)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ScenarioError(f'{name} must be a number{self._unit_hint()}, got {value!r}')
        value = float(value)
        self._check_range(value, name)
        return value

    def _unit_hint(self) -> str:
        return f' in {self.unit}' if self.unit else ''

    def _check_range(self, value: float, name: str) -> None:
        if not math.isfinite(value):
            raise ScenarioError(f'{name} must be finite, got {value!r}')
        low = -math.inf if self.minimum is None else self.minimum
        high = math.inf if self.maximum is None else self.maximum
        if not low <= value <= high:
            raise ScenarioError(
                f'{name} = {value!r}{self._unit_hint()} is out of range '
                f'[{self.minimum}, {self.maximum}]')


def check_joint_count(name: str, value: Any, joints: int) -> None:
    """
    Refuse a per-joint list whose length is not the arm's joint count.

    :param name: the key as the message shows it (quoted, with its context).
    :param value: the list.
    :param joints: the arm's joint count.
    :raises ScenarioError: naming the key, the count expected and the count given.
    """
    if len(value) != joints:
        raise ScenarioError(f'{name} must have {joints} entries, got {len(value)}')


@dataclass(frozen=True)
class Declaration:
    """
    What :func:`setting` declares of one field: its setting without the key.

    :param description: one line for ``--list-keys`` and the ROS descriptor.
    :param unit: unit ('' for none).
    :param minimum: smallest allowed value (None: no bound).
    :param maximum: largest allowed value (None: no bound).
    :param per_joint: one entry per joint of the arm.
    :param live: may change while a run goes on (a ROS parameter that is not read-only).
    :param names_file: the value is a file name.
    """

    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    per_joint: bool = False
    live: bool = False
    names_file: bool = False


DECLARATION = 'sr4c_setting'
"""The key of a field's :class:`Declaration` in its dataclass field metadata."""


def setting(default: Any, description: str, unit: str = '', *, minimum: float | None = None,
            maximum: float | None = None, per_joint: bool = False, live: bool = False,
            names_file: bool = False) -> Any:
    """
    Declare one field of a configuration section: its default and what its key says.

    The type of the key follows the default: a bool, int, float or str, an enum member (the
    key is a string with the enum's values as choices; the field holds the member) or a tuple
    of floats (the key is a list; the field holds a tuple).

    :param default: default value.
    :param description: one line for ``--list-keys`` and the ROS descriptor.
    :param unit: unit ('' for none).
    :param minimum: smallest allowed value (of every entry of a list).
    :param maximum: largest allowed value.
    :param per_joint: a tuple with one entry per joint of the arm.
    :param live: may change while a run goes on.
    :param names_file: the value is a file name.
    :return: the dataclass field.
    """
    return field(default=default, metadata={DECLARATION: Declaration(
        description, unit, minimum, maximum, per_joint, live, names_file)})


def flat_value(value: Any) -> Any:
    """
    Return a field value in the form its key holds: enum members as strings, tuples as lists.

    :param value: a typed field value.
    :return: a plain value (YAML- and ROS-parameter-safe).
    """
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple):
        return list(value)
    return value
