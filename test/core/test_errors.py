"""
Every exception class of the package derives from Sr4cError and from its layer's root.

The core's from its subpackage's root in ``core/errors.py``; the ROS layer's and the nodes'
from ``RosError`` and the analysis' from ``AnalysisError``, each defined in its layer's
``errors.py`` (the rosbags habit).
"""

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


PACKAGE = CORE.parent
LAYER_ERRORS = {'ros': 'sr4c_contour.ros.errors.RosError',
                'nodes': 'sr4c_contour.ros.errors.RosError',
                'analysis': 'sr4c_contour.analysis.errors.AnalysisError'}


def _package_exception_classes():
    """Every exception class defined anywhere in the package, with its top-level subpackage."""
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(PACKAGE).with_suffix('').parts
        if parts[-1] == '__init__' or len(parts) < 2:
            continue
        module = importlib.import_module('.'.join(('sr4c_contour', *parts)))
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, BaseException) and cls.__module__ == module.__name__:
                yield parts[0], f'{module.__name__}.{name}', cls


PACKAGE_EXCEPTIONS = list(_package_exception_classes())


def test_the_scan_of_the_package_finds_every_layer():
    """Errors of the core, the ROS layer and the analysis are found (none vacuously)."""
    layers = {layer for layer, _, _ in PACKAGE_EXCEPTIONS}
    assert {'core', 'ros', 'analysis'} <= layers
    names = {name.rsplit('.', 1)[1] for _, name, _ in PACKAGE_EXCEPTIONS}
    assert {'BagError', 'BagWriterError', 'ParameterError', 'JointFrictionError'} <= names


@pytest.mark.parametrize(('layer', 'name', 'cls'), PACKAGE_EXCEPTIONS,
                         ids=[name for _, name, _ in PACKAGE_EXCEPTIONS])
def test_every_error_of_the_package_derives_from_sr4c_error(layer, name, cls):
    """A caller catching Sr4cError catches every refusal of the package, in every layer."""
    assert issubclass(cls, errors.Sr4cError) and issubclass(cls, ValueError), name
    if layer in LAYER_ERRORS:
        module, root = LAYER_ERRORS[layer].rsplit('.', 1)
        assert issubclass(cls, getattr(importlib.import_module(module), root)), name
        assert cls.__module__ == module, f'{name} is not defined in its errors module {module}'
