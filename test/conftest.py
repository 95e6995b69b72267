"""
Session-wide ROS environment and fixtures shared by every test directory.

At import (before any test creates a context) this sets:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` always: discovery must never leave the machine;
- ``ROS_DOMAIN_ID``, unless the environment already has one (``scripts/run_tests.sh`` sets it):
  derived from the pid, in 5..95, so parallel sessions on one machine do not cross-talk;
- ``ROS_LOG_DIR``, unless already set: a fresh temporary directory, so rcl logs stay out of
  ``~/.ros``.

Fixtures:

- ``ros_context``: a private, initialised ``rclpy.context.Context`` (shut down afterwards);
  create nodes with ``context=ros_context`` and executors with ``context=ros_context``.
- ``spin_until``: the :func:`spin_until` helper, for spinning an executor until a predicate
  holds (discovery, message arrival) instead of sleeping.
- ``spin_while_progressing``: :func:`spin_while_progressing`, for draining a backlog whose
  duration depends on the machine's load: it gives up only when nothing happens for a while.
- ``executor``: a ``SingleThreadedExecutor`` on ``ros_context`` (shut down afterwards).
- ``probe``: a plain node on ``ros_context``, added to ``executor`` (test files may override it).
- ``make_node``: ``make_node(NodeClass, **parameters)`` creates a node on ``ros_context`` with
  those parameter overrides, adds it to ``executor`` and destroys it afterwards.
- ``ros_domain_id``: the domain id of this session (an int), to put explicitly into the
  environment of processes a graph test starts, and ``ros_subprocess_env`` building that
  environment.
"""

import os
import pathlib
import tempfile
import time
from typing import Callable, Optional

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from sr4c_contour.core.experiment import closed_loop
from sr4c_contour.core.experiment.scenario import make_run_config

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 91 + 5))
if not os.environ.get('ROS_LOG_DIR'):
    os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='sr4c_rlog_')


def pytest_configure(config) -> None:
    """Register the ament linter marks (ament_lint's pytest plugin is not installed here)."""
    for mark in ('linter', 'flake8', 'pep257'):
        config.addinivalue_line('markers', f'{mark}: ament {mark} check')


def spin_until(executor: Executor, predicate: Callable[[], bool], timeout_s: float, *,
               step_s: float = 0.02) -> bool:
    """
    Spin an executor until a predicate holds or a timeout expires.

    :param executor: the executor to spin (its nodes' callbacks run in this thread).
    :param predicate: checked before every spin; spinning stops as soon as it is true.
    :param timeout_s: wall-clock limit (s).
    :param step_s: longest single wait of the executor (s); the check latency.
    :return: the final value of the predicate (False on timeout), so tests can
        ``assert spin_until(...)`` and add their own message.
    """
    deadline = time.monotonic() + timeout_s
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(step_s, remaining))
    return True


def spin_while_progressing(executor: Executor, predicate: Callable[[], bool],
                           progress: Callable[[], object], stall_s: float, *,
                           step_s: float = 0.02) -> bool:
    """
    Spin until a predicate holds, for as long as something keeps happening.

    A backlog of messages (a burst of thousands) is worked off one callback per wait by a
    Python executor; on a loaded machine that takes seconds, and a fixed bound becomes a timed
    assertion. This waits as long as ``progress()`` keeps changing (e.g. the number of
    messages received) and gives up only after ``stall_s`` without a change.

    :param executor: the executor to spin.
    :param predicate: checked before every spin; spinning stops as soon as it is true.
    :param progress: a value that changes while the awaited work goes on.
    :param stall_s: wall time without a change of ``progress()`` after which it gives up (s).
    :param step_s: longest single wait of the executor (s).
    :return: the final value of the predicate (False after a stall).
    """
    last, since = progress(), time.monotonic()
    while not predicate():
        now = time.monotonic()
        value = progress()
        if value != last:
            last, since = value, now
        elif now - since > stall_s:
            return bool(predicate())
        executor.spin_once(timeout_sec=step_s)
    return True


@pytest.fixture(name='spin_while_progressing')
def spin_while_progressing_fixture() -> Callable[..., bool]:
    """Provide :func:`spin_while_progressing` (see its docstring)."""
    return spin_while_progressing


@pytest.fixture(name='spin_until')
def spin_until_fixture() -> Callable[..., bool]:
    """Provide :func:`spin_until` (see its docstring)."""
    return spin_until


