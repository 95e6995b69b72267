"""
Every node validates all of its parameters at start-up and refuses unknown overrides.

In-process: the real node classes are constructed on a private context with parameter
overrides (what ``-p`` gives) or with a params file passed as context arguments (what
``--params-file`` gives, with keys under the node's name and under ``/**``). The expected
messages are written from the schema and the parameter tables, not read from the code's
output.
"""

import pathlib

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from sr4c_contour.core.errors import format_value, Sr4cError
from sr4c_contour.core.experiment.run_path import PathDefinitionError
from sr4c_contour.core.experiment.scenario import RUN_SCHEMA, ScenarioError
from sr4c_contour.nodes.controller import CONTROLLER_KEYS, ControllerNode
from sr4c_contour.nodes.error_logger import ErrorLogger
from sr4c_contour.nodes.robot_sim import RobotSim
from sr4c_contour.nodes.trace_markers import TraceMarkers
from sr4c_contour.nodes.trajectory import TrajectoryNode
from sr4c_contour.ros.node_support import NODE_PARAMETERS
from sr4c_contour.ros.parameters import ParameterError
import yaml

# A short run keeps construction of trajectory and robot_sim (which build the whole run) fast.
SHORT_RUN = {'time_law.duration_s': 0.05, 'time_law.settle_s': 0.01}
NODES = {'controller': ControllerNode, 'trajectory': TrajectoryNode, 'robot_sim': RobotSim,
         'error_logger': ErrorLogger, 'trace_markers': TraceMarkers}


def construct(cls, context, tmp_path, **overrides):
    """Create a node with overrides (a fresh bag_path for the logger) and destroy it."""
    values = dict(overrides)
    if cls is ErrorLogger:
        values.setdefault('bag_path', str(tmp_path / 'bag'))
    elif cls in (TrajectoryNode, RobotSim):
        values = {**SHORT_RUN, **values}
    node = cls(context=context, parameter_overrides=[
        Parameter(key, value=value) for key, value in values.items()])
    return node


@pytest.fixture
def built(ros_context, tmp_path):
    """Provide ``build(cls, **overrides)``; every node built is destroyed afterwards."""
    nodes = []

    def build(cls, **overrides):
        node = construct(cls, ros_context, tmp_path, **overrides)
        nodes.append(node)
        return node

    yield build
    for node in nodes:
        node.destroy_node()


# ------------------------------------------------------------------------- bad values (bug 2)


@pytest.mark.parametrize('cls, overrides, error, pattern', [
    (ControllerNode, {'stale_state_s': -1.0}, ParameterError,
     r"'stale_state_s' = -1\.0 in s is out of range \[1e-06, 3600\.0\]"),
    (ControllerNode, {'min_error_subscribers': 'abc'}, ParameterError,
     r"'min_error_subscribers' must be an integer, got 'abc'"),
    (ControllerNode, {'diagnostics_period_s': 'fast'}, ParameterError,
     r"'diagnostics_period_s' must be a number in s, got 'fast'"),
    (TrajectoryNode, {'path_samples': 1}, ParameterError,
     r"'path_samples' = 1 in count is out of range \[2, 100000\]"),
    (TrajectoryNode, {'path.type': 'file', 'path.file': '/nonexistent.yaml'},
     PathDefinitionError, r"'path\.file' = '/nonexistent\.yaml' .*No such file"),
    (TrajectoryNode, {'run_name': 7}, ParameterError, r"'run_name' must be a string, got 7"),
    (RobotSim, {'mode': 'fast'}, ParameterError,
     r"'mode' is 'fast'; allowed values: lockstep, realtime"),
    (RobotSim, {'exit_when_done': 1}, ParameterError,
     r"'exit_when_done' must be true or false, got 1"),
    (ErrorLogger, {'topics': [1.0, 2.0]}, ParameterError,
     r"'topics' must be a list of strings, got \[1\.0, 2\.0\]"),
    (ControllerNode, {'controller.local_frame_ccc.damping_ratio': 0.1}, ScenarioError,
     r"'controller\.local_frame_ccc\.damping_ratio' = 0\.1 is out of range \[0\.3, 2\.0\]"),
    # the friction-model file is read at start-up, not when the path arrives
    (ControllerNode, {'controller.friction_model.file': '/nonexistent.yaml'}, ScenarioError,
     r"'controller\.friction_model\.file' = '/nonexistent\.yaml': cannot read .*No such file"),
])
def test_bad_value_is_refused_with_key_value_and_rule(built, cls, overrides, error, pattern):
    """Each refusal is a Sr4cError (exit 2 in main) naming the key, the value and the rule."""
    with pytest.raises(error, match=pattern) as info:
        built(cls, **overrides)
    assert isinstance(info.value, Sr4cError)


