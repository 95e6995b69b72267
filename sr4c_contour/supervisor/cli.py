"""
``graph``: run a scenario through the real node graph, one run after the other, and analyse it.

    graph [SCENARIO] [--runs a,b] [--out DIR] [--prepare lockstep|end|never] [--domains A,B]
          [--stop-timeout S]

Every run is planned and checked before the first node starts (exit 2 for a bad argument,
scenario, run or path, or a bag directory that exists). Each run's four nodes (error_logger,
trajectory, robot_sim, controller) start together as separate processes, each in its own
process group (:mod:`~sr4c_contour.supervisor.runner` for the schedule), their logs in
``OUT/logs/RUN/<node>.log``, pids in ``OUT/logs/RUN/<node>.pid``, bags in ``OUT/bags/RUN``.
Finally ``analyze`` writes tables, JSON and figures into OUT and prints the tables;
``OUT/graph_timing.json`` keeps the wall time of every run.

Progress: while a run steps, a line every ``RUN_GRAPH_PROGRESS_S`` (10 s) of wall time; after
each run its lockstep against the wall time it took; at the end the sim time of all runs
against the total wall time, split into lockstep, analysis and the rest, and the wall time
per run outside the lockstep (median).

Environment: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (always); ROS_DOMAIN_ID, the first domain
(default: from the pid), the next one the second (``--domains`` chooses them); ROS_LOG_DIR
(default OUT/logs/ros); RUN_GRAPH_TIMEOUT_S a fixed per-run timeout.

Exit status: 0 when every run gave a result (robot_sim completed, every node of the run
behaved, the bag holds every step) and analyze succeeded; 1 when a run failed (the bags are
still closed and analysed) or analyze did; 2 for bad arguments; 130 / 143 when interrupted by
SIGINT / SIGTERM (every node it started is stopped first).
"""

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
from typing import Optional, Sequence

from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.supervisor.attempt import Limits
from sr4c_contour.supervisor.plan import plan_graph, write_parameter_files
from sr4c_contour.supervisor.processes import can_raise_priority, Launcher
from sr4c_contour.supervisor.runner import PREPARE, Runner, Schedule
from sr4c_contour.supervisor.timing import closing_line, PREFIX, spread
from sr4c_contour.supervisor.verdict import exit_code, EXIT_FAILED, EXIT_USAGE

USAGE = 'run_graph.sh [SCENARIO] [--runs a,b] [--out DIR]'
MAX_DOMAIN_ID = 232
"""The largest ROS_DOMAIN_ID Fast DDS maps to ports on Linux."""
EXECUTABLES = ('error_logger', 'trajectory', 'robot_sim', 'controller', 'analyze')


class UsageError(Sr4cError):
    """A bad command line (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UsageError(message)


def parse_arguments(argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the command line as ``run_graph.sh`` did.

    :param argv: the arguments without the program name.
    :return: the options (``scenario``, ``runs``, ``out``, ``prepare``, ``domains``,
        ``stop_timeout``).
    :raises UsageError: for an unknown option, a second scenario or a missing value.
    """
    parser = _Parser(prog='graph', description=__doc__.split('\n\n')[0], allow_abbrev=False)
    parser.add_argument('--runs', help='comma-separated run names (default: all)')
    parser.add_argument('--out', default='results/graph', help='output directory')
    parser.add_argument('--prepare', choices=PREPARE, default=None,
                        help="when the next run's nodes start (default: lockstep when the "
                        'priority of a process can be raised again, else end)')
    parser.add_argument('--domains', help='ROS domain ids of the runs in flight, e.g. 21,22 '
                        '(default: ROS_DOMAIN_ID and the next one)')
    parser.add_argument('--stop-timeout', type=float, default=15.0, metavar='S',
                        help='wall time a node has to exit after SIGINT (s)')
    for option in ('--runs', '--out', '--domains'):
        if option in argv[-1:]:
            what = 'a comma-separated list' if option != '--out' else 'a directory'
            raise UsageError(f'{option} needs {what}')
    args, rest = parser.parse_known_args(list(argv))
    scenarios = []
    for item in rest:
        if item.startswith('-'):
            raise UsageError(f"unknown option '{item}' (usage: {USAGE})")
        scenarios.append(item)
    if len(scenarios) > 1:
        raise UsageError(f"more than one scenario given: '{scenarios[0]}' and '{scenarios[1]}'")
    args.scenario = scenarios[0] if scenarios else None
    return args


def domain_ids(option: Optional[str], environment: Optional[str], pid: int,
               count: int) -> tuple[int, ...]:
    """
    Return the ROS domains of the slots.

    :param option: ``--domains`` (comma-separated), or None.
    :param environment: ``$ROS_DOMAIN_ID``, or None.
    :param pid: this process's pid (the default domain is ``pid % 90 + 5``, as before).
    :param count: how many slots are wanted (1 or 2) when ``--domains`` is not given.
    :return: the domain ids.
    :raises UsageError: for a value that is not a domain id (0 .. 232), or repeated ones.
    """
    try:
        if option:
            ids = tuple(int(item) for item in option.split(',') if item.strip())
        else:
            first = int(environment) if environment else pid % 90 + 5
            second = first + 1 if first < MAX_DOMAIN_ID else first - 1
            ids = (first, second)[:count]
    except ValueError:
        raise UsageError(f'ROS domain ids must be integers: {option or environment!r}') from None
    if not ids or any(not 0 <= i <= MAX_DOMAIN_ID for i in ids) or len(set(ids)) < len(ids):
        raise UsageError(f'ROS domain ids must be distinct integers in 0..{MAX_DOMAIN_ID}: '
                         f'{ids}')
    return ids


