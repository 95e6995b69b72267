#!/usr/bin/env python3
"""
CPU per lockstep step of every thread of every node: where a node's time goes.

Runs one run of a scenario through the real graph (``scripts/run_graph.sh``, the ``graph``
command of a tree's install space), alternating the trees given with ``--tree LABEL=DIR`` round
by round, and samples ``/proc/<pid>/task/*/stat`` of every process of each node's process
group (the pid files the command writes) every ``--sample-s`` seconds; the last sample before a
thread ended is its CPU time. Threads are grouped by name: ``main`` (the node's Python thread
that runs the executor), ``python`` (other threads of the interpreter, e.g. the controller's
critical-inputs thread), and Fast DDS's threads by their name without the port or number
(``dds.udp``, ``dds.shm``, ``dds.ev``, ...). CPU time is user + system, in microseconds per
lockstep step (10 ms clock ticks: read differences of tens of us per step, not single ones).

    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python bench/thread_cpu.py
        --tree base=/tmp/base --tree new=. --repeat 2

Every tree must be built (``colcon build`` into its ``.colcon/install``).
"""

import argparse
import collections
import json
import os
import pathlib
import re
import statistics
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
NODES = ('controller', 'robot_sim', 'error_logger', 'trajectory')
TICK_S = 1.0 / os.sysconf('SC_CLK_TCK')


def _tree(text: str) -> tuple[str, pathlib.Path]:
    label, _, path = text.partition('=')
    if not label or not path:
        raise argparse.ArgumentTypeError(f'--tree {text!r}: expected LABEL=DIR')
    return label, pathlib.Path(path).resolve()


def group_members(pgid: int) -> list[int]:
    """Return the pids of a process group (from /proc/<pid>/stat)."""
    members = []
    for entry in pathlib.Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:  # fields after the name: state, ppid, pgrp, ...
            members.append(int(entry.name))
    return members


def thread_times(pid: int) -> dict[int, tuple[str, float]]:
    """Return tid -> (thread group name, user + system CPU s) for one process."""
    out = {}
    try:
        process_name = pathlib.Path(f'/proc/{pid}/comm').read_text().strip()
    except OSError:
        return out
    for task in pathlib.Path(f'/proc/{pid}/task').glob('*'):
        try:
            comm = (task / 'comm').read_text().strip()
            fields = (task / 'stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        tid = int(task.name)
        if tid == pid:
            group = 'main'
        elif comm.startswith('dds.'):
            group = re.sub(r'[.\d]+$', '', comm)
        else:  # threads of the interpreter keep the process name (Python does not set one)
            group = 'python' if comm == process_name else comm
        out[tid] = (group, (int(fields[11]) + int(fields[12])) * TICK_S)
    return out


def measure(tree: pathlib.Path, scenario: str, run: str, sample_s: float, out: pathlib.Path,
            env: dict) -> dict:
    """Run one graph run of a tree; return its steps and CPU per thread group per node."""
    setup = tree / '.colcon' / 'install' / 'setup.bash'
    command = (f'source {setup} && exec {tree}/scripts/run_graph.sh {scenario} --runs {run} '
               f'--out {out}')
    process = subprocess.Popen(['bash', '-c', command], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    logs = out / 'logs' / run
    seen: dict[str, dict[int, tuple[str, float]]] = {node: {} for node in NODES}
    while process.poll() is None:
        for node in NODES:
            pid_file = logs / f'{node}.pid'
            try:
                pgid = int(pid_file.read_text())
            except (OSError, ValueError):
                continue
            for pid in group_members(pgid):
                seen[node].update({(pid, tid): value
                                   for tid, value in thread_times(pid).items()})
        time.sleep(sample_s)
    output = process.stdout.read()
    match = re.search(rf'{run}: .* -- (\d+) of (\d+) steps \(complete\)', output)
    if process.returncode != 0 or match is None:
        sys.exit(f'graph run failed (exit {process.returncode}):\n{output}')
    steps = int(match.group(1))
    cpu = {}
    for node, threads in seen.items():
        groups: dict[str, float] = collections.defaultdict(float)
        for group, seconds in threads.values():
            groups[group] += seconds
        cpu[node] = {group: seconds * 1e6 / steps for group, seconds in sorted(groups.items())}
    return {'steps': steps, 'cpu_us_per_step': cpu}


def main() -> int:
    """Alternate the trees, print the medians per node and thread group."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--tree', type=_tree, action='append', required=True)
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--scenario', default=str(REPO / 'config' / 'paper_experiment.yaml'))
    parser.add_argument('--run', default='nurbs_realistic')
    parser.add_argument('--sample-s', type=float, default=0.2)
    parser.add_argument('--domain-id', type=int, default=63)
    parser.add_argument('--json', type=pathlib.Path)
    args = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(args.domain_id))
    print(f'nproc {os.cpu_count()}, load average {" ".join(map(str, os.getloadavg()))}')
    results: dict[str, list[dict]] = collections.defaultdict(list)
    with tempfile.TemporaryDirectory(prefix='thread_cpu_') as scratch:
        for round_index in range(args.repeat):
            for label, tree in args.tree:
                out = pathlib.Path(scratch) / f'{label}_{round_index}'
                result = measure(tree, args.scenario, args.run, args.sample_s, out, env)
                results[label].append(result)
                total = {n: round(sum(g.values())) for n, g in
                         result['cpu_us_per_step'].items()}
                print(f'{label} round {round_index + 1}: {total} us per step', flush=True)
    print(f'load average at the end {" ".join(map(str, os.getloadavg()))}; medians of '
          f'{args.repeat} runs, CPU us per lockstep step')
    for label, runs in results.items():
        for node in NODES:
            groups = sorted({g for r in runs for g in r['cpu_us_per_step'][node]})
            medians = {g: statistics.median(r['cpu_us_per_step'][node].get(g, 0.0)
                                            for r in runs) for g in groups}
            total = statistics.median(sum(r['cpu_us_per_step'][node].values()) for r in runs)
            parts = ', '.join(f'{g} {v:.0f}' for g, v in medians.items() if v >= 1.0)
            print(f'{label:>8} {node:<13} {total:6.0f}  ({parts})')
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
