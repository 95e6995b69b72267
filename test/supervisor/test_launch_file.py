"""
launch/graph.launch.py describes the graph the supervisor runs (supervisor.graph_nodes).

``launch_ros`` cannot be installed here (TOOLCHAIN.md), so the file is read with ``ast``, not
imported: every ``Node(...)`` call gives its executable, its parameters (the run's parameter
file, then a dict literal) and its remaps, which must be the node list's, in its order, with
the run's values (``bag_path``) as launch arguments and nothing that only the supervisor sets.
The check can fail: a copy with a changed parameter is refused.
"""

import ast
import pathlib

import pytest
from sr4c_contour.supervisor.graph_nodes import GRAPH_NODES, PACKAGE

ROOT = pathlib.Path(__file__).resolve().parents[2]
LAUNCH = ROOT / 'launch' / 'graph.launch.py'
ARGUMENT = object()
"""Stands for a ``LaunchConfiguration(...)`` value."""


def literal(node: ast.AST):
    """Return a literal's value, ARGUMENT for a launch argument's name, else fail."""
    if isinstance(node, ast.Name):
        return ARGUMENT  # params_file, bag_path: LaunchConfiguration variables
    if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'LaunchConfiguration':
        return ARGUMENT
    return ast.literal_eval(node)


def launch_nodes(source: str) -> list[dict]:
    """Return package, executable, name, parameters and remaps of the described nodes."""
    tree = ast.parse(source)
    variables = {statement.targets[0].id: statement.value for statement in ast.walk(tree)
                 if isinstance(statement, ast.Assign) and len(statement.targets) == 1
                 and isinstance(statement.targets[0], ast.Name)}
    [description] = [call for call in ast.walk(tree) if isinstance(call, ast.Call)
                     and getattr(call.func, 'id', '') == 'LaunchDescription']
    out = []
    for item in description.args[0].elts:
        call = variables.get(item.id) if isinstance(item, ast.Name) else item
        if not (isinstance(call, ast.Call) and getattr(call.func, 'id', '') == 'Node'):
            continue
        keywords = {k.arg: k.value for k in call.keywords}
        params_file, overrides = keywords['parameters'].elts
        assert isinstance(params_file, ast.Name), "the run's parameter file comes first"
        out.append({
            'package': literal(keywords['package']),
            'executable': literal(keywords['executable']),
            'name': literal(keywords['name']),
            'parameters': {literal(k): literal(v)
                           for k, v in zip(overrides.keys, overrides.values)},
            'remaps': dict(literal(keywords['remappings']))})
    return out


def expected_nodes() -> list[dict]:
    """Return what the supervisor's node list says the launch file must hold."""
    return [{'package': PACKAGE, 'executable': node.executable, 'name': node.executable,
             'parameters': {**node.parameters, **{name: ARGUMENT for name in node.per_run}},
             'remaps': dict(node.remaps)} for node in GRAPH_NODES]


def test_the_launch_file_is_the_supervisors_graph():
    """Same nodes, order, parameters, run arguments and remaps; no supervisor-only key."""
    nodes = launch_nodes(LAUNCH.read_text())
    assert [n['executable'] for n in nodes] == [n.executable for n in GRAPH_NODES]
    assert nodes == expected_nodes()
    for node, graph in zip(nodes, GRAPH_NODES):
        assert not set(node['parameters']) & set(graph.supervised), node['executable']


def test_a_changed_launch_file_is_found():
    """The check can fail: a different parameter value in a copy of the file."""
    changed = LAUNCH.read_text().replace("'min_error_subscribers': 1",
                                         "'min_error_subscribers': 0")
    assert changed != LAUNCH.read_text()
    assert launch_nodes(changed) != expected_nodes()


def test_the_launch_file_is_installed_and_declares_its_arguments():
    """setup.py installs launch/*.launch.py; the file declares params_file and bag_path."""
    assert "('share/' + PACKAGE + '/launch', glob('launch/*.launch.py'))" in \
        (ROOT / 'setup.py').read_text()
    tree = ast.parse(LAUNCH.read_text())
    declared = {literal(call.args[0]) for call in ast.walk(tree) if isinstance(call, ast.Call)
                and getattr(call.func, 'id', '') == 'DeclareLaunchArgument'}
    assert declared == {'params_file', 'bag_path'}


@pytest.mark.parametrize('name', ['generate_launch_description'])
def test_the_launch_file_has_its_entry_point(name):
    """ros2 launch calls generate_launch_description()."""
    tree = ast.parse(LAUNCH.read_text())
    assert name in {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}