def test_a_bad_run_setting_the_node_does_not_use_is_refused_too(built):
    """The controller does not use plant.*, but a shared file's bad plant value is an error."""
    assert 'plant.preset' not in CONTROLLER_KEYS
    with pytest.raises(ScenarioError, match=r"'plant\.preset' is 'bogus'; allowed values"):
        built(ControllerNode, **{'plant.preset': 'bogus'})
    node = built(ControllerNode, **{'plant.preset': 'realistic'})
    assert node.config['plant.preset'] == 'realistic'
    assert not node.has_parameter('plant.preset')


# ------------------------------------------------------------------------- unknown keys (bug 3)


@pytest.mark.parametrize('cls, key, suggestion', [
    (ControllerNode, 'controller.local_frame_ccc.contour_bandwith_hz',
     'controller.local_frame_ccc.contour_bandwidth_hz'),
    (ControllerNode, 'stale_state', 'stale_state_s'),
    (TrajectoryNode, 'path_sample', 'path_samples'),
    (TrajectoryNode, 'time_law.duration', 'time_law.duration_s'),
    (RobotSim, 'command_timeout', 'command_timeout_s'),
    (ErrorLogger, 'bag_pth', 'bag_path'),
    (TraceMarkers, 'trace_period', 'trace_period_s'),
])
def test_misspelt_override_is_refused_with_did_you_mean(built, cls, key, suggestion):
    """An override no node of the graph knows names itself and the closest known key."""
    with pytest.raises(ParameterError, match=rf"unknown parameter '{key}' .*did you mean "
                       rf'[^?]*{suggestion}'):
        built(cls, **{key: 20.0})


def test_parameter_of_another_node_is_accepted(built):
    """A robot_sim parameter reaching the controller (a shared -p or /**) is not an error."""
    node = built(ControllerNode, mode='realtime', run_name='r1')
    assert not node.has_parameter('mode')
    assert not node.has_parameter('run_name')


# ------------------------------------------------------------------------- integers for floats


def test_integer_for_a_float_is_accepted_as_float(built):
    """``:=25`` for a float parameter or gain starts the node with 25.0, typed double."""
    gain = 'controller.local_frame_ccc.contour_bandwidth_hz'
    node = built(ControllerNode, stale_state_s=1, **{gain: 25, 'tool.ik_seed_rad':
                                                     [0, 0, 0, 0, 1, 0]})
    for key, expected in ((gain, 25.0), ('stale_state_s', 1.0)):
        parameter = node.get_parameter(key)
        assert parameter.type_ == Parameter.Type.DOUBLE
        assert parameter.value == expected and isinstance(parameter.value, float)
    assert node.config[gain] == 25.0 and isinstance(node.config[gain], float)
    seed = node.get_parameter('tool.ik_seed_rad')
    assert seed.type_ == Parameter.Type.DOUBLE_ARRAY
    assert list(seed.value) == [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]

    result, = node.set_parameters([Parameter(gain, value=30)])  # live change, integer
    assert result.successful, result.reason
    assert node.get_parameter(gain).value == 30.0
    assert node.config[gain] == 30.0


# ------------------------------------------------------------------------- descriptors


