"""
What a fresh interpreter loads: the core never rclpy or ROS messages; nodes no unused scipy.

Each test runs its imports in a new interpreter, where ``sys.modules`` holds only what they
loaded.
"""

import pathlib
import subprocess
import sys

CORE = pathlib.Path(__file__).resolve().parents[1] / 'sr4c_contour' / 'core'


def _assert_in_fresh_interpreter(code: str) -> None:
    """Run code in a new interpreter at the repository root; it must exit 0."""
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            cwd=CORE.parents[1], timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_core_modules_do_not_import_ros():
    """Import every core module and check sys.modules."""
    modules = sorted('.'.join(('sr4c_contour', 'core', *p.relative_to(CORE).with_suffix('').parts))
                     for p in CORE.rglob('*.py') if p.stem != '__init__')
    assert modules, 'no core modules found'
    _assert_in_fresh_interpreter(
        'import importlib, sys\n'
        f'for name in {modules!r}:\n'
        '    importlib.import_module(name)\n'
        "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.')\n"
        "             or m.split('.')[0].endswith('_msgs'))\n"
        'print(bad)\n'
        'sys.exit(1 if bad else 0)\n')


def test_only_the_sweep_engine_imports_dask():
    """Every other core module imports without dask or distributed (the sweep engine needs it)."""
    modules = sorted('.'.join(('sr4c_contour', 'core', *p.relative_to(CORE).with_suffix('').parts))
                     for p in CORE.rglob('*.py')
                     if p.stem not in ('__init__', 'sweep_engine'))
    assert 'sr4c_contour.core.experiment.sweep_points' in modules
    _assert_in_fresh_interpreter(
        'import importlib, sys\n'
        f'for name in {modules!r}:\n'
        '    importlib.import_module(name)\n'
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
        'print(bad)\n'
        'sys.exit(1 if bad else 0)\n')


def test_nodes_do_not_import_what_only_some_runs_use():
    """
    Importing a node's module leaves out scipy.signal (the learning filter's, loaded on use).

    It was more than half of every node's import time, and only a learning run needs it.
    """
    nodes = ('controller', 'robot_sim', 'trajectory', 'error_logger')
    _assert_in_fresh_interpreter(
        'import importlib, sys\n'
        f'for name in {nodes!r}:\n'
        "    importlib.import_module('sr4c_contour.nodes.' + name)\n"
        "loaded = sorted(m for m in sys.modules if m.startswith('scipy.signal'))\n"
        'print(loaded)\n'
        'sys.exit(1 if loaded else 0)\n')


def test_a_learning_feedforward_loads_its_filter_when_it_is_made():
    """A learning run imports scipy.signal at start-up, not in the step that ends lap one."""
    _assert_in_fresh_interpreter(
        'import sys\n'
        'from sr4c_contour.core.control.lap_feedforward import LapFeedforward\n'
        'from sr4c_contour.core.control.learning import LearningGains, LoopModel\n'
        "assert 'scipy.signal' not in sys.modules\n"
        'model = LoopModel.from_bandwidths(20.0, 10.0, 1.0)\n'
        'LapFeedforward(LearningGains(learning_gain=0.5), model, 0.001)\n'
        "sys.exit(0 if 'scipy.signal' in sys.modules else 1)\n")
