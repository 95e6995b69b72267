"""The graph's node list (supervisor.graph_nodes) and the ROS arguments of one run."""

import pathlib

import pytest
from sr4c_contour.ros.node_support import NODE_PARAMETERS
from sr4c_contour.supervisor.graph_nodes import (
    graph_node, GRAPH_NODES, node_arguments, NODE_NAMES, ros_value)


def test_the_graph_and_its_order():
    """The recorder starts first; the four executables of the paper's graph."""
    assert NODE_NAMES == ('error_logger', 'trajectory', 'robot_sim', 'controller')


def test_every_parameter_set_on_top_is_a_parameter_of_its_node():
    """What the supervisor sets is in each node's parameter table (or rclpy's use_sim_time)."""
    for node in GRAPH_NODES:
        known = {p.key for p in NODE_PARAMETERS[node.executable]} | {'use_sim_time'}
        names = set(node.parameters) | set(node.supervised) | set(node.per_run)
        assert names <= known, (node.executable, names - known)


def test_node_arguments_of_a_run():
    """The logger gets the parameter file, its own parameters and the run's bag."""
    logger = graph_node('error_logger')
    args = node_arguments(logger, pathlib.Path('/o/params/r.yaml'), {'bag_path': '/o/bags/r'})
    assert args == ['--ros-args', '--params-file', '/o/params/r.yaml', '-p',
                    'use_sim_time:=true', '-p', 'diagnostics_period_s:=0.1', '-p',
                    'bag_path:=/o/bags/r']
    sim = node_arguments(graph_node('robot_sim'), pathlib.Path('p.yaml'), {},
                         supervised=False)
    assert sim == ['--ros-args', '--params-file', 'p.yaml', '-p', 'use_sim_time:=false']
    held = node_arguments(graph_node('robot_sim'), pathlib.Path('p.yaml'), {})
    assert '-p' in held and 'hold_first_step:=true' in held


def test_missing_per_run_value_and_unknown_node():
    """A run parameter without a value, and a node that is not in the graph, are errors."""
    with pytest.raises(KeyError):
        node_arguments(graph_node('error_logger'), pathlib.Path('p.yaml'), {})
    with pytest.raises(KeyError, match='not a node of the graph'):
        graph_node('trace_markers')


@pytest.mark.parametrize('value, text', [(True, 'true'), (False, 'false'), (1, '1'),
                                         (60.0, '60.0'), ('/a b', '/a b')])
def test_ros_value(value, text):
    """Values as rcl parses them after ``name:=``."""
    assert ros_value(value) == text
