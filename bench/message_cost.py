#!/usr/bin/env python3
"""
CPU cost of one message through rclpy and Fast DDS between two processes, per side.

A script, not a test (see bench/README.md). This process publishes
``geometry_msgs/Vector3Stamped`` (the error topics' type) on ``qos.STATE_QOS`` to a second
process, this file with ``--role receiver``, which runs
:func:`sr4c_contour.ros.node_main.run_node` as the graph's nodes do: woken by every message
(the controller and robot_sim) or in 10 ms batches (the recorder and the trajectory node,
``spin_batch_period_s``); a third case runs no executor and takes the serialized messages
itself every 10 ms (what receiving costs below the executor: Fast DDS's receive thread and
the take). Per case it reports the publisher's CPU time per message (process CPU, all its
threads), the median wall time of one ``publish`` call, and the receiver's CPU time per
message (from its own process CPU time, start-up excluded).

One message goes out per ``--period-s`` (1 ms: one per control step, as in the graph, where
every process sleeps between two steps). The difference woken - batched is what a batched
node saves per message. (Back to back, faster than a receiver takes them, a keep-last depth
of 1000 would drop messages: the graph never bursts, so neither does this script.)

``--conversions``: instead, in this process, the cost of turning the per-step messages into
bytes and back: the typed path (``joint_state_msg`` / ``vector3_stamped`` + rclpy's
``serialize_message``; ``deserialize_message`` + ``arrays_from_joint_state`` /
``effort_from_command``) against :mod:`sr4c_contour.ros.conversions.cdr`'s templates and
readers, on robot_sim's joint state, the controller's command and an error vector (medians of
``--repeat`` batches of ``--n`` calls; what the publisher and receiver save per message
before rclpy's publish and take).

Usage: ``bench/message_cost.py [--n N] [--period-s P] [--repeat R] [--conversions]
[--json FILE]``.
Environment: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is forced; ROS_DOMAIN_ID is kept if set,
else 87.
"""

import argparse
import json
import os
import pathlib
import select
import signal
import statistics
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '87')
os.environ.setdefault('ROS_LOG_DIR', '/tmp/sr4c_bench_log')

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from geometry_msgs.msg import Vector3Stamped  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sr4c_contour.ros import node_main, qos  # noqa: E402

TOPIC = 'sr4c_bench/cost'
READY_TIMEOUT_S = 30.0


class Receiver(Node):
    """Count messages; print CPU time per message once the expected count arrived."""

    def __init__(self, expected: int, batch_s: float) -> None:
        """Subscribe; a batch period > 0 makes run_node spin the node in batches."""
        super().__init__('sr4c_bench_receiver')
        self.spin_batch_period_s = batch_s
        self._expected = expected
        self._count = 0
        self._cpu0 = None
        self.create_subscription(Vector3Stamped, TOPIC, self._on_message, qos.STATE_QOS)

    def _on_message(self, msg: Vector3Stamped) -> None:
        if self._cpu0 is None:  # the first message (a warm-up one) starts the clock
            self._cpu0 = time.process_time()
            return
        self._count += 1
        if self._count == self._expected:
            cpu_us = (time.process_time() - self._cpu0) * 1e6 / self._expected
            print(json.dumps({'receiver_cpu_us_per_msg': cpu_us}), flush=True)
            self.context.try_shutdown()  # run_node returns


def _receiver_main(expected: int, batch_s: float, take: bool) -> int:
    if not take:
        return node_main.run_node(lambda: Receiver(expected, batch_s), [])
    # No executor: sleep, then take the serialized messages with the call executors use.
    rclpy.init(args=[])
    node = rclpy.create_node('sr4c_bench_receiver')
    sub = node.create_subscription(Vector3Stamped, TOPIC, lambda msg: None, qos.STATE_QOS,
                                   raw=True)
    count, cpu0 = -1, None
    try:
        while count < expected:
            time.sleep(batch_s)
            with sub.handle:
                while sub.handle.take_message(sub.msg_type, True) is not None:
                    count += 1
                    if cpu0 is None:
                        cpu0 = time.process_time()
        cpu_us = (time.process_time() - cpu0) * 1e6 / expected
        print(json.dumps({'receiver_cpu_us_per_msg': cpu_us}), flush=True)
    except KeyboardInterrupt:  # the sender stops a receiver that is still taking
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def pipe_round_trip_us(n: int = 20000) -> float:
    """
    Return the mean round trip of one byte through two pipes between two processes.

    :param n: round trips.
    :return: microseconds per round trip (the machine's floor for waking another process).
    """
    ping_r, ping_w = os.pipe()
    pong_r, pong_w = os.pipe()
    child = os.fork()
    if child == 0:  # echo n bytes, then leave without Python's clean-up
        for _ in range(n):
            os.read(ping_r, 1)
            os.write(pong_w, b'x')
        os._exit(0)
    start = time.perf_counter()
    for _ in range(n):
        os.write(ping_w, b'x')
        os.read(pong_r, 1)
    elapsed = time.perf_counter() - start
    os.waitpid(child, 0)
    for fd in (ping_r, ping_w, pong_r, pong_w):
        os.close(fd)
    return elapsed * 1e6 / n


