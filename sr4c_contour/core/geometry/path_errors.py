"""Errors of the paper's paths and the argument checks that raise them."""

from typing import Any

from sr4c_contour.core.errors import GeometryError

#: Highest derivative order a path evaluates.
MAX_ORDER = 3


class PathError(GeometryError):
    """Bad input to a path: parameters, via points, evaluation order."""


class PathSpecError(PathError):
    """A path specification (lemniscate parameters, path name, options) is invalid."""


def check_order(max_order: int) -> None:
    """Raise PathError unless max_order is an integer in 0..MAX_ORDER."""
    if isinstance(max_order, bool) or not isinstance(max_order, int) or not (
            0 <= max_order <= MAX_ORDER):
        raise PathError(f'max_order must be an integer in 0..{MAX_ORDER}, got {max_order!r}')


def check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    """Raise PathSpecError unless value is one of allowed (named name in the message)."""
    if value not in allowed:
        raise PathSpecError(f'{name} must be one of {", ".join(allowed)}; got {value!r}')
