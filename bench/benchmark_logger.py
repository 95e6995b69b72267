#!/usr/bin/env python3
"""
Recorder benchmark: CPU time per control step of error_logger, raw against deserialising.

A script, not a test (see bench/README.md). A feed node in this process publishes the per-step
message mix of a lockstep run (``/clock``, ``joint_states``, ``sim/true_joint_states``,
``setpoint``, ``joint_effort_command``, ``tracking_error``, ``contour_error_local``: seven
messages per step, built once with :mod:`sr4c_contour.ros.conversions` and published as
serialized bytes) at ``--rate`` steps per second of wall time (default 400: the lockstep graph's
pace on this machine, so each message arrives on its own as in the graph, not in bursts), to a
logger process started as run_graph.sh starts it. The logger's CPU time (user + system, from
``/proc``) is read between the first and the last step it reported recorded; divided by the
steps, that is its CPU per step. Variants (``--variants``, alternating, ``--repeat`` times each;
medians):

- ``raw``: the shipped ``error_logger`` executable: ``raw=True`` subscriptions, the CDR bytes go
  straight into the MCAP chunk (what rosbag2 does) through ``McapBagWriter``'s one-pack append,
  stamped from the rcl clock reading.
- ``raw-rosbags``: the same with each message written by rosbags' ``Writer.write`` and stamped
  with ``Clock.now()`` (the logger before the append path; same bytes in the bag).
- ``typed``: ``raw-rosbags`` with typed subscriptions: rclpy deserialises every message into a
  Python object and ``serialize_message`` turns it back into bytes for the writer, what a
  recorder without raw subscriptions costs.

The last two are subclasses of the node in this file, started with ``--child``.

Every run is checked lossless: the closed bag holds every message published.

Usage: ``bench/benchmark_logger.py [--steps N] [--rate HZ] [--repeat N] [--variants raw typed]
[--json FILE]``. The package must be built (``colcon build`` into ``.colcon/install``, or a
sourced workspace).
"""

import argparse
import json
import math
import os
import pathlib
import shutil
import sys
import tempfile
import time
from typing import Optional

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

REPO = pathlib.Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'bench'):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from benchmark_graph import BenchError, cpu_s, graph_env, NodeProcess, Probe  # noqa: E402
import numpy as np  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sr4c_contour.ros import qos, topics  # noqa: E402
from sr4c_contour.ros.conversions import (joint_state_msg, setpoint_msg,  # noqa: E402
                                          time_from_ns, vector3_stamped)
from sr4c_contour.ros.topics import JOINT_NAMES, LOCAL_TASK_FRAME  # noqa: E402
import yaml  # noqa: E402

DEFAULT_DOMAIN_ID = 87
VARIANTS = ('raw', 'raw-rosbags', 'typed')
STEP_TOPICS = (topics.CLOCK, topics.JOINT_STATES, topics.TRUE_JOINT_STATES, topics.SETPOINT,
               topics.JOINT_EFFORT_COMMAND, topics.TRACKING_ERROR, topics.CONTOUR_ERROR_LOCAL)
GATE_TIMEOUT_S = 30.0
DRAIN_TIMEOUT_S = 60.0
WINDOW_STEPS = 500
"""Most steps the feed runs ahead of what the logger reported recorded (far below the depths)."""


