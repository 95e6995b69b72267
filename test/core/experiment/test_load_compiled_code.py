"""
load_compiled_code and load_plant_code: after them, the first steps load no compiled code.

Each check runs in a fresh interpreter, as a controller process starts: what numba has loaded
there is only what that process called. The setpoints come from this process (the trajectory
node's side), so that making them loads nothing in the child.
"""

import json
import os
import subprocess
import sys

import pytest
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import load_scenario
from sr4c_contour.core.experiment.setpoint_window import sample_row
from sr4c_contour.core.experiment.setpoints import SetpointGenerator

SCENARIO = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'config',
                        'paper_experiment.yaml')
RUNS = ('nurbs_realistic', 'quintic_spline_realistic', 'nurbs_realistic_classic_ccc',
        'nurbs_realistic_compensated')
WINDOW_POINTS = 5
"""Points per window: the state at the second one, and one between two points (quintic)."""

PRELUDE = r'''
import gc, json, sys
import numpy as np
from numba.core.dispatcher import Dispatcher
from sr4c_contour.core.experiment.scenario import load_scenario


def loaded():
    """Every numba kernel of this process and how many compiled versions it holds."""
    return {f'{d.py_func.__module__}.{d.py_func.__qualname__}#{id(d)}': len(d.overloads)
            for d in gc.get_objects() if isinstance(d, Dispatcher)}


def newly_loaded(before):
    """The kernels with more compiled versions than in ``before``, and how many more."""
    return {k: n - before.get(k, 0) for k, n in loaded().items() if n > before.get(k, 0)}


request = json.loads(sys.stdin.read())
scenario = load_scenario(request['scenario'])
out = {}
'''
"""What both children share: read the request, count the kernels' compiled versions."""

CHILD = PRELUDE + r"""
from sr4c_contour.core.experiment.controller_stack import ControllerStack, load_compiled_code
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.run_setup import reference_geometry
from sr4c_contour.core.experiment.setpoint_window import SetpointBuffer

for name, window in request['windows'].items():
    config = scenario.run(name)
    curve, rotation, normal = reference_geometry(config, path_definition(config))
    if request['warm']:
        load_compiled_code(config, curve, rotation, normal)
    before = loaded()
    buffer = SetpointBuffer(int(config['rates.control_hz']))
    buffer.insert(window['stamps_ns'], np.array(window['rows']))
    q = np.asarray(config['tool.ik_seed_rad'], dtype=float) + 0.01
    stack = ControllerStack(config, curve, rotation, normal, q)
    for stamp in window['states_ns']:
        stack.step(q, buffer.sample(stamp))
    out[name] = {'before': sum(before.values()), 'new': newly_loaded(before)}
print(json.dumps(out))
"""


def _in_fresh_interpreter(child: str, **request) -> dict:
    """Run a child script on the request (JSON on stdin); return what it printed last."""
    done = subprocess.run([sys.executable, '-c', child],
                          input=json.dumps({'scenario': SCENARIO, **request}),
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def windows():
    """Per run: a window of setpoints as the trajectory node makes them, and the states' stamps."""
    scenario = load_scenario(SCENARIO)
    out = {}
    for name in RUNS:
        config = scenario.run(name)
        setup = build_setup(config)
        generator = SetpointGenerator(setup.commanded_path, setup.time_law)
        period_ns = int(round(config.control_period_s * 1e9))
        stamps = [k * 2 * period_ns for k in range(WINDOW_POINTS)]
        rows = [sample_row(generator.sample(ns * 1e-9)) for ns in stamps]
        # a state on a point, then one between two points
        out[name] = {'stamps_ns': stamps, 'rows': rows,
                     'states_ns': [stamps[1], stamps[1] + period_ns]}
    return out


def test_after_loading_the_first_steps_load_no_compiled_code(windows):
    """For each law and kind of path: nothing new is compiled or loaded at the first steps."""
    seen = _in_fresh_interpreter(CHILD, windows=windows, warm=True)
    assert set(seen) == set(RUNS)
    for name, result in seen.items():
        assert result['before'] > 0, name
        assert result['new'] == {}, (name, result['new'])


def test_without_loading_the_first_step_loads_compiled_code(windows):
    """The control: in a process that did not load ahead, the first step does load kernels."""
    first = RUNS[0]
    seen = _in_fresh_interpreter(CHILD, windows={first: windows[first]}, warm=False)
    assert seen[first]['new'], seen


PLANT_CHILD = PRELUDE + r"""
from sr4c_contour.core.experiment.plant_setup import load_plant_code, make_plant
from sr4c_contour.core.experiment.run_setup import plan_run

for name in request['runs']:
    config = scenario.run(name)
    q0 = plan_run(config).q0
    if request['warm']:
        load_plant_code(config, q0)
    before = loaded()
    plant = make_plant(config, q0)
    for tau in (np.zeros(6), np.full(6, 0.5)):
        plant.step(tau, config.control_period_s)
    out[name] = {'before': sum(before.values()), 'new': newly_loaded(before)}
print(json.dumps(out))
"""
PLANT_RUNS = ('nurbs_realistic', 'nurbs_ideal', 'nurbs_friction_only')
"""The friction substep, the ideal one, and friction on the ideal preset."""


def test_after_loading_the_first_plant_steps_load_no_compiled_code():
    """For each substep kernel: robot_sim's first commands load nothing new."""
    seen = _in_fresh_interpreter(PLANT_CHILD, runs=list(PLANT_RUNS), warm=True)
    assert set(seen) == set(PLANT_RUNS)
    for name, result in seen.items():
        assert result['before'] > 0, name
        assert result['new'] == {}, (name, result['new'])


def test_without_loading_the_first_plant_step_loads_compiled_code():
    """The control: without load_plant_code, the first plant step does load a kernel."""
    seen = _in_fresh_interpreter(PLANT_CHILD, runs=list(PLANT_RUNS[:1]), warm=False)
    assert seen[PLANT_RUNS[0]]['new'], seen
