#!/usr/bin/env python3
"""
Bare rclpy ping-pong between two processes: the floor of one lockstep cycle through DDS.

A script, not a test (see bench/README.md). This process (ping) publishes a std_msgs/Float64
carrying a sequence number on ``sr4c_bench/ping``; a second process (pong, this file with
``--role pong``) echoes it on ``sr4c_bench/pong``; ping sends the next one from the callback that
receives the echo, as robot_sim does in lockstep. Both topics use the graph's state QoS
(``qos.STATE_QOS``: reliable, keep-last, volatile). Timing starts after discovery (matched
endpoint counts on the ping side, then the first echo of a ping that is re-sent every 50 ms
until one comes back) and after ``--warmup`` discarded round trips.

Executors (both processes use the same): ``events`` and ``single`` spin exactly as
:func:`sr4c_contour.ros.node_main.run_node` does (the pong process *is* ``run_node``);
``legacy`` is the SingleThreadedExecutor spun with ``spin_once(timeout_sec=0.1)``, as
run_node did before (a new timeout timer per wake-up).

Usage: ``bench/pingpong.py [--executor events|single|legacy ...] [--n N] [--warmup N]
[--repeat R] [--json FILE]``. Environment: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is forced;
ROS_DOMAIN_ID is kept if set, else 86. :func:`run_pingpong` is the importable measurement.
"""

import argparse
from dataclasses import asdict, dataclass
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
from typing import Optional, Sequence

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '86')
os.environ.setdefault('ROS_LOG_DIR', '/tmp/sr4c_bench_log')

import numpy as np  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.event_handler import PublisherEventCallbacks  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sr4c_contour.ros import node_main, qos  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

PING, PONG = 'sr4c_bench/ping', 'sr4c_bench/pong'
EXECUTOR_CHOICES = ('events', 'single', 'legacy')
LEGACY_PERIOD_S = 0.1
SPIN_PERIOD_S = 0.1
RESEND_S = 0.05
"""Until the first echo arrives, the first ping is re-sent this often (s)."""
ROUND_TRIP_TIMEOUT_S = 2.0
"""A round trip that takes longer than this (s) is counted as lost and the ping re-sent."""
STOP_TIMEOUT_S = 10.0


class PingPongError(RuntimeError):
    """The ping-pong could not be run (pong did not start, discovery or a round trip failed)."""


@dataclass(frozen=True)
class PingPongResult:
    """Round-trip statistics of one ping-pong run (times in microseconds)."""

    executor: str
    n: int
    median_us: float
    p90_us: float
    p99_us: float
    max_us: float
    mean_us: float
    discovery_s: float
    lost: int
    pong_exit_code: int


def _check_executor(kind: str) -> str:
    if kind not in EXECUTOR_CHOICES:
        raise ValueError(f'executor {kind!r}; expected one of {", ".join(EXECUTOR_CHOICES)}')
    return kind


