"""
Declare and validate every parameter of a node in one step, refusing unknown overrides.

A node's parameters are of two kinds, both described by
:class:`~sr4c_contour.core.experiment.scenario.Setting` (type, default, unit, range, choices,
description, read-only):

- *run settings*: the dotted keys of :data:`~sr4c_contour.core.experiment.scenario.RUN_SCHEMA`
  that the node uses. Every node declares them with the same descriptions, units and ranges, so
  a parameter YAML written by ``experiment --emit-ros-params`` configures the whole graph and the
  offline experiment alike; they are validated by the schema (:func:`make_run_config`);
- *node parameters* (:class:`NodeParameter`): the node's own keys (``stale_state_s``, ``mode``,
  ...), listed in :mod:`sr4c_contour.ros.node_support`.

:func:`declare_node_parameters` reads the overrides that reached the node (command line ``-p``,
params-file entries under the node's name and under ``/**``, constructor overrides), validates
each one *before* declaring it (so an integer for a float parameter is accepted as a float, and
a bad value is refused with the key, the value and what is allowed, not with an rclpy
traceback), refuses an override that no node of the graph knows with a "did you mean", and then
declares every parameter with its validated value. Structural settings are read-only; gains can
change at run time and are validated by the same schema (:func:`gain_update_callback`).
"""

from dataclasses import dataclass
import difflib
from types import MappingProxyType
from typing import Any, Callable, Collection, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from sr4c_contour.core.errors import format_value, Sr4cError
from sr4c_contour.core.experiment.run_config import make_run_config, RUN_SCHEMA, RunConfig
from sr4c_contour.core.experiment.settings import ScenarioError, Setting
from sr4c_contour.ros.errors import ParameterError


@dataclass(frozen=True)
class NodeParameter(Setting):
    """
    A node's own parameter: a :class:`Setting` whose list default may also hold strings.

    A list default of strings (``topics``) makes the parameter a string array; any other list
    is a list of numbers, as for the run settings.
    """

    @property
    def is_string_list(self) -> bool:
        """Tell whether the parameter is a list of strings."""
        return self.kind is list and bool(self.default) and all(
            isinstance(v, str) for v in self.default)

    def validate(self, value: Any, where: str = '') -> Any:
        """
        Check one value and return it normalised (int accepted for a float).

        :param value: the value from an override.
        :param where: context for the error message.
        :return: the value with the parameter's type.
        :raises ScenarioError: naming the key, the value and what is allowed.
        """
        if not self.is_string_list:
            return super().validate(value, where)
        name = f'{where}: {self.key!r}' if where else repr(self.key)
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ScenarioError(f'{name} must be a list of strings, got {format_value(value)}')
        return list(value)


@dataclass(frozen=True)
class NodeParameters:
    """
    The validated parameters of one node.

    :param node: the node's own parameters, key -> value.
    :param run: the run settings: every run setting given to the node (also those it does not
        declare), defaults for the others.
    :param unused: overrides that reached the node but belong to other nodes of the graph.
    """

    node: Mapping[str, Any]
    run: RunConfig
    unused: tuple[str, ...] = ()

    def __getitem__(self, key: str) -> Any:
        """
        Return the value of a node parameter.

        :param key: the parameter name.
        :return: its value.
        """
        return self.node[key]


def descriptor(setting: Setting) -> ParameterDescriptor:
    """
    Build the ParameterDescriptor of a setting: type, description with unit, range, read-only.

    :param setting: a run setting or node parameter.
    :return: the descriptor.
    """
    result = ParameterDescriptor(description=setting.describe(), read_only=setting.read_only)
    result.type = _parameter_type(setting)
    low, high = setting.minimum, setting.maximum
    if low is not None and high is not None:
        if setting.kind is float:
            result.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
        elif setting.kind is int:
            result.integer_range = [IntegerRange(
                from_value=int(low), to_value=int(high), step=0)]
    return result


def _parameter_type(setting: Setting) -> int:
    if setting.kind is list:
        if isinstance(setting, NodeParameter) and setting.is_string_list:
            return ParameterType.PARAMETER_STRING_ARRAY
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    return {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
            float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}[
        setting.kind]


def python_value(value: Any) -> Any:
    """
    Return a parameter value as plain Python (arrays as lists).

    :param value: ``Parameter.value`` (rclpy gives arrays as array.array or numpy arrays).
    :return: the value; sequences as lists.
    """
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return list(value)
    return value


def parameter_overrides(node: Node) -> dict[str, Any]:
    """
    Return the parameter overrides that reached a node, as plain Python values.

    rclpy merges, before any parameter is declared, the ``-p`` arguments, the params-file
    entries under the node's name and under ``/**`` (rcl resolves the wildcards), and the
    ``parameter_overrides`` given to the constructor, into ``Node._parameter_overrides``; it
    has no public accessor.

    :param node: the node, before its parameters are declared.
    :return: name -> value.
    """
    return {name: python_value(parameter.value)
            for name, parameter in getattr(node, '_parameter_overrides', {}).items()}


