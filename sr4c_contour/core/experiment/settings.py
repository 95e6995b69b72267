"""
One configurable value of a run (:class:`Setting`) and the error every refusal raises.

A setting knows its key, type (from its default), unit, range or choices and description; it
validates a value from a file or a ROS parameter and describes itself for ``--list-keys`` and
the ROS parameter descriptors.
"""

from dataclasses import dataclass
import math
from typing import Any

from sr4c_contour.core.errors import ExperimentError


class ScenarioError(ExperimentError):
    """A scenario file or run configuration is invalid; the message names the key."""


@dataclass(frozen=True)
class Setting:
    """One configurable value: type, default, unit, allowed range or choices, description."""

    key: str
    default: Any
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    length: int | None = None  # for lists of floats
    read_only: bool = True     # structural settings cannot change while a run is going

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

    def validate(self, value: Any, where: str = '') -> Any:
        """
        Check one value against the setting and return it normalised.

        :param value: the value from a file or a parameter.
        :param where: context for the error message (file, run name).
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
            return value
        if kind is list:
            if not isinstance(value, (list, tuple)) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ScenarioError(f'{name} must be a list of numbers, got {value!r}')
            if self.length is not None and len(value) != self.length:
                raise ScenarioError(
                    f'{name} must have {self.length} entries, got {len(value)}')
            values = [float(v) for v in value]
            for v in values:
                self._check_range(v, name)
            return values
        if kind is int:
            if not isinstance(value, int) or isinstance(value, bool):
                raise ScenarioError(f'{name} must be an integer, got {value!r}')
            self._check_range(value, name)
            return value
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


def _s(key: str, default: Any, description: str, unit: str = '', **kw: Any) -> Setting:
    return Setting(key, default, description, unit, **kw)
