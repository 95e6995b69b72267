#!/usr/bin/env python3
"""
Graph benchmark: wall time per run outside the lockstep, the supervisor against a baseline.

A script, not a test (see bench/README.md). It runs the same runs of a scenario through the
graph once per *variant*, the variants alternating within each round, and reports for each:
per run the wall time it took, robot_sim's lockstep (first command to last step) and the rest
("overhead"), their median, quartiles and range, the total wall time, the lockstep's
real-time factor and ``uptime``'s load averages before and after. Variants:

- ``lockstep``, ``end``, ``never``: ``graph --prepare <variant>`` (sr4c_contour/supervisor);
  their numbers are what the command writes to ``OUT/graph_timing.json``: a run's slot is the
  wall time from the previous run's lockstep end to its own, its overhead the slot minus the
  lockstep;
- ``shell``: ``scripts/run_graph.sh`` of ``--baseline-commit`` (the shell supervisor this
  package had before, default e09ef6c), taken from git and run against the same install. Its
  per-run overhead is the wall time between two of its ``run R: N steps`` lines, as this
  script saw them, minus the lockstep it prints; for the last run (analyze follows, which
  prints nothing before it has read every bag) the wall time it prints for the run itself,
  which leaves out its bag check (about 2.6 s on a quiet machine).

Every variant runs the same installed executables (``.colcon/install`` of this checkout; build
it first, e.g. ``scripts/bootstrap.sh``), with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the
domains ``--domain-id`` and the next one.

    RUNS=nurbs_realistic,nurbs_ideal,quintic_spline_realistic,nurbs_realistic_ff
    .venv/bin/python bench/graph_overhead.py --runs $RUNS --rounds 2 --json /tmp/overhead.json
    .venv/bin/python bench/graph_overhead.py --variants lockstep   # the 26 runs, once
"""

import argparse
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / '.colcon' / 'install'
GRAPH = INSTALL / 'sr4c_contour' / 'lib' / 'sr4c_contour' / 'graph'
SCENARIO = ROOT / 'config' / 'paper_experiment.yaml'
VARIANTS = ('lockstep', 'end', 'never', 'shell')
SHELL_START = re.compile(r'^\[run_graph\] run (\S+): \d+ steps, ')
SHELL_LOCKSTEP = re.compile(r'^\[run_graph\] run (\S+): [0-9.]+ s of sim time in ([0-9.]+) s '
                            r'of lockstep .*; ([0-9.]+) s in all with start-up')


def uptime() -> str:
    """Return ``uptime``'s line."""
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()


def quartiles(values: list[float]) -> dict:
    """Return n, median, quartiles and range of a series."""
    ordered = sorted(values)
    q1, _, q3 = (statistics.quantiles(ordered, n=4, method='inclusive') if len(ordered) > 1
                 else (ordered[0],) * 3)
    return {'n': len(ordered), 'median': statistics.median(ordered), 'q1': q1, 'q3': q3,
            'low': ordered[0], 'high': ordered[-1]}


def environment(domain_id: int) -> dict:
    """Return the environment of the command: the install sourced, the domain set."""
    setup = INSTALL / 'setup.bash'
    dumped = subprocess.run(['bash', '-c', f'source "{setup}" && env -0'], capture_output=True,
                            check=True).stdout
    env = dict(item.split('=', 1) for item in dumped.decode().split('\0') if '=' in item)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1', RUN_GRAPH_PROGRESS_S='1000')
    return env


def run_command(command: list[str], env: dict, log: pathlib.Path) -> tuple[int, list]:
    """Run a command; return its exit code and its output lines with their arrival times."""
    lines = []
    with open(log, 'w') as stream:
        process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True, start_new_session=True)
        for line in process.stdout:
            lines.append((time.monotonic(), line.rstrip('\n')))
            stream.write(line)
        code = process.wait()
    return code, lines


def graph_variant(variant: str, runs: str, out: pathlib.Path, env: dict) -> dict:
    """Run ``graph --prepare variant``; return its timing file's numbers."""
    command = [str(GRAPH), str(SCENARIO), '--out', str(out), '--prepare', variant]
    if runs:
        command += ['--runs', runs]
    started = time.monotonic()
    code, _ = run_command(command, env, out.with_suffix('.log'))
    wall_s = time.monotonic() - started
    timing = json.loads((out / 'graph_timing.json').read_text())
    return {'exit_code': code, 'wall_s': wall_s, 'lockstep_s': timing['lockstep_s'],
            'analyze_s': timing['analyze_s'], 'sim_s': timing['sim_s'],
            'runs': [{'run': r['run'], 'lockstep_s': r['lockstep_s'], 'slot_s': r['slot_s'],
                      'overhead_s': r['overhead_s']} for r in timing['runs']]}


