#!/usr/bin/env python3
"""
Shutdown stress: start a node, feed it, SIGINT it at a random moment, time its exit; repeat.

A diagnostic script, not a test (issue 25, item 8: a trajectory node once did not exit 15 s
after SIGINT). Each round starts the installed executable (``--node``, default trajectory)
with a short run's parameter file in its own process group, while this process publishes
``/clock`` at ``--clock-hz`` on a private context (the step ticks the trajectory node follows;
every node of the graph subscribes to it), waits a random 0.5-3 s after the node's
"spinning" line, sends SIGINT, and measures how long the node takes to exit. A node still
running ``--hang-s`` after SIGINT gets SIGUSR1 (every executable registers faulthandler on it:
its Python stacks go to its log) and then SIGKILL; its log is kept and named. The report: exit
times after SIGINT (median, p99, max), exit codes, and the hangs.

    .venv/bin/python bench/shutdown_stress.py --rounds 100 --domain-id 29
"""

import argparse
import os
import pathlib
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sr4c_contour.analysis.experiment_cli import main as experiment_main
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import clock_msg

ROOT = pathlib.Path(__file__).resolve().parents[1]
LIB = ROOT / '.colcon' / 'install' / 'sr4c_contour' / 'lib' / 'sr4c_contour'
SCENARIO = ROOT / 'config' / 'paper_experiment.yaml'


def main(argv=None) -> int:
    """Run the rounds and print the report."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--node', default='trajectory')
    parser.add_argument('--rounds', type=int, default=50)
    parser.add_argument('--clock-hz', type=float, default=500.0)
    parser.add_argument('--hang-s', type=float, default=10.0)
    parser.add_argument('--domain-id', type=int, default=29)
    parser.add_argument('--keep', default='/tmp/shutdown_stress', help='logs of hung rounds')
    args = parser.parse_args(argv)
    os.environ.update(ROS_DOMAIN_ID=str(args.domain_id),
                      ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    keep = pathlib.Path(args.keep)
    keep.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix='shutdown_stress_'))
    params = tmp / 'run.yaml'
    experiment_main([str(SCENARIO), '--emit-ros-params', 'nurbs_realistic', str(params)])
    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id)
    node = rclpy.create_node('shutdown_stress_clock', context=context)
    clock = node.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    exit_s, codes, hangs = [], {}, []
    rng = random.Random(1)
    k = 0
    try:
        for round_ in range(args.rounds):
            log = tmp / f'{args.node}_{round_}.log'
            extra = ['-p', f'bag_path:={tmp / f"bag_{round_}"}'] \
                if args.node == 'error_logger' else []
            with open(log, 'wb') as stream:
                process = subprocess.Popen(
                    [str(LIB / args.node), '--ros-args', '--params-file', str(params),
                     '-p', 'use_sim_time:=true', *extra], stdout=stream,
                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                    start_new_session=True)
            while process.poll() is None and b'spinning' not in log.read_bytes():
                executor.spin_once(timeout_sec=0.01)
            until = time.monotonic() + rng.uniform(0.5, 3.0)
            period = 1.0 / args.clock_hz
            while time.monotonic() < until and process.poll() is None:
                clock.publish(clock_msg(k * 1_000_000))
                k += 1
                time.sleep(period)
            sent = time.monotonic()
            os.killpg(process.pid, signal.SIGINT)
            while process.poll() is None and time.monotonic() - sent < args.hang_s:
                clock.publish(clock_msg(k * 1_000_000))  # the clock goes on meanwhile
                k += 1
                time.sleep(period)
            if process.poll() is None:
                os.kill(process.pid, signal.SIGUSR1)
                time.sleep(1.0)
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                kept = keep / log.name
                kept.write_bytes(log.read_bytes())
                hangs.append(str(kept))
                print(f'[stress] round {round_}: HUNG after SIGINT; stacks in {kept}',
                      flush=True)
            else:
                exit_s.append(time.monotonic() - sent)
            codes[process.returncode] = codes.get(process.returncode, 0) + 1
            log.unlink(missing_ok=True)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    ordered = sorted(exit_s)
    if ordered:
        p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
        print(f'[stress] {args.node}: {args.rounds} rounds, exit after SIGINT median '
              f'{statistics.median(ordered):.3f} s, p99 {p99:.3f} s, max {ordered[-1]:.3f} s; '
              f'exit codes {codes}; {len(hangs)} hung: {hangs}')
    print(f'[stress] {subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}')
    return 1 if hangs else 0


if __name__ == '__main__':
    sys.exit(main())