def _publisher(node: Node, topic: str):
    # as robot_sim does: no default QoS-event waitables on the per-step publishers
    return node.create_publisher(
        Float64, topic, qos.STATE_QOS,
        event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


class PongNode(Node):
    """Echo every ping; shut the context down if the parent process goes away."""

    def __init__(self, **kwargs) -> None:
        """Create the echo subscription/publisher and the orphan check."""
        super().__init__('sr4c_bench_pong', **kwargs)
        self._parent = os.getppid()
        self._pub = _publisher(self, PONG)
        self.create_subscription(Float64, PING, self._pub.publish, qos.STATE_QOS)
        self.create_timer(1.0, self._check_parent)

    def _check_parent(self) -> None:
        if os.getppid() != self._parent:
            self.get_logger().warning('parent process gone: exiting')
            self.context.try_shutdown()


def pong_main(executor: str) -> int:
    """
    Run the pong process until SIGINT/SIGTERM.

    :param executor: one of :data:`EXECUTOR_CHOICES`.
    :return: exit code.
    """
    if executor != 'legacy':
        return node_main.run_node(PongNode, [], executor=executor)
    request = node_main.ShutdownRequest()
    request.install()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = PongNode()
    spinner = SingleThreadedExecutor()
    spinner.add_node(node)
    try:
        while not request.requested and rclpy.ok():
            spinner.spin_once(timeout_sec=LEGACY_PERIOD_S)
    finally:
        spinner.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        request.restore()
    return 0


class _Pinger:
    """The ping side: send, time the echo, send the next one from the echo callback."""

    def __init__(self, node: Node, n_total: int) -> None:
        self.node = node
        self.pub = _publisher(node, PING)
        self.sub = node.create_subscription(Float64, PONG, self._on_pong, qos.STATE_QOS)
        self.n_total = n_total
        self.rtt_ns = np.zeros(n_total, dtype=np.int64)
        self.seq = -1  # -1: discovery pings
        self.count = 0
        self.lost = 0
        self.sent_ns = 0
        self.msg = Float64()

    def send(self, seq: int) -> None:
        self.seq = seq
        self.msg.data = float(seq)
        self.sent_ns = time.perf_counter_ns()
        self.pub.publish(self.msg)

    def _on_pong(self, msg: Float64) -> None:
        now = time.perf_counter_ns()
        if msg.data != float(self.seq) or self.count >= self.n_total:
            return  # an echo of a re-sent or timed-out ping
        if self.seq >= 0:
            self.rtt_ns[self.count] = now - self.sent_ns
            self.count += 1
        if self.count < self.n_total:
            self.send(self.count)

    @property
    def done(self) -> bool:
        return self.count >= self.n_total


def _spin(executor, kind: str, timeout_s: float) -> None:
    if kind == 'legacy':
        executor.spin_once(timeout_sec=timeout_s)
    else:
        node_main.spin_slice(executor, timeout_s)


def _stop(process: subprocess.Popen) -> int:
    try:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)
        return process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        return -signal.SIGKILL


def _restore_handlers(handlers: dict) -> None:
    # the EventsExecutor installs C-level SIGINT/SIGTERM handlers when created and resets them
    # to SIG_DFL when destroyed; put the Python-level ones back
    for signum, handler in handlers.items():
        if handler is not None:
            signal.signal(signum, handler)


