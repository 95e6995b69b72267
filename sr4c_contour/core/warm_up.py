"""
Compile the core's kernels into numba's on-disk cache by running each of them once.

numba compiles a kernel at its first call (seconds per kernel on a busy 2-core machine) and
caches the result (``core/jit.py``: one directory per state of the core's sources). A fresh
install or an edited core therefore pays for the compilation in whichever process calls a
kernel first: a node that starts into a lockstep run would spend tens of seconds compiling
while its peers wait for it. ``scripts/bootstrap.sh`` runs this module
once after each colcon build that changed the core, so nodes find the cache warm.

It runs the in-process closed loop for a few steps on both plant presets (friction substep,
ideal substep, constant-feed law, NURBS and exact-lemniscate evaluation, arc-length inverse,
both foot-point trackers), the controller node's entry for each kind of controller (what the
node itself runs ahead of its first state,
:func:`~sr4c_contour.core.experiment.controller_stack.load_compiled_code`: the public setpoint
check and the step kernel of every task-space law, the observer and friction feed-forward) and
the linear time law, with the same argument types the nodes use.
"""

import dataclasses
import sys
import time

import numpy as np

from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import load_compiled_code
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.geometry.time_law import LinearTimeLaw

WARM_STEPS = 3
#: Controller configurations whose compiled code differs (one step kernel per law; the
#: observer and the feed-forward add the damped inverse and the mass matrix).
CONTROLLERS = ({}, {'type': 'cartesian_ct'}, {'type': 'classic_ccc'},
               {'friction_feedforward': True, 'velocity_source': 'observer',
                'disturbance_compensation': True})


def warm_up() -> float:
    """
    Call every kernel once, with the argument types of the closed loop.

    :return: wall time taken, s.
    """
    start = time.perf_counter()
    # the realistic plant on the constant-feed law (its one-time evaluation), the ideal one
    # on the linear law
    for preset, law in (('realistic', 'constant_feed'), ('ideal', 'linear')):
        config = make_run_config('warm_up', {'plant': {'preset': preset},
                                             'time_law': {'type': law}})
        setup = build_setup(config)
        run_closed_loop(config, setup=dataclasses.replace(setup, n_steps=WARM_STEPS))
    for controller in CONTROLLERS:
        config = make_run_config('warm_up', {'controller': controller})
        setup = build_setup(config)
        load_compiled_code(config, setup.commanded_path, setup.tool_rotation,
                           setup.plane_normal)
    law = LinearTimeLaw(1.0)
    law.evaluate(0.5)
    law.evaluate(np.array([0.25, 0.5]))
    return time.perf_counter() - start


def main() -> int:
    """
    Warm the kernel cache and say how long it took.

    :return: exit status 0.
    """
    print(f'[warm_up] numba kernels compiled or loaded in {warm_up():.1f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
