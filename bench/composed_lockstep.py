#!/usr/bin/env python3
"""
The lockstep run with all four nodes in one process: what rclpy's message path costs alone.

A script, not a test (see bench/README.md). It creates the error_logger, trajectory, robot_sim
and controller nodes (the same classes the executables run, with the parameter file of
``experiment --emit-ros-params RUN``) in one process, adds them to one EventsExecutor and spins
until robot_sim has stepped the whole run. The nodes still talk over DDS topics (Fast DDS
delivers between the nodes of one participant inside the process: no shared memory, no other
process to wake), so what one step costs here is the control step, the plant step and rclpy's
publish, take and dispatch of each message, on one core. Compared with the four-process graph
of ``bench/benchmark_graph.py`` it tells how much of the graph's cost is the transport between
processes and how much the message path in Python that every node pays anyway.

It reports robot_sim's real-time factor (first command to last step), the process CPU time per
step, and whether the bag has every step (``record_from_bag``, as ``analyze``).

Usage: ``bench/composed_lockstep.py [--run RUN] [--repeat R] [--json FILE]``. It needs the
package built into ``.colcon/install`` (or a sourced workspace). Environment:
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is forced; ROS_DOMAIN_ID 89 unless ``--domain-id``.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

BENCH = pathlib.Path(__file__).resolve().parent
if str(BENCH) not in sys.path:
    sys.path.insert(0, str(BENCH))

DRAIN_S = 2.0
"""After the last step, how long the executor keeps handling what is queued (s)."""


def _child(params_file: str, bag: str) -> dict:
    """Run the four nodes in this process; return robot_sim's summary and the CPU time."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sr4c_contour.nodes.controller import ControllerNode
    from sr4c_contour.nodes.error_logger import ErrorLogger
    from sr4c_contour.nodes.robot_sim import RobotSim
    from sr4c_contour.nodes.trajectory import TrajectoryNode

    rclpy.init(args=['--ros-args', '--params-file', params_file])
    sim_time = [Parameter('use_sim_time', value=True)]
    logger = ErrorLogger(parameter_overrides=sim_time + [Parameter('bag_path', value=bag)])
    trajectory = TrajectoryNode(parameter_overrides=sim_time)
    robot = RobotSim(parameter_overrides=[
        Parameter('use_sim_time', value=False), Parameter('exit_when_done', value=False),
        Parameter('mode', value='lockstep')])
    controller = ControllerNode(parameter_overrides=sim_time + [
        Parameter('min_error_subscribers', value=1)])
    nodes = (logger, trajectory, robot, controller)
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    cpu0 = time.process_time()
    try:
        while not robot.done:
            executor.spin_once(timeout_sec=0.1)
        cpu_s = time.process_time() - cpu0
        deadline = time.monotonic() + DRAIN_S
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        summary = robot.summary()
        logger.on_shutdown()
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return {'summary': summary, 'cpu_s': cpu_s}


def _parse_rtf(summary: str) -> float:
    return float(summary.rsplit('real-time factor', 1)[1].split()[0])


def main(argv=None) -> int:
    """Run the composed lockstep --repeat times and print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--run', default='nurbs_realistic')
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--domain-id', type=int, default=89)
    parser.add_argument('--json', type=pathlib.Path)
    parser.add_argument('--child', nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print('RESULT ' + json.dumps(_child(*args.child), default=str), flush=True)
        return 0

    import benchmark_graph

    print(f'nproc {os.cpu_count()}, load average {" ".join(map(str, os.getloadavg()))}, '
          f'run {args.run}, {args.repeat} runs')
    runs = []
    with tempfile.TemporaryDirectory(prefix='sr4c_composed_') as tmp:
        tmp = pathlib.Path(tmp)
        env, exe_dir = benchmark_graph.graph_env(args.domain_id, tmp / 'log')
        params_file = tmp / 'params.yaml'
        params = benchmark_graph.emit_params(env, exe_dir, args.run, params_file)
        n_steps, _ = benchmark_graph.run_steps(params)
        for index in range(args.repeat):
            bag = tmp / f'bag_{index}'
            done = subprocess.run(
                [sys.executable, __file__, '--child', str(params_file), str(bag)], env=env,
                capture_output=True, text=True, check=False)
            lines = [ln for ln in done.stdout.splitlines() if ln.startswith('RESULT ')]
            if done.returncode != 0 or not lines:
                print(done.stdout[-2000:] + done.stderr[-2000:])
                raise SystemExit(f'composed run {index + 1} failed (exit {done.returncode})')
            result = json.loads(lines[-1][len('RESULT '):])
            result.update(rtf=_parse_rtf(result['summary']),
                          cpu_us_per_step=result['cpu_s'] * 1e6 / n_steps,
                          bag=benchmark_graph.check_bag(bag, n_steps))
            runs.append(result)
            complete = result['bag']['complete']
            print(f'  run {index + 1}: RTF {result["rtf"]:.3f}, CPU '
                  f'{result["cpu_us_per_step"]:.0f} us per step, bag '
                  f'{"complete" if complete else result["bag"]}')
    median = {key: statistics.median(r[key] for r in runs) for key in ('rtf', 'cpu_us_per_step')}
    print(f'median of {len(runs)}: RTF {median["rtf"]:.3f}, CPU {median["cpu_us_per_step"]:.0f} '
          f'us per step ({n_steps} steps); load average at the end '
          f'{" ".join(map(str, os.getloadavg()))}')
    if args.json:
        args.json.write_text(json.dumps({'median': median, 'runs': runs}, indent=1,
                                        default=str))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