def run_pingpong(executor: str = 'events', n: int = 2000, warmup: int = 200,
                 timeout_s: float = 120.0, log_path: Optional[pathlib.Path] = None
                 ) -> PingPongResult:
    """
    Measure n round trips between this process and a pong process.

    ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_DOMAIN_ID are taken from os.environ (this module
    forces LOCALHOST at import). Must be called from the main thread.

    :param executor: one of :data:`EXECUTOR_CHOICES`, used by both processes.
    :param n: timed round trips.
    :param warmup: round trips before them, not timed.
    :param timeout_s: wall-time bound of the whole measurement (s).
    :param log_path: file for the pong process' output; None discards it.
    :return: the statistics.
    :raises PingPongError: when pong exits early, discovery or the round trips time out.
    """
    _check_executor(executor)
    if n < 1 or warmup < 0:
        raise ValueError(f'n = {n}, warmup = {warmup}; expected n >= 1 and warmup >= 0')
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(REPO), env.get('PYTHONPATH')]))
    out = open(log_path, 'wb') if log_path else subprocess.DEVNULL
    process = subprocess.Popen(
        [sys.executable, str(pathlib.Path(__file__).resolve()), '--role', 'pong',
         '--executor', executor], env=env, stdout=out, stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL, start_new_session=True)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = spinner = None
    try:
        node = rclpy.create_node('sr4c_bench_ping', context=context)
        pinger = _Pinger(node, warmup + n)
        spinner = (SingleThreadedExecutor(context=context) if executor == 'legacy'
                   else node_main.make_executor(executor, context))
        _restore_handlers(handlers)
        spinner.add_node(node)
        start = time.monotonic()
        deadline = start + timeout_s

        def check(what: str) -> None:
            if process.poll() is not None:
                raise PingPongError(f'the pong process exited with {process.returncode} '
                                    f'during {what}')
            if time.monotonic() > deadline:
                raise PingPongError(f'{what} did not finish within {timeout_s} s')

        while not (pinger.pub.get_subscription_count() and pinger.sub.get_publisher_count()):
            check('discovery')
            _spin(spinner, executor, 0.01)
        # discovery pings (seq -1) until one echo comes back; the echo callback sends seq 0
        pinger.send(-1)
        last = time.monotonic()
        while pinger.seq < 0:
            check('the first echo')
            _spin(spinner, executor, 0.01)
            if pinger.seq < 0 and time.monotonic() - last > RESEND_S:
                pinger.send(-1)
                last = time.monotonic()
        discovery_s = time.monotonic() - start
        while not pinger.done:
            check('the round trips')
            _spin(spinner, executor, SPIN_PERIOD_S)
            if not pinger.done and time.perf_counter_ns() - pinger.sent_ns > \
                    ROUND_TRIP_TIMEOUT_S * 1e9:
                pinger.lost += 1
                pinger.send(pinger.count)
    finally:
        if spinner is not None:
            spinner.shutdown()
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        spinner = None
        _restore_handlers(handlers)
        code = _stop(process)
        if log_path:
            out.close()
    rtt_us = pinger.rtt_ns[warmup:] * 1e-3
    p50, p90, p99 = np.percentile(rtt_us, (50.0, 90.0, 99.0))
    return PingPongResult(executor=executor, n=n, median_us=float(p50), p90_us=float(p90),
                          p99_us=float(p99), max_us=float(rtt_us.max()),
                          mean_us=float(rtt_us.mean()), discovery_s=discovery_s,
                          lost=pinger.lost, pong_exit_code=code)


def _parse(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--executor', nargs='+', default=['single', 'events'],
                        choices=EXECUTOR_CHOICES, help='executor(s) to measure, in turn')
    parser.add_argument('--n', type=int, default=2000, help='timed round trips per run')
    parser.add_argument('--warmup', type=int, default=200, help='untimed round trips first')
    parser.add_argument('--repeat', type=int, default=3,
                        help='runs per executor (alternating); medians are reported')
    parser.add_argument('--json', type=pathlib.Path, help='write the results here')
    parser.add_argument('--role', choices=('ping', 'pong'), default='ping',
                        help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Measure and print the round-trip table (or run as the pong process).

    :param argv: command line arguments; None for sys.argv.
    :return: exit code.
    """
    args = _parse(argv)
    if args.role == 'pong':
        return pong_main(args.executor[0])
    results: dict[str, list[PingPongResult]] = {kind: [] for kind in args.executor}
    for _ in range(args.repeat):
        for kind in args.executor:
            results[kind].append(run_pingpong(kind, n=args.n, warmup=args.warmup))
    print(f'nproc {os.cpu_count()}, load average '
          + ' '.join(f'{x:.2f}' for x in os.getloadavg())
          + f', ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, {args.n} round trips x '
          f'{args.repeat} runs (medians of the runs)')
    print(f'{"executor":<9} {"median us":>10} {"p90 us":>9} {"p99 us":>9} {"max us":>9} '
          f'{"lost":>5}')
    summary = {}
    for kind, runs in results.items():
        med = {f: float(np.median([getattr(r, f) for r in runs]))
               for f in ('median_us', 'p90_us', 'p99_us', 'max_us')}
        lost = sum(r.lost for r in runs)
        summary[kind] = dict(med, lost=lost, runs=[asdict(r) for r in runs])
        print(f'{kind:<9} {med["median_us"]:>10.1f} {med["p90_us"]:>9.1f} '
              f'{med["p99_us"]:>9.1f} {med["max_us"]:>9.1f} {lost:>5}')
    if args.json:
        args.json.write_text(json.dumps({'nproc': os.cpu_count(),
                                         'load_average': os.getloadavg(),
                                         'pingpong': summary}, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