@pytest.fixture
def ros_context():
    """Yield a private initialised rclpy context; shut it down after the test."""
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """Yield a single-threaded executor on the private context."""
    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        ex.shutdown()


@pytest.fixture
def probe(ros_context, executor):
    """Yield a plain node, added to the executor, that publishes and subscribes for a test."""
    node = rclpy.create_node('probe', context=ros_context)
    executor.add_node(node)
    try:
        yield node
    finally:
        node.destroy_node()


@pytest.fixture
def make_node(ros_context, executor):
    """Provide ``make(cls, **parameters)`` creating nodes added to the executor."""
    created = []

    def make(cls, **parameters):
        overrides = [Parameter(key, value=value) for key, value in parameters.items()]
        node = cls(context=ros_context, parameter_overrides=overrides)
        created.append(node)
        executor.add_node(node)
        return node

    try:
        yield make
    finally:
        for node in created:
            executor.remove_node(node)
            node.destroy_node()


@pytest.fixture(scope='session')
def ros_domain_id() -> int:
    """Return the ROS_DOMAIN_ID of this test session."""
    return int(os.environ['ROS_DOMAIN_ID'])


def subprocess_env(domain_id: int, pythonpath: Optional[list[str]] = None) -> dict[str, str]:
    """
    Build the environment for a ROS process started by a test.

    :param domain_id: ROS_DOMAIN_ID to set explicitly (not inherited by accident).
    :param pythonpath: entries to put in front of PYTHONPATH; None for the repository root.
    :return: a copy of os.environ with the ROS variables set.
    """
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    entries = [str(REPO_ROOT)] if pythonpath is None else list(pythonpath)
    if env.get('PYTHONPATH'):
        entries.append(env['PYTHONPATH'])
    env['PYTHONPATH'] = os.pathsep.join(entries)
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


@pytest.fixture(name='ros_subprocess_env')
def ros_subprocess_env_fixture(ros_domain_id) -> Callable[..., dict[str, str]]:
    """Provide ``make_env(pythonpath=None)`` building a subprocess environment (see above)."""
    def make_env(pythonpath: Optional[list[str]] = None) -> dict[str, str]:
        return subprocess_env(ros_domain_id, pythonpath)
    return make_env


# A short offline run whose true joint positions are kept step by step (what ContourEvaluator
# sees): bag and companion-bag tests publish them as the simulator would.
SHORT_RUN_ARMATURE = [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]  # as paper_experiment.yaml


class RecordingPlant:
    """Delegate to a SimulatedPlant and keep the true q of every control step before it."""

    def __init__(self, plant) -> None:
        """Wrap the plant."""
        self._plant = plant
        self.q_steps = []

    def __getattr__(self, name):
        """Forward everything else to the plant."""
        return getattr(self._plant, name)

    def step(self, tau_nm, duration_s) -> None:
        """Remember q at t_k (what ContourEvaluator sees), then step the plant."""
        self.q_steps.append(self._plant.q)
        self._plant.step(tau_nm, duration_s)


def run_short_offline(name: str) -> tuple:
    """
    Run a 0.2 s offline experiment on a 5 mm lemniscate (ideal plant, linear time law).

    A 0.2 s lap of the whole 100 mm lemniscate is beyond the arm, hence the 5 mm one.

    :param name: the run's name (it names the record and the bag).
    :return: (config, record, setup, true q of every control step (n_steps, 6)).
    """
    config = make_run_config(name, {
        'path': {'a_mm': 5.0}, 'robot': {'armature_kg_m2': SHORT_RUN_ARMATURE},
        'time_law': {'type': 'linear', 'duration_s': 0.2}, 'plant': {'preset': 'ideal'}})
    setup = closed_loop.build_setup(config)
    plants = []
    original = closed_loop.make_plant

    def make_recording_plant(run, q0):
        plants.append(RecordingPlant(original(run, q0)))
        return plants[-1]

    closed_loop.make_plant = make_recording_plant
    try:
        record = closed_loop.run_closed_loop(config, setup=setup)
    finally:
        closed_loop.make_plant = original
    q_steps = np.array(plants[0].q_steps)
    assert q_steps.shape == (setup.n_steps, 6)
    return config, record, setup, q_steps


@pytest.fixture(name='short_offline_run', scope='session')
def short_offline_run_fixture() -> Callable[[str], tuple]:
    """Provide :func:`run_short_offline` to test modules (their own module-scoped fixtures)."""
    return run_short_offline
