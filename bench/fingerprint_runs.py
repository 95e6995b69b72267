#!/usr/bin/env python3
"""
Fingerprint the offline runs of a scenario: one sha256 per run of its recorded arrays.

A refactoring that must not change a single bit of any result (typed configuration, a moved
class, a compiled step) is checked by fingerprinting every run before and after it and
comparing the two files::

    .venv/bin/python bench/fingerprint_runs.py --json /tmp/before.json
    ... change the code ...
    .venv/bin/python bench/fingerprint_runs.py --compare /tmp/before.json

The digest of a run covers, as float64 bytes in step order, the contour error to the commanded
path and to the exact curve, the actual TCP position, the desired TCP position and the torque
command of every step. ``--steps N`` stops each run after its first N steps (the runs are
stepped by the same loop, only shorter), for a quicker check. Exit status: 0, or 1 when
``--compare`` finds a run whose digest differs or is missing.
"""

import argparse
import hashlib
import json
import os
import pathlib
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.run_setup import build_setup  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402

FIELDS = ('contour_error_commanded_m', 'contour_error_exact_m', 'x_actual_m', 'x_desired_m',
          'tau_nm')


def fingerprint(record, steps: int | None) -> str:
    """
    Return the sha256 of a run record's arrays (module docstring), hex.

    :param record: a RunRecord.
    :param steps: only the first this many steps (None: all).
    :return: 64 hex digits.
    """
    digest = hashlib.sha256()
    for name in FIELDS:
        values = getattr(record, name)
        digest.update(name.encode() + b'\0')
        if values is None:
            digest.update(b'none')
            continue
        digest.update(np.ascontiguousarray(values[:steps], dtype=np.float64).tobytes())
    return digest.hexdigest()


def shortened(setup, steps: int | None):
    """Return the setup with at most ``steps`` control steps."""
    if steps is None or steps >= setup.n_steps:
        return setup
    import dataclasses
    return dataclasses.replace(setup, n_steps=steps)


def main(argv=None) -> int:
    """Fingerprint the runs; print one line per run; write or compare JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--scenario', default=str(HERE.parent / 'config' /
                                                  'paper_experiment.yaml'))
    parser.add_argument('--runs', default='', help='comma-separated run names (default all)')
    parser.add_argument('--steps', type=int, default=None, help='first N steps of each run')
    parser.add_argument('--json', help='write the fingerprints here')
    parser.add_argument('--compare', help='compare with fingerprints written by --json')
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    wanted = [name.strip() for name in args.runs.split(',') if name.strip()]
    runs = [scenario.run(name) for name in wanted] if wanted else list(scenario.runs)
    result = {'scenario': pathlib.Path(args.scenario).name, 'steps': args.steps, 'runs': {}}
    start = time.perf_counter()
    for run in runs:
        setup = shortened(build_setup(run), args.steps)
        record = run_closed_loop(run, setup=setup)
        result['runs'][run.name] = fingerprint(record, args.steps)
        print(f'{result["runs"][run.name]}  {run.name}', flush=True)
    print(f'{len(runs)} run(s) in {time.perf_counter() - start:.1f} s', file=sys.stderr)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(result, indent=1) + '\n')
    if not args.compare:
        return 0
    before = json.loads(pathlib.Path(args.compare).read_text())
    if before.get('steps') != args.steps:
        print(f'the reference has steps={before.get("steps")}, this run steps={args.steps}',
              file=sys.stderr)
        return 1
    differ = [name for name, digest in result['runs'].items()
              if before['runs'].get(name) != digest]
    for name in differ:
        print(f'DIFFERS: {name}', file=sys.stderr)
    print(f'{len(result["runs"]) - len(differ)} of {len(result["runs"])} run(s) identical',
          file=sys.stderr)
    return 1 if differ else 0


if __name__ == '__main__':
    raise SystemExit(main())