def run_child(variant: str, ros_args: list[str]) -> int:
    """
    Run the logger variant that is not an installed executable (in the child process).

    :param variant: 'raw-rosbags' or 'typed'.
    :param ros_args: the node's command line.
    :return: its exit code.
    """
    from sr4c_contour.nodes.error_logger import ErrorLogger
    from sr4c_contour.ros.node_main import run_node
    from sr4c_contour.ros.topics import message_class

    class RosbagsWriteLogger(ErrorLogger):
        """error_logger writing through rosbags' Writer.write, stamped with Clock.now()."""

        def _write(self, index, data):
            if self._writer is None:
                self._after_close += 1
                return
            if not isinstance(data, bytes):
                data = serialize_message(data)
            now_ns = self.get_clock().now().nanoseconds
            stamp_ns = now_ns if now_ns > self._last_ns else self._last_ns + 1
            self._last_ns = stamp_ns
            self._writer._writer.write(self._connections[index], stamp_ns, data)
            self._counts[index] += 1

    class TypedLogger(RosbagsWriteLogger):
        """The same with typed subscriptions: deserialise, then serialise for the writer."""

        def _subscribe(self, index, spec):
            record_qos = qos.RECORD_LATCHED_QOS if spec.latched else qos.RECORD_QOS
            return self.create_subscription(message_class(spec.msgtype), spec.name,
                                            lambda msg: self._on_message(index, msg),
                                            record_qos)

    classes = {'raw-rosbags': RosbagsWriteLogger, 'typed': TypedLogger}
    if variant not in classes:
        raise SystemExit(f'unknown child variant {variant!r}')
    return run_node(classes[variant], ros_args)


def step_messages(n: int) -> list[list[bytes]]:
    """Return n steps of serialized messages in STEP_TOPICS order (clock excluded: generated)."""
    rng = np.random.default_rng(1)
    steps = []
    for k in range(n):
        stamp = k * 1_000_000
        q = rng.uniform(-3.0, 3.0, 6)
        p, v, a = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        steps.append([serialize_message(m) for m in (
            joint_state_msg(JOINT_NAMES, q, stamp=stamp),
            joint_state_msg(JOINT_NAMES, q, rng.normal(size=6), rng.normal(size=6), stamp=stamp),
            setpoint_msg(p, v, a, k / n, 0.1, 0.0, stamp=stamp),
            joint_state_msg(JOINT_NAMES, effort=rng.normal(size=6), stamp=stamp),
            vector3_stamped(rng.normal(size=3) * 1e-5, stamp=stamp, frame_id='base_link'),
            vector3_stamped(rng.normal(size=3) * 1e-5, stamp=stamp, frame_id=LOCAL_TASK_FRAME))])
    return steps


def _count(values: dict, key: str) -> int:
    try:
        return int(values.get(key, '0'))
    except ValueError:
        return 0