def measure(n: int, period_s: float, batch_s: float, take: bool = False) -> dict:
    """
    Send n messages to a receiver process and return both sides' costs.

    :param n: messages timed (one more, untimed, goes first).
    :param period_s: wall time between two sends (s).
    :param batch_s: the receiver's spin_batch_period_s.
    :param take: the receiver runs no executor: every batch_s it takes the serialized
        messages itself (the floor of receiving through rclpy).
    :return: publisher CPU us per message, median publish wall us, receiver CPU us per message.
    :raises RuntimeError: when the receiver does not match or does not get every message.
    """
    rclpy.init(args=[])
    node = rclpy.create_node('sr4c_bench_sender')
    pub = node.create_publisher(Vector3Stamped, TOPIC, qos.STATE_QOS)
    receiver = subprocess.Popen(
        [sys.executable, __file__, '--role', 'receiver', '--n', str(n), '--batch-s', str(batch_s)]
        + (['--take'] if take else []),
        stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RuntimeError('the receiver did not match within '
                                   f'{READY_TIMEOUT_S} s')
            time.sleep(0.02)
        time.sleep(1.0)  # the receiver's start-up CPU is over before timing starts
        msg = Vector3Stamped()
        msg.header.frame_id = 'base_link'
        pub.publish(msg)
        time.sleep(0.2)
        walls = []
        next_s = time.perf_counter()
        cpu0 = time.process_time()
        for i in range(n):
            msg.vector.x = float(i)
            start = time.perf_counter()
            pub.publish(msg)
            walls.append(time.perf_counter() - start)
            next_s += period_s
            pause = next_s - time.perf_counter()
            if pause > 0.0:
                time.sleep(pause)
        publisher_cpu_us = (time.process_time() - cpu0) * 1e6 / n
        ready, _, _ = select.select([receiver.stdout], [], [], READY_TIMEOUT_S)
        line = receiver.stdout.readline() if ready else ''
        if not line.strip():
            raise RuntimeError(f'the receiver did not report {n} messages within '
                               f'{READY_TIMEOUT_S} s')
        result = json.loads(line)
    finally:
        try:
            receiver.wait(timeout=5)  # a receiver that reported ends by itself or on SIGINT
        except subprocess.TimeoutExpired:
            os.killpg(receiver.pid, signal.SIGINT)
            receiver.wait(timeout=10)
        node.destroy_node()
        rclpy.try_shutdown()
    result.update(publisher_cpu_us_per_msg=publisher_cpu_us,
                  publish_wall_us_median=statistics.median(walls) * 1e6)
    return result


def conversion_costs(n: int, repeat: int) -> dict:
    """
    Time the typed and the CDR conversions of the per-step messages (us per call, medians).

    :param n: calls per batch.
    :param repeat: batches (alternating typed and CDR).
    :return: per message and direction: {'typed': us, 'cdr': us}.
    """
    import timeit
    import numpy as np
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from sr4c_contour.ros import topics
    from sr4c_contour.ros.conversions import (
        arrays_from_joint_state, effort_from_command, joint_state_msg, JointStateCdrReader,
        JointStateCdrWriter, origin_text, vector3_stamped, Vector3StampedCdrWriter)
    names = topics.JOINT_NAMES
    origin = origin_text('/controller', '0123456789ab')
    values = np.linspace(-1.0, 1.0, 6)
    state, command, error = JointState(), JointState(), Vector3Stamped()
    state_writer = JointStateCdrWriter(names)
    command_writer = JointStateCdrWriter(names, origin, ('effort',))
    error_writer = Vector3StampedCdrWriter(topics.LOCAL_TASK_FRAME)
    state_bytes = state_writer.write(5, values)
    command_bytes = command_writer.write(5, effort=values)
    reader = JointStateCdrReader(names)
    name_list = list(names)
    cases = {
        'joint_states write': (
            lambda: serialize_message(joint_state_msg(names, values, stamp=5, msg=state)),
            lambda: state_writer.write(5, values)),
        'joint_states read': (
            lambda: arrays_from_joint_state(deserialize_message(state_bytes, JointState), names),
            lambda: reader.parse(state_bytes)),
        'command write': (
            lambda: serialize_message(joint_state_msg(names, effort=values, stamp=5,
                                                      frame_id=origin, msg=command)),
            lambda: command_writer.write(5, effort=values)),
        'command read': (
            lambda: effort_from_command(deserialize_message(command_bytes, JointState),
                                        name_list),
            lambda: reader.parse(command_bytes)),
        'error vector write': (
            lambda: serialize_message(vector3_stamped(values[:3], stamp=5,
                                                      frame_id=topics.LOCAL_TASK_FRAME,
                                                      msg=error)),
            lambda: error_writer.write(5, values[:3])),
    }
    out = {}
    for case, (typed, cdr) in cases.items():
        times = {'typed': [], 'cdr': []}
        for _ in range(repeat):
            for kind, call in (('typed', typed), ('cdr', cdr)):
                times[kind].append(timeit.timeit(call, number=n) / n * 1e6)
        out[case] = {kind: statistics.median(t) for kind, t in times.items()}
    return out


def main(argv=None) -> int:
    """Measure every case --repeat times and print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--role', choices=('sender', 'receiver'), default='sender')
    parser.add_argument('--n', type=int, default=3000)
    parser.add_argument('--period-s', type=float, default=0.001)
    parser.add_argument('--batch-s', type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument('--take', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--conversions', action='store_true',
                        help='time the typed and the CDR conversions instead (in process)')
    parser.add_argument('--json', type=pathlib.Path)
    args = parser.parse_args(argv)
    if args.role == 'receiver':
        return _receiver_main(args.n, args.batch_s, args.take)
    if args.conversions:
        print(f'nproc {os.cpu_count()}, load average {" ".join(map(str, os.getloadavg()))}, '
              f'{args.n} calls per batch, {args.repeat} batches per case (alternating)')
        costs = conversion_costs(args.n, args.repeat)
        print(f'{"message":<20} {"typed us":>9} {"CDR us":>7} {"ratio":>6}')
        for case, cost in costs.items():
            print(f'{case:<20} {cost["typed"]:>9.1f} {cost["cdr"]:>7.1f} '
                  f'{cost["typed"] / cost["cdr"]:>6.1f}')
        if args.json:
            args.json.write_text(json.dumps(costs, indent=1))
        return 0
    cases = {'receiver woken per message': (args.period_s, 0.0, False),
             'receiver in 10 ms batches': (args.period_s, 0.01, False),
             'no executor, raw takes every 10 ms': (args.period_s, 0.01, True)}
    print(f'nproc {os.cpu_count()}, load average {" ".join(map(str, os.getloadavg()))}, '
          f'{args.n} messages per run, {args.repeat} runs per case (alternating)')
    pipe_us = pipe_round_trip_us()
    print(f'pipe round trip between two processes (os.pipe, one byte each way): {pipe_us:.1f} us')
    runs = {case: [] for case in cases}
    for _ in range(args.repeat):
        for case, (period_s, batch_s, take) in cases.items():
            runs[case].append(measure(args.n, period_s, batch_s, take))
    summary = {'pipe_round_trip_us': pipe_us}
    print(f'{"case":<36} {"pub CPU us":>10} {"publish us":>10} {"recv CPU us":>11}')
    for case, results in runs.items():
        med = {key: statistics.median(r[key] for r in results if r[key] is not None)
               for key in results[0]}
        summary[case] = {'median': med, 'runs': results}
        print(f'{case:<36} {med["publisher_cpu_us_per_msg"]:>10.1f} '
              f'{med["publish_wall_us_median"]:>10.1f} {med["receiver_cpu_us_per_msg"]:>11.1f}')
    print(f'load average at the end {" ".join(map(str, os.getloadavg()))}')
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
