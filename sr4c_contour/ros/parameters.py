"""
Declare the run settings of :mod:`sr4c_contour.core.experiment.scenario` as ROS parameters.

Every node declares the same dotted keys with the same descriptions, units and ranges, so a
parameter YAML written by ``experiment --emit-ros-params`` configures the whole graph and the
offline experiment alike. Structural settings are read-only; gains can change at run time and
are validated by the same schema (an out-of-range value is refused with the reason and the old
value stays).
"""

from typing import Any, Callable, Iterable

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from sr4c_contour.core.experiment.scenario import (make_run_config, RUN_SCHEMA, RunConfig,
                                                   ScenarioError)


def _descriptor(setting) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=setting.describe(),
                                     read_only=setting.read_only)
    if setting.kind is float and setting.minimum is not None and setting.maximum is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(setting.minimum), to_value=float(setting.maximum), step=0.0)]
    elif setting.kind is int and setting.minimum is not None and setting.maximum is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=int(setting.minimum), to_value=int(setting.maximum), step=0)]
    return descriptor


def declare_run_parameters(node: Node, keys: Iterable[str] | None = None) -> RunConfig:
    """
    Declare run settings as parameters of ``node`` and return the validated configuration.

    :param node: the node.
    :param keys: the dotted keys this node uses (default: all).
    :return: the run configuration built from the parameters (defaults for undeclared keys).
    :raises ScenarioError: when a given value is invalid (wrong type, range, unknown choice).
    """
    values: dict[str, Any] = {}
    for key in (RUN_SCHEMA if keys is None else keys):
        setting = RUN_SCHEMA[key]
        default = list(setting.default) if setting.kind is list else setting.default
        try:
            parameter = node.declare_parameter(key, default, _descriptor(setting))
        except Exception as error:  # rclpy raises several types for bad overrides
            raise ScenarioError(f'parameter {key!r}: {error}') from error
        values[key] = _python_value(parameter.value)
    run_name = node.get_fully_qualified_name()
    return make_run_config(run_name, values, where=f'node {run_name}')


def _python_value(value: Any) -> Any:
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return list(value)
    return value


def gain_update_callback(node: Node, get_config: Callable[[], RunConfig],
                         apply: Callable[[RunConfig], None]):
    """
    Build an on-set-parameters callback that validates run-setting changes with the schema.

    :param node: the node (for logging).
    :param get_config: returns the current configuration.
    :param apply: called with the new configuration when every change is valid.
    :return: the callback for ``add_on_set_parameters_callback``.
    """
    def callback(parameters: list[Parameter]) -> SetParametersResult:
        changes = {p.name: _python_value(p.value) for p in parameters if p.name in RUN_SCHEMA}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            updated = make_run_config(get_config().name, {**get_config().values, **changes})
        except ScenarioError as error:
            node.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        apply(updated)
        node.get_logger().info('parameters changed: ' + ', '.join(
            f'{k}={v}' for k, v in changes.items()))
        return SetParametersResult(successful=True)
    return callback