def run_variant(variant: str, args, env: dict, exe_dir: pathlib.Path, out: pathlib.Path,
                probe: Probe, steps: list[list[bytes]]) -> dict:
    """
    Feed one logger process and measure its CPU per step.

    :return: cpu_us_per_step, steps, lossless, rate reached.
    """
    from sr4c_contour.ros.topics import message_class
    bag = out / f'bag_{variant}'
    ros_args = ['--ros-args', '-p', 'use_sim_time:=true', '-p', f'bag_path:={bag}',
                '-p', 'diagnostics_period_s:=0.1',
                '-p', f'topics:=[{", ".join(STEP_TOPICS)}]']
    cmd = [str(exe_dir / 'error_logger')] if variant == 'raw' else \
        [sys.executable, __file__, '--child', variant, '--']
    logger = NodeProcess(f'logger_{variant}', cmd + ros_args, env, out / f'{variant}.log')
    node = probe.node
    pubs = [node.create_publisher(message_class(topics.topic_spec(t).msgtype), t,
                                  qos.RECORD_QOS) for t in STEP_TOPICS]
    names = ['/' + t.lstrip('/') for t in STEP_TOPICS]
    try:
        deadline = time.monotonic() + GATE_TIMEOUT_S
        while not all(p.get_subscription_count() >= 1 for p in pubs):
            if not logger.alive() or time.monotonic() > deadline:
                raise BenchError(f'the logger did not match:\n{logger.text()[-2000:]}')
            probe.spin(0.05)
        probe.forget()
        period_s = 1.0 / args.rate
        n_source = len(steps)
        marks: list[tuple[int, float]] = []  # (steps recorded, logger CPU s)
        recorded = 0
        start = time.monotonic()
        for k in range(args.steps):
            due = start + k * period_s
            while True:
                probe.spin(0.0)
                counts = probe.find(': recorder')
                seen = min(_count(counts, n) for n in names)
                if seen != recorded:
                    recorded = seen
                    marks.append((recorded, cpu_s(logger.pid)))
                wait = due - time.monotonic()
                if wait <= 0 and k - recorded < WINDOW_STEPS:
                    break
                if not logger.alive():
                    raise BenchError(f'the logger exited:\n{logger.text()[-2000:]}')
                if wait > 0.002:
                    time.sleep(min(wait - 0.001, 0.01))
            msg = Clock()
            msg.clock = time_from_ns(k * 1_000_000)
            pubs[0].publish(serialize_message(msg))
            for pub, data in zip(pubs[1:], steps[k % n_source]):
                pub.publish(data)
        feed_s = time.monotonic() - start
        deadline = time.monotonic() + DRAIN_TIMEOUT_S
        while recorded < args.steps and time.monotonic() < deadline:
            probe.spin(0.02)
            seen = min(_count(probe.find(': recorder'), n) for n in names)
            if seen != recorded:
                recorded = seen
                marks.append((recorded, cpu_s(logger.pid)))
    finally:
        code = logger.stop(60.0)
        for pub in pubs:
            node.destroy_publisher(pub)
    # from the first report after a tenth of the steps (start-up and discovery excluded) to
    # the last one
    later = [m for m in marks if m[0] >= args.steps // 10]
    (k0, c0), (k1, c1) = later[0], later[-1]
    in_bag = {}
    metadata = bag / 'metadata.yaml'
    if metadata.is_file():
        info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
        in_bag = {t['topic_metadata']['name']: t['message_count']
                  for t in info['topics_with_message_count']}
    shutil.rmtree(bag, ignore_errors=True)
    return {'variant': variant, 'cpu_us_per_step': (c1 - c0) / (k1 - k0) * 1e6,
            'measured_steps': k1 - k0, 'steps_per_s': args.steps / feed_s, 'exit_code': code,
            'lossless': code == 0 and all(in_bag.get(n) == args.steps for n in names)}


def main(argv: Optional[list[str]] = None) -> int:
    """
    Run the benchmark.

    :param argv: command line without the program name.
    :return: exit code.
    """
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--child']:
        return run_child(argv[1], argv[3:])
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=6000, help='steps per run')
    parser.add_argument('--rate', type=float, default=400.0, help='steps per second of wall time')
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument('--domain-id', type=int, default=DEFAULT_DOMAIN_ID)
    parser.add_argument('--json', help='write the results here')
    args = parser.parse_args(argv)
    out = pathlib.Path(tempfile.mkdtemp(prefix='bench_logger_'))
    env, exe_dir = graph_env(args.domain_id, out / 'ros_log')
    os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    probe = Probe()
    steps = step_messages(1000)
    runs = []
    try:
        for repeat in range(args.repeat):
            for variant in args.variants:
                result = run_variant(variant, args, env, exe_dir, out, probe, steps)
                result['load_avg_1min'] = os.getloadavg()[0]
                runs.append(result)
                print(f'{variant:>6} run {repeat + 1}: {result["cpu_us_per_step"]:7.0f} us CPU '
                      f'per step over {result["measured_steps"]} steps, '
                      f'{result["steps_per_s"]:.0f} steps/s, lossless {result["lossless"]}, '
                      f'load {result["load_avg_1min"]:.2f}', flush=True)
    finally:
        probe.close()
    medians = {v: float(np.median([r['cpu_us_per_step'] for r in runs if r['variant'] == v]))
               for v in args.variants}
    print('median CPU per step: ' + ', '.join(f'{v} {m:.0f} us' for v, m in medians.items()))
    for other in ('raw-rosbags', 'typed'):
        if 'raw' in medians and other in medians:
            print(f'raw / {other}: {medians["raw"] / medians[other]:.2f}')
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {'args': vars(args), 'runs': runs, 'median_cpu_us_per_step': medians}, indent=2))
    return 0 if all(r['lossless'] for r in runs) and not any(map(math.isnan, medians.values())) \
        else 1


if __name__ == '__main__':
    sys.exit(main())