def _unknown_message(name: str, value: Any, known: Collection[str], own: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, sorted(known), n=3)
    hint = f'; did you mean {", ".join(close)}?' if close else ''
    return (f'unknown parameter {name!r} (given {format_value(value)}){hint} (this node takes: '
            f'{", ".join(own)})')


def declare_node_parameters(node: Node, own: Sequence[NodeParameter], run_keys: Iterable[str],
                            *, elsewhere: Mapping[str, str] = MappingProxyType({}),
                            silent: Collection[str] = ()) -> NodeParameters:
    """
    Validate the overrides of a node, then declare its node parameters and run settings.

    Nothing is declared before every override has been checked, so a refusal leaves the node
    without half of its parameters.

    :param node: the node (parameters not yet declared, except rclpy's own such as
        ``use_sim_time``).
    :param own: the node's own parameters.
    :param run_keys: the run-setting keys the node uses (keys of RUN_SCHEMA).
    :param elsewhere: parameters of other nodes of the graph, name -> which nodes use them: an
        override of one of these reached this node through ``/**`` or a shared ``-p``; it is
        accepted and reported in :attr:`NodeParameters.unused`.
    :param silent: further names accepted without being used (e.g. the run settings and
        ``run_name``, which the emitted parameter file gives every node).
    :return: the validated values.
    :raises ParameterError: for an override no node knows (with the closest known names) or an
        invalid value of a node parameter (key, value, what is allowed).
    :raises ScenarioError: for an invalid run setting.
    """
    run_keys = tuple(run_keys)
    own_keys = [p.key for p in own]
    overrides = parameter_overrides(node)
    mine = set(own_keys) | set(run_keys)
    accepted = set(RUN_SCHEMA) | set(elsewhere) | set(silent)
    unused = []
    for name, value in overrides.items():
        if name in mine or node.has_parameter(name):
            continue
        if name not in accepted:
            known = mine | accepted | {n for n, _ in node.get_parameters_by_prefix('').items()}
            raise ParameterError(_unknown_message(name, value, known, own_keys + list(run_keys)))
        if name in elsewhere:
            unused.append(name)

    values: dict[str, Any] = {}
    for parameter in own:
        given = overrides.get(parameter.key, parameter.default)
        try:
            values[parameter.key] = parameter.validate(given)
        except ScenarioError as error:
            raise ParameterError(f'parameter {error}') from None
    run_name = node.get_fully_qualified_name()
    # every run setting given is checked, also those this node does not use
    config = make_run_config(run_name, {k: v for k, v in overrides.items() if k in RUN_SCHEMA},
                             where=f'parameters of {run_name}')

    for parameter in own:
        node.declare_parameter(parameter.key, values[parameter.key], descriptor(parameter),
                               ignore_override=True)
    for key in run_keys:
        node.declare_parameter(key, config.values[key], descriptor(RUN_SCHEMA[key]),
                               ignore_override=True)
    node.add_pre_set_parameters_callback(_integers_as_floats(node))
    return NodeParameters(MappingProxyType(values), config, tuple(unused))


def _integers_as_floats(node: Node) -> Callable[[list[Parameter]], list[Parameter]]:
    """Build a pre-set callback that turns integers given for float parameters into floats."""
    to_float = {ParameterType.PARAMETER_DOUBLE: (Parameter.Type.INTEGER, Parameter.Type.DOUBLE),
                ParameterType.PARAMETER_DOUBLE_ARRAY: (Parameter.Type.INTEGER_ARRAY,
                                                       Parameter.Type.DOUBLE_ARRAY)}

    def callback(parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for parameter in parameters:
            wanted = None
            if node.has_parameter(parameter.name):
                wanted = to_float.get(node.describe_parameter(parameter.name).type)
            if wanted is not None and parameter.type_ == wanted[0]:
                value = parameter.value
                value = [float(v) for v in value] if wanted[1] == Parameter.Type.DOUBLE_ARRAY \
                    else float(value)
                parameter = Parameter(parameter.name, wanted[1], value)
            out.append(parameter)
        return out
    return callback


def gain_update_callback(node: Node, get_config: Callable[[], RunConfig],
                         apply: Callable[[RunConfig], None]):
    """
    Build an on-set-parameters callback that validates run-setting changes with the schema.

    :param node: the node (for logging).
    :param get_config: returns the current configuration.
    :param apply: called with the new configuration when every change is valid; it may refuse
        it by raising :class:`~sr4c_contour.core.errors.Sr4cError`.
    :return: the callback for ``add_on_set_parameters_callback``.
    """
    def callback(parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: python_value(p.value) for p in parameters if p.name in RUN_SCHEMA}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            updated = get_config().with_values(changes)
            apply(updated)
        except Sr4cError as error:
            node.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        node.get_logger().info('parameters changed: ' + ', '.join(
            f'{k}={format_value(v)}' for k, v in changes.items()))
        return SetParametersResult(successful=True)
    return callback