@pytest.mark.parametrize('name', sorted(NODES))
def test_every_own_parameter_is_declared_with_its_descriptor(built, name, tmp_path):
    """Type, description with the unit, range, read-only: from the one table."""
    given = {'bag_path': str(tmp_path / 'bag')} if name == 'error_logger' else {}
    node = built(NODES[name], **given)
    for parameter in NODE_PARAMETERS[name]:
        descriptor = node.describe_parameter(parameter.key)
        assert descriptor.description == parameter.describe()
        assert descriptor.read_only == parameter.read_only
        if parameter.unit:
            assert f'[{parameter.unit}]' in descriptor.description
        value = node.get_parameter(parameter.key).value
        value = list(value) if parameter.kind is list else value
        assert value == given.get(parameter.key, parameter.default)
        if parameter.kind is float and parameter.minimum is not None:
            assert descriptor.type == ParameterType.PARAMETER_DOUBLE
            (span,) = descriptor.floating_point_range
            assert (span.from_value, span.to_value) == (parameter.minimum, parameter.maximum)


def test_run_settings_declared_with_the_schema_descriptors(built):
    """The controller's run settings carry the schema's description, range and read-only."""
    node = built(ControllerNode)
    for key in CONTROLLER_KEYS:
        setting = RUN_SCHEMA[key]
        descriptor = node.describe_parameter(key)
        assert descriptor.description == setting.describe()
        assert descriptor.read_only == setting.read_only


# ------------------------------------------------------------------------- params files


def params_context(tmp_path: pathlib.Path, content: dict, *more: str) -> Context:
    """Initialise a private context with ``--ros-args --params-file FILE *more``."""
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(content))
    context = Context()
    rclpy.init(context=context, args=['node', '--ros-args', '--params-file', str(path), *more])
    return context


@pytest.mark.parametrize('section', ['/**', 'controller'])
def test_params_file_typo_is_refused_under_wildcard_and_node_name(tmp_path, section):
    """A misspelt key of a params file, under ``/**`` or under the node's name, is refused."""
    context = params_context(tmp_path, {section: {'ros__parameters': {
        'controller.local_frame_ccc.contour_bandwith_hz': 20.0}}})
    try:
        with pytest.raises(ParameterError,
                           match='did you mean controller.local_frame_ccc.contour_bandwidth_hz'):
            ControllerNode(context=context)
    finally:
        context.try_shutdown()


def test_params_file_values_reach_the_node_integers_as_floats(tmp_path):
    """The node-specific section and /** both apply; an integer in the file is a float."""
    context = params_context(tmp_path, {
        '/**': {'ros__parameters': {'controller.local_frame_ccc.contour_bandwidth_hz': 30,
                                    'run_name': 'r'}},
        'controller': {'ros__parameters': {'stale_state_s': 2}},
        'robot_sim': {'ros__parameters': {'mode': 'realtime'}}})
    try:
        node = ControllerNode(context=context)
        try:
            gain = node.get_parameter('controller.local_frame_ccc.contour_bandwidth_hz')
            assert gain.value == 30.0
            assert node.get_parameter('stale_state_s').value == 2.0
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('section', ['/**', 'controller'])
def test_command_line_integer_overrides_a_float_of_the_params_file(tmp_path, section):
    """``--params-file`` with 20.0 and ``-p key:=25`` after it: the node runs with 25.0."""
    key = 'controller.local_frame_ccc.contour_bandwidth_hz'
    context = params_context(tmp_path, {section: {'ros__parameters': {key: 20.0}}},
                             '-p', f'{key}:=25')
    try:
        node = ControllerNode(context=context)
        try:
            assert node.get_parameter(key).value == 25.0
            assert node.config[key] == 25.0
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


def test_format_value_writes_numpy_numbers_plainly():
    """Messages show nan and numbers, not np.float64(nan)."""
    assert format_value(np.float64('nan')) == 'nan'
    assert format_value([np.float64(0.5), np.int64(3)]) == '[0.5, 3]'
    assert format_value(np.array([1.0, np.inf])) == '[1.0, inf]'
    assert format_value('abc') == "'abc'"