def shell_variant(commit: str, runs: str, out: pathlib.Path, env: dict,
                  tmp: pathlib.Path) -> dict:
    """Run the shell supervisor of a commit; return its per-run numbers as seen here."""
    script = tmp / 'scripts' / 'run_graph.sh'
    script.parent.mkdir(parents=True, exist_ok=True)
    script.write_bytes(subprocess.run(['git', '-C', str(ROOT), 'show',
                                       f'{commit}:scripts/run_graph.sh'],
                                      capture_output=True, check=True).stdout)
    script.chmod(0o755)
    command = [str(script), str(SCENARIO), '--out', str(out)] + (['--runs', runs] if runs
                                                                 else [])
    started = time.monotonic()
    code, lines = run_command(command, env, out.with_suffix('.log'))
    wall_s = time.monotonic() - started
    starts, lockstep, own_wall = [], {}, {}
    for t, line in lines:
        if SHELL_START.match(line):
            starts.append((t, SHELL_START.match(line).group(1)))
        elif SHELL_LOCKSTEP.match(line):
            match = SHELL_LOCKSTEP.match(line)
            lockstep[match.group(1)] = float(match.group(2))
            own_wall[match.group(1)] = float(match.group(3))
    per_run = []
    for index, (t, name) in enumerate(starts):
        slot = starts[index + 1][0] - t if index + 1 < len(starts) else own_wall.get(name, 0.0)
        per_run.append({'run': name, 'lockstep_s': lockstep.get(name, 0.0), 'slot_s': slot,
                        'overhead_s': slot - lockstep.get(name, 0.0)})
    return {'exit_code': code, 'wall_s': wall_s, 'lockstep_s': sum(lockstep.values()),
            'analyze_s': None, 'sim_s': None, 'runs': per_run}


def summary(name: str, results: list[dict]) -> dict:
    """Return the medians of a variant over its rounds."""
    overheads = [r['overhead_s'] for result in results for r in result['runs']]
    lockstep = [result['lockstep_s'] for result in results]
    return {'variant': name, 'rounds': len(results),
            'exit_codes': [result['exit_code'] for result in results],
            'overhead_per_run_s': quartiles(overheads) if overheads else None,
            'wall_s': [result['wall_s'] for result in results], 'lockstep_s': lockstep}


def main(argv=None) -> int:
    """Run the variants, print and optionally save the numbers."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', default='', help='runs of the scenario (default: all 26)')
    parser.add_argument('--variants', default='lockstep,end,shell',
                        help=f'comma-separated, of {", ".join(VARIANTS)}')
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--baseline-commit', default='e09ef6c')
    parser.add_argument('--domain-id', type=int, default=int(os.environ.get('ROS_DOMAIN_ID',
                                                                            '21')))
    parser.add_argument('--json', help='write the results here')
    parser.add_argument('--keep', help='keep every output directory and log here')
    args = parser.parse_args(argv)
    variants = [v for v in args.variants.split(',') if v]
    unknown = set(variants) - set(VARIANTS)
    if unknown or not GRAPH.exists():
        print(f'unknown variants {unknown}' if unknown else f'no {GRAPH}: build first',
              file=sys.stderr)
        return 2
    env = environment(args.domain_id)
    results: dict[str, list] = {v: [] for v in variants}
    loads = {'before': uptime()}
    with tempfile.TemporaryDirectory(prefix='graph_overhead_') as tmp:
        tmp = pathlib.Path(args.keep or tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        for round_ in range(args.rounds):
            order = variants if round_ % 2 == 0 else variants[::-1]
            for variant in order:
                out = tmp / f'{variant}_{round_}'
                print(f'[bench] round {round_ + 1}, {variant}: {uptime()}', flush=True)
                if variant == 'shell':
                    result = shell_variant(args.baseline_commit, args.runs, out, env, tmp)
                else:
                    result = graph_variant(variant, args.runs, out, env)
                results[variant].append(result)
                per_run = quartiles([r['overhead_s'] for r in result['runs']])
                print(f'[bench]   exit {result["exit_code"]}, wall {result["wall_s"]:.1f} s, '
                      f'lockstep {result["lockstep_s"]:.1f} s, overhead per run median '
                      f'{per_run["median"]:.2f} s (quartiles {per_run["q1"]:.2f}-'
                      f'{per_run["q3"]:.2f}, range {per_run["low"]:.2f}-{per_run["high"]:.2f}, '
                      f'{per_run["n"]} runs)', flush=True)
    loads['after'] = uptime()
    report = {'runs': args.runs or 'all', 'load': loads,
              'summary': [summary(v, results[v]) for v in variants], 'results': results}
    for item in report['summary']:
        o = item['overhead_per_run_s']
        print(f'[bench] {item["variant"]:>8}: overhead per run median {o["median"]:.2f} s '
              f'(quartiles {o["q1"]:.2f}-{o["q3"]:.2f}, range {o["low"]:.2f}-{o["high"]:.2f}, '
              f'{o["n"]} runs); wall {", ".join(f"{w:.0f}" for w in item["wall_s"])} s; '
              f'lockstep {", ".join(f"{w:.0f}" for w in item["lockstep_s"])} s')
    print(f'[bench] load before: {loads["before"]}\n[bench] load after:  {loads["after"]}')
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