class Interrupt:
    """The first SIGINT/SIGTERM the supervisor received (the handler only records it)."""

    def __init__(self) -> None:
        """Install the handler for SIGINT and SIGTERM."""
        self.signum: Optional[int] = None
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._handler)

    def _handler(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            print(f'run_graph: {signal.Signals(signum).name} received, stopping the nodes',
                  file=sys.stderr, flush=True)

    def __call__(self) -> Optional[int]:
        """Return the signal received, or None."""
        return self.signum


def say(text: str, error: bool = False) -> None:
    """
    Print one line to stdout (stderr for an error), flushed.

    :param text: the line.
    :param error: print it to stderr.
    """
    print(text, file=sys.stderr if error else sys.stdout, flush=True)


def analyze(launcher: Launcher, bags: list[pathlib.Path], out: pathlib.Path, env: dict,
            interrupt: Interrupt) -> Optional[int]:
    """
    Run ``analyze`` on the bags (its own process group; an interrupt is passed on).

    :param launcher: how executables start.
    :param bags: the bag directories.
    :param out: the output directory.
    :param env: its environment.
    :param interrupt: the supervisor's interrupt flag.
    :return: its exit status, or None when the supervisor was interrupted meanwhile.
    """
    process = subprocess.Popen(launcher.command('analyze') + [str(b) for b in bags] +
                               ['--out', str(out)], env=env, start_new_session=True)
    while process.poll() is None:
        if interrupt() is not None:
            os.killpg(process.pid, signal.SIGINT)
            process.wait()
            return None
        time.sleep(0.05)
    return process.returncode


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run a scenario through the graph (see the module docstring).

    :param argv: the arguments without the program name; None for sys.argv.
    :return: the exit status.
    """
    started = time.monotonic()
    interrupt = Interrupt()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parse_arguments(argv)
        launcher = Launcher.from_environment()
        if not launcher.wrapped:
            for name in EXECUTABLES:
                launcher.executable(name)
        out = pathlib.Path(args.out)
        plan = plan_graph(args.scenario, args.runs, out,
                          float(os.environ['RUN_GRAPH_TIMEOUT_S'])
                          if os.environ.get('RUN_GRAPH_TIMEOUT_S') else None)
        prepare = args.prepare or 'lockstep'
        if prepare == 'lockstep' and not can_raise_priority():
            say(f'{PREFIX} the priority of a process cannot be raised again here (no '
                'CAP_SYS_NICE, RLIMIT_NICE 0): the next run starts when a lockstep ends')
            prepare = 'end'
        slots = 1 if prepare == 'never' or len(plan.runs) == 1 else 2
        domains = domain_ids(args.domains, os.environ.get('ROS_DOMAIN_ID'), os.getpid(), slots)
    except Sr4cError as error:
        say(f'run_graph: {error}', error=True)
        return EXIT_USAGE
    if interrupt() is not None:
        return 128 + interrupt()
    plan.out.mkdir(parents=True, exist_ok=True)
    write_parameter_files(plan)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.setdefault('ROS_LOG_DIR', str(plan.out / 'logs' / 'ros'))
    pathlib.Path(env['ROS_LOG_DIR']).mkdir(parents=True, exist_ok=True)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # the supervisor's own nodes
    progress_s = float(os.environ.get('RUN_GRAPH_PROGRESS_S') or 10.0)
    schedule = Schedule(prepare, domains, progress_s)
    limits = Limits(stop_timeout_s=args.stop_timeout)
    load = os.getloadavg()
    runner = Runner(plan, schedule, launcher, env, limits, say, interrupt)
    try:
        signum = runner.run()
    finally:
        runner.close()
    if signum is not None:
        return 128 + signum
    bags = [run.bag for run in plan.runs if (run.bag / 'metadata.yaml').is_file()]
    analyze_start = time.monotonic()
    if not bags:
        say('run_graph: no bag was written', error=True)
        return EXIT_FAILED
    status = analyze(launcher, bags, plan.out, env, interrupt)
    if status is None:
        return 128 + interrupt()
    end = time.monotonic()
    lockstep_s = sum(t.lockstep_s for t in runner.timings)
    say(closing_line(len(plan.runs), runner.sim_s, end - started, lockstep_s,
                     end - analyze_start))
    if runner.timings:
        say(runner.overhead_line())
    write_timing(plan.out / 'graph_timing.json', runner, schedule, end - started, lockstep_s,
                 end - analyze_start, load)
    return exit_code(list(runner.verdicts.values()), status == 0)


def write_timing(path: pathlib.Path, runner: Runner, schedule: Schedule, wall_s: float,
                 lockstep_s: float, analyze_s: float, load_before: tuple) -> None:
    """
    Write the wall time of every run and of the command, for bench/graph_overhead.py.

    :param path: the JSON file.
    :param runner: the runner, after its runs.
    :param schedule: the schedule it ran.
    :param wall_s: wall time of the command (s).
    :param lockstep_s: of all lockstep (s).
    :param analyze_s: of the analysis (s).
    :param load_before: the load averages before the first run.
    """
    timings = runner.timings
    overhead = spread([t.overhead_s for t in timings]) if timings else None
    path.write_text(json.dumps({
        'prepare': schedule.prepare, 'domains': list(schedule.domains),
        'wall_s': wall_s, 'lockstep_s': lockstep_s, 'analyze_s': analyze_s,
        'sim_s': runner.sim_s, 'load_before': list(load_before),
        'load_after': list(os.getloadavg()),
        'overhead_s': overhead.__dict__ if overhead else None,
        'runs': [t.as_dict() for t in timings]}, indent=1) + '\n')


if __name__ == '__main__':
    sys.exit(main())
