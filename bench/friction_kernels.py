#!/usr/bin/env python3
"""
Could the Coulomb friction substep be the Stribeck one with S = 0? Bits and time, measured.

A script, not a test (see bench/README.md). The two kernels (``core/sim/friction.py``,
``core/sim/stribeck.py``) share the shape of their active-set loop; merging them into one would
keep the Stribeck kernel, with S = 0 for a plant without the term.

Records the inputs of every friction substep of the first STEPS control steps of two realistic
runs (Coulomb and viscous friction, no Stribeck term), then calls friction_substep and
stribeck_substep (its constants' Stribeck rows zero, as the plant has them without the term) on
each input: the outputs compared bit for bit, the time per call as the median of REPEATS
passes, the two kernels alternating pass by pass.
"""
import dataclasses
import os
import pathlib
import statistics
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
import numpy as np  # noqa: E402
from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.run_setup import build_setup  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402
from sr4c_contour.core.sim import friction  # noqa: E402
from sr4c_contour.core.sim.stribeck import stribeck_substep  # noqa: E402

STEPS, REPEATS = 1500, 15
RUNS = ('nurbs_realistic', 'nurbs_realistic_compensated')


def recorded_inputs() -> list[tuple]:
    """Return the arguments of every friction substep of the first STEPS steps of RUNS."""
    scenario = load_scenario(str(REPO / 'config' / 'paper_experiment.yaml'))
    original, inputs = friction.friction_substep, []

    def recording(mass, bias, tau, state, out, constants, regions, dt, smoothing, iterations):
        inputs.append((mass.copy(), bias.copy(), tau.copy(), state.copy(), constants.copy(),
                       regions.copy(), dt, smoothing, iterations))
        return original(mass, bias, tau, state, out, constants, regions, dt, smoothing,
                        iterations)

    friction.friction_substep = recording  # the plant looks the kernel up at each step
    try:
        for name in RUNS:
            run = scenario.run(name)
            run_closed_loop(run, setup=dataclasses.replace(build_setup(run), n_steps=STEPS))
    finally:
        friction.friction_substep = original
    return inputs


def call(kernel, item) -> tuple:
    """Run one substep kernel on recorded arguments; return (out, regions, status, inside)."""
    mass, bias, tau, state, constants, regions, dt, smoothing, iterations = item
    out, regions = np.empty_like(state), regions.copy()
    status, inside = kernel(mass, bias, tau, state, out, constants, regions, dt, smoothing,
                            iterations)
    return out, regions, status, inside


def main() -> int:
    """Record, compare bit for bit, time; print the numbers."""
    inputs = recorded_inputs()
    print(f'{len(inputs)} substeps recorded; Stribeck rows all zero: '
          f'{all(not i[4][5].any() and not i[4][6].any() for i in inputs)}')
    kernels = {'friction_substep': friction.friction_substep,
               'stribeck_substep (S = 0)': stribeck_substep}
    differ, statuses = 0, {}
    for item in inputs:
        a, b = (call(kernel, item) for kernel in kernels.values())
        statuses[a[2]] = statuses.get(a[2], 0) + 1
        if not (a[0].tobytes() == b[0].tobytes() and np.array_equal(a[1], b[1])
                and a[2:] == b[2:]):
            differ += 1
    print(f'outputs differing bit for bit: {differ} of {len(inputs)} (statuses of the '
          f'Coulomb kernel: {statuses})')
    times = {name: [] for name in kernels}
    prepared = [(i[0], i[1], i[2], i[3], np.empty_like(i[3]), i[4], i[5].copy(), i[6], i[7],
                 i[8]) for i in inputs]
    for repeat in range(REPEATS):  # alternating, the order swapped every pass
        for name in (list(kernels) if repeat % 2 == 0 else list(kernels)[::-1]):
            kernel = kernels[name]
            start = time.perf_counter()
            for args in prepared:
                kernel(*args)
            times[name].append((time.perf_counter() - start) / len(prepared) * 1e6)
    base = statistics.median(times['friction_substep'])
    for name, values in times.items():
        median = statistics.median(values)
        print(f'{name}: median {median:.2f} us per substep (best {min(values):.2f}), '
              f'{median / base:.2f}x the Coulomb kernel')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
