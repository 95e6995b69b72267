"""
The node graph of one run: which executables, with which parameters and remaps.

:data:`GRAPH_NODES` is the one description of the graph. The supervisor starts a process per
entry (:func:`node_arguments` gives its ROS arguments); ``launch/graph.launch.py`` is the same
graph for ``ros2 launch`` on a Jazzy install, and ``test/supervisor/test_launch_file.py``
checks it against this list. Every node loads the run's parameter file
(``experiment --emit-ros-params``); :attr:`GraphNode.parameters` are set on top of it in both,
:attr:`GraphNode.supervised` only by the supervisor (robot_sim holds step 0 until the
supervisor releases it; the recorder reports its counts ten times a second for that release,
robot_sim its progress four times).
"""

from dataclasses import dataclass, field
import pathlib
from types import MappingProxyType
from typing import Any, Mapping

PACKAGE = 'sr4c_contour'
BAG_PATH = 'bag_path'
"""The logger's parameter that the supervisor sets to the run's bag directory (the run's name
for experiment_config, ``run_name``, is in the parameter file)."""
STARTUP_TIMEOUT_S = 60.0
"""robot_sim's startup_timeout_s under the supervisor: wall time from its release to the
first command (the controller may still be loading its compiled code)."""


@dataclass(frozen=True)
class GraphNode:
    """
    One node of the graph.

    :param executable: the package's executable (also the node's name).
    :param parameters: parameters set on top of the run's parameter file, name -> value.
    :param supervised: further parameters that only the supervisor sets.
    :param per_run: parameters whose value is the run's (:data:`BAG_PATH`).
    :param remaps: topic remaps, from -> to (none today; the launch file has the same).
    """

    executable: str
    parameters: Mapping[str, Any]
    supervised: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    per_run: tuple[str, ...] = ()
    remaps: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))


def _frozen(**values: Any) -> Mapping[str, Any]:
    return MappingProxyType(dict(values))


LOGGER = 'error_logger'
TRAJECTORY = 'trajectory'
ROBOT_SIM = 'robot_sim'
CONTROLLER = 'controller'

GRAPH_NODES: tuple[GraphNode, ...] = (
    GraphNode(LOGGER, _frozen(use_sim_time=True),
              supervised=_frozen(diagnostics_period_s=0.1), per_run=(BAG_PATH,)),
    GraphNode(TRAJECTORY, _frozen(use_sim_time=True)),
    GraphNode(ROBOT_SIM, _frozen(use_sim_time=False),
              supervised=_frozen(hold_first_step=True, startup_timeout_s=STARTUP_TIMEOUT_S,
                                 diagnostics_period_s=0.25)),
    # the first command waits until the recorder has matched the controller's outputs
    GraphNode(CONTROLLER, _frozen(use_sim_time=True, min_error_subscribers=1)),
)
"""The graph, in the order its processes start (the recorder first)."""
NODE_NAMES = tuple(node.executable for node in GRAPH_NODES)


def graph_node(name: str) -> GraphNode:
    """
    Return the entry of a node of the graph.

    :param name: its executable.
    :return: the entry.
    :raises KeyError: for a node that is not in the graph.
    """
    for node in GRAPH_NODES:
        if node.executable == name:
            return node
    raise KeyError(f'{name!r} is not a node of the graph ({", ".join(NODE_NAMES)})')


def ros_value(value: Any) -> str:
    """
    Return a parameter value as ``-p name:=value`` spells it.

    :param value: a bool, int, float or str.
    :return: the text (``true``/``false`` for a bool, repr of a float).
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def node_arguments(node: GraphNode, params_file: pathlib.Path, per_run: Mapping[str, Any],
                   *, supervised: bool = True) -> list[str]:
    """
    Return the ROS arguments of a node for one run.

    :param node: the node.
    :param params_file: the run's parameter file.
    :param per_run: the values of the run's parameters (:data:`BAG_PATH`).
    :param supervised: include :attr:`GraphNode.supervised`.
    :return: ``['--ros-args', '--params-file', FILE, '-p', 'name:=value', ...]``.
    :raises KeyError: when a parameter of ``node.per_run`` has no value.
    """
    values = dict(node.parameters)
    if supervised:
        values.update(node.supervised)
    values.update({name: per_run[name] for name in node.per_run})
    args = ['--ros-args', '--params-file', str(params_file)]
    for name, value in values.items():
        args += ['-p', f'{name}:={ros_value(value)}']
    for source, target in node.remaps.items():
        args += ['-r', f'{source}:={target}']
    return args
