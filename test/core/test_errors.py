"""Every exception class the core defines derives from its subpackage's error and Sr4cError."""

import importlib
import inspect
import pathlib

import pytest

from sr4c_contour.core import errors

CORE = pathlib.Path(errors.__file__).resolve().parent
SUBPACKAGE_ERRORS = {'geometry': errors.GeometryError, 'robot': errors.RobotError,
                     'control': errors.ControlError, 'sim': errors.SimError,
                     'experiment': errors.ExperimentError}


def _core_exception_classes():
    for path in sorted(CORE.rglob('*.py')):
        parts = path.relative_to(CORE).with_suffix('').parts
        if parts[-1] == '__init__' or len(parts) < 2:
            continue
        module = importlib.import_module('.'.join(('sr4c_contour', 'core', *parts)))
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, Exception) and cls.__module__ == module.__name__:
                yield parts[0], name, cls


EXCEPTIONS = list(_core_exception_classes())


def test_the_core_defines_exception_classes():
    """The scan finds the known errors (a scan that finds nothing would pass vacuously)."""
    names = {name for _, name, _ in EXCEPTIONS}
    assert {'NurbsDefinitionError', 'GainError', 'PlantError', 'ScenarioError'} <= names


@pytest.mark.parametrize(('subpackage', 'name', 'cls'), EXCEPTIONS,
                         ids=[name for _, name, _ in EXCEPTIONS])
def test_every_core_error_derives_from_its_subpackage_root(subpackage, name, cls):
    """A node catching Sr4cError catches every refusal, and ValueError callers keep working."""
    assert issubclass(cls, SUBPACKAGE_ERRORS[subpackage]), name
    assert issubclass(cls, errors.Sr4cError) and issubclass(cls, ValueError), name
