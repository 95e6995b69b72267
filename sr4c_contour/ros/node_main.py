"""
The ``main()`` of every sr4c_contour executable: init, create, spin, shut down cleanly.

Signals. rclpy 7.1 (Jazzy) installs handlers for SIGINT *and* SIGTERM when the default context
is initialised (``SignalHandlerOptions.ALL``): on either signal it triggers the executors' guard
conditions and shuts every context down at once, so ``spin`` ends with
``ExternalShutdownException`` (plus ``KeyboardInterrupt`` for SIGINT, whose Python handler is
chained). That shutdown comes before the node has taken the samples DDS had already delivered,
and the node's clean-up then runs on a dead context.

:func:`run_node` therefore initialises rclpy with ``SignalHandlerOptions.NO`` and installs its
own Python handler for both signals. The handler only sets a flag; the spin loop (spinning in
slices of ``spin_period_s``, so a signal is seen within that time) then stops, optionally
drains the callbacks that are already ready, calls the node's ``on_shutdown()`` hook, destroys
the node and shuts rclpy down. SIGINT and SIGTERM take exactly the same path; a second signal
during shutdown is ignored (the shutdown is bounded in time anyway). A context shut down from
elsewhere (``ExternalShutdownException``) and Ctrl-C before the handlers are installed
(``KeyboardInterrupt``) also end in the same clean-up.

Executors. By default a node is spun by rclpy's C++ ``rclpy.experimental.EventsExecutor``,
which dispatches each DDS event directly instead of rebuilding a Python wait set per wake-up
(bench/pingpong.py: about half the round-trip time between two processes). The environment
variable ``SR4C_EXECUTOR`` (``events`` or ``single``) or the ``executor`` argument selects it;
``single`` is the Python ``SingleThreadedExecutor``. Two limits of the EventsExecutor are
handled here:

- it refuses nodes with guard conditions (``RuntimeError: Guard conditions not supported``,
  also for a Waitable that contains one): such a node is spun by the SingleThreadedExecutor,
  and the start-up log says so;
- it installs its own SIGINT/SIGTERM handlers (asio), which would shut the context down
  before the drain; :func:`run_node` re-installs its flag handler after creating it and drops
  the executor before restoring the previous handlers (destroying it resets both signals to
  ``SIG_DFL``).

Batches. A node off the lockstep critical path (the recorder, the trajectory node, which
only keeps its windows ahead of ``/clock``) does not need to wake for every message: a
wake-up costs CPU on top of taking and dispatching the message (``bench/message_cost.py``;
the numbers are in bench/README.md), CPU that the controller and the simulator then lack; a
node that takes its own backlog in one callback (the recorder) saves the dispatch of the rest
too. A node whose ``spin_batch_period_s`` attribute is > 0 (a node parameter) sleeps
that long of wall time, then runs the callbacks that queued up meanwhile (:func:`spin_batch`;
the queues are the DDS reader histories, deep enough for seconds of messages), and sleeps
again. A signal still ends the sleep at once. A message waits about one period; none is
dropped.

Spinning without a timer per wake-up. ``SingleThreadedExecutor.spin_once(timeout_sec=...)``
builds a new callback generator, and with it a new rcl timer for the timeout, on every call.
:func:`spin_slice` calls ``wait_for_ready_callbacks`` with the same arguments each time, so
rclpy keeps its generator and creates one timeout timer per ``spin_period_s`` instead of one
per callback. The EventsExecutor's ``spin_once(timeout_sec=...)`` is an asio ``run_one_for``,
which creates nothing.
"""

import os
import signal
import sys
import threading
import time
from typing import Callable, Optional, Sequence, Union

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, ShutdownException, \
    SingleThreadedExecutor, TimeoutException
from rclpy.experimental import EventsExecutor
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.ros.errors import ExecutorChoiceError

EXIT_OK = 0
BATCH_QUIET_S = 0.001
"""A batch of queued callbacks (spin_batch) ends once none was ready for this long (s)."""
BATCH_ATTRIBUTE = 'spin_batch_period_s'
"""A node with this attribute > 0 is spun in batches of that period (s): see the module doc."""
EXIT_BAD_CONFIGURATION = 2
_HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)

EXECUTOR_ENV = 'SR4C_EXECUTOR'
"""Environment variable that selects the executor: one of :data:`EXECUTORS`."""
EVENTS, SINGLE = 'events', 'single'
EXECUTORS = (EVENTS, SINGLE)
DEFAULT_EXECUTOR = EVENTS

AnyExecutor = Union[SingleThreadedExecutor, object]
"""A SingleThreadedExecutor or an EventsExecutor (a pybind11 class, not an Executor)."""


class ShutdownRequest:
    """
    A thread-safe flag set by SIGINT/SIGTERM, remembering which signal came first.

    :param signals: the signals to handle while installed.
    """

    def __init__(self, signals: Sequence[int] = _HANDLED_SIGNALS) -> None:
        """Create the flag, not yet installed as a signal handler."""
        self._signals = tuple(signals)
        self._event = threading.Event()
        self._previous: dict[int, object] = {}
        self.signum: Optional[int] = None

    def __call__(self, signum: int, frame) -> None:
        """Signal handler: record the first signal and set the flag."""
        if self.signum is None:
            self.signum = signum
        self._event.set()

    @property
    def requested(self) -> bool:
        """Tell whether shutdown was requested."""
        return self._event.is_set()

    def wait(self, timeout_s: float) -> bool:
        """
        Sleep until shutdown is requested or timeout_s has passed.

        :param timeout_s: longest sleep (s).
        :return: whether shutdown was requested.
        """
        return self._event.wait(timeout_s)

    def install(self) -> None:
        """
        Install this object as the handler of its signals (main thread only).

        Calling it again re-installs the handlers (after C++ code replaced them) and keeps the
        handlers of the first call for :meth:`restore`.
        """
        for signum in self._signals:
            previous = signal.signal(signum, self)
            self._previous.setdefault(signum, previous)

    def restore(self) -> None:
        """Restore the handlers that were in place before :meth:`install`."""
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def executor_kind(choice: Optional[str] = None) -> str:
    """
    Return the executor to use: the argument, else ``$SR4C_EXECUTOR``, else the default.

    :param choice: ``'events'``, ``'single'`` or None.
    :return: one of :data:`EXECUTORS`.
    :raises ExecutorChoiceError: for any other value (case and surrounding blanks ignored).
    """
    source = 'executor argument'
    if choice is None:
        choice, source = os.environ.get(EXECUTOR_ENV, ''), EXECUTOR_ENV
    kind = choice.strip().lower() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ExecutorChoiceError(f'{source} = {choice!r}; expected one of '
                                  f'{", ".join(EXECUTORS)} (default {DEFAULT_EXECUTOR})')
    return kind


def events_unsupported(node: Node) -> Optional[str]:
    """
    Tell why the EventsExecutor cannot spin a node, if it cannot.

    :param node: the node to check.
    :return: None when it can, else the reason (guard conditions, which it refuses).
    """
    guards = len(list(node.guards))
    for waitable in node.waitables:
        with waitable:
            if waitable.get_num_entities().num_guard_conditions:
                guards += 1
    if guards:
        return (f'the node has {guards} guard condition{"s" if guards > 1 else ""}, which '
                'rclpy.experimental.EventsExecutor does not support')
    return None


def make_executor(kind: str, context: Optional[Context] = None) -> AnyExecutor:
    """
    Create an executor of the given kind.

    :param kind: one of :data:`EXECUTORS`.
    :param context: the context to serve; None for the default context.
    :return: the executor. An EventsExecutor replaces the SIGINT/SIGTERM handlers (see the
        module docstring).
    :raises ExecutorChoiceError: for an unknown kind.
    """
    if kind == EVENTS:
        return EventsExecutor(context=context)
    if kind == SINGLE:
        return SingleThreadedExecutor(context=context)
    raise ExecutorChoiceError(f'executor {kind!r}; expected one of {", ".join(EXECUTORS)}')


def spin_slice(executor: AnyExecutor, timeout_s: float) -> bool:
    """
    Run at most one ready callback, waiting up to timeout_s for one.

    :param executor: a SingleThreadedExecutor or an EventsExecutor.
    :param timeout_s: longest wait (s), > 0.
    :return: True when a callback (or, for the EventsExecutor, an internal event) ran; False
        after the timeout or a shutdown of the executor. For the EventsExecutor this is judged
        by the time the call took, so a callback that runs longer than timeout_s also counts
        as a timeout.
    :raises ExternalShutdownException: (SingleThreadedExecutor) when the context was shut down.
    """
    if isinstance(executor, SingleThreadedExecutor):
        try:
            # same arguments every call: rclpy keeps its generator and its timeout timer
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=timeout_s)
        except (TimeoutException, ShutdownException):
            return False
        handler()
        if handler.exception() is not None:
            raise handler.exception()
        return True
    start = time.monotonic()
    executor.spin_once(timeout_sec=timeout_s)
    return time.monotonic() - start < timeout_s


def spin_batch(executor: AnyExecutor, budget_s: float, quiet_s: float = BATCH_QUIET_S,
               context: Optional[Context] = None) -> int:
    """
    Run the callbacks that are ready (queued while the node slept), for at most budget_s.

    :param executor: a SingleThreadedExecutor or an EventsExecutor.
    :param budget_s: longest time spent (s); what is left waits for the next batch.
    :param quiet_s: the batch ends once no callback was ready for this long (s).
    :param context: when given, the batch also ends once it is shut down.
    :return: how many slices ran a callback; for the EventsExecutor judged by the time a slice
        took, as :func:`spin_slice` does (a count, not a guarantee).
    :raises ExternalShutdownException: (SingleThreadedExecutor) when the context was shut down.
    """
    deadline = time.monotonic() + budget_s
    count = 0
    while (context is None or context.ok()) and spin_slice(executor, quiet_s):
        count += 1
        if time.monotonic() >= deadline:
            break
    return count


def _drain(executor: AnyExecutor, context: Context, timeout_s: float, quiet_s: float) -> int:
    """Run callbacks that are ready until none is for quiet_s, at most timeout_s in total."""
    try:
        return spin_batch(executor, timeout_s, quiet_s, context)
    except ExternalShutdownException:
        return 0


def _node_name(node_class: Callable[..., Node]) -> str:
    module = sys.modules.get(getattr(node_class, '__module__', ''), None)
    return getattr(module, 'NODE_NAME', None) or getattr(node_class, '__name__', 'node')


def run_node(node_class: Callable[..., Node], args: Optional[Sequence[str]] = None, *,
             spin_period_s: float = 0.1, drain_timeout_s: float = 0.0,
             drain_quiet_s: float = 0.05, executor: Optional[str] = None,
             name: Optional[str] = None) -> int:
    """
    Run one node until SIGINT, SIGTERM or an external shutdown, then clean up.

    The node class is called without arguments (ROS arguments such as ``--ros-args -p x:=1``
    are taken from ``args`` by the default context). If the node has an ``on_shutdown()``
    method it is called once, after spinning stopped and before ``destroy_node()``.

    :param node_class: the Node subclass (or a factory returning a Node).
    :param args: command line arguments; None for ``sys.argv``.
    :param spin_period_s: longest time a signal waits to be noticed (s).
    :param drain_timeout_s: after a shutdown request, run already-ready callbacks for at most
        this long (s) so that samples DDS already delivered are handled; 0 disables it.
    :param drain_quiet_s: the drain stops once no callback was ready for this long (s).
    :param executor: ``'events'`` or ``'single'``; None for ``$SR4C_EXECUTOR`` (default
        events). A node with guard conditions is always spun by the SingleThreadedExecutor.
    :param name: the node name for the FATAL line of a refusal; default the ``NODE_NAME`` of
        the node's module.
    :return: process exit code: 0, or 2 when the node refused its configuration (a
        :class:`~sr4c_contour.core.errors.Sr4cError` from its constructor, or an rclpy
        parameter exception from ``Node.__init__`` for a parameter rclpy declares itself such
        as ``use_sim_time``; logged as ``[FATAL] [<node>]: refusing to start: ...`` without a
        traceback) or the executor choice is invalid. Any other exception is a bug and
        propagates with its traceback.
    """
    request = ShutdownRequest()
    request.install()
    node = None
    spinner = None
    try:
        name = name or _node_name(node_class)
        try:
            kind = executor_kind(executor)
        except ExecutorChoiceError as error:
            get_logger(name).fatal(f'refusing to start: {error}')
            return EXIT_BAD_CONFIGURATION
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = node_class()
        except (Sr4cError, ParameterException) as error:
            get_logger(name).fatal(f'refusing to start: {error}')
            return EXIT_BAD_CONFIGURATION
        reason = events_unsupported(node) if kind == EVENTS else None
        if reason is not None:
            kind = SINGLE
        spinner = make_executor(kind)
        request.install()  # the EventsExecutor took SIGINT/SIGTERM over (module docstring)
        spinner.add_node(node)
        node.get_logger().info(
            f'spinning with the {"EventsExecutor" if kind == EVENTS else "SingleThreadedExecutor"}'
            + (f' ({reason})' if reason else ''))
        context = node.context
        batch_period_s = float(getattr(node, BATCH_ATTRIBUTE, 0.0) or 0.0)
        if batch_period_s > 0.0:
            node.get_logger().info(f'handling queued messages in batches every '
                                   f'{batch_period_s} s of wall time')
        while not request.requested and context.ok():
            if batch_period_s > 0.0:
                if not request.wait(batch_period_s):
                    spin_batch(spinner, batch_period_s, context=context)
            else:
                spin_slice(spinner, spin_period_s)
        if request.requested:
            node.get_logger().info(
                f'{signal.Signals(request.signum).name} received, shutting down')
            if drain_timeout_s > 0.0 and context.ok():
                drained = _drain(spinner, context, drain_timeout_s, drain_quiet_s)
                node.get_logger().debug(f'drained {drained} callbacks')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            if node is not None:
                hook = getattr(node, 'on_shutdown', None)
                if callable(hook):
                    hook()
        finally:
            if spinner is not None:
                spinner.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            spinner = None  # destroys an EventsExecutor, which resets SIGINT/SIGTERM to SIG_DFL
            request.restore()
    return EXIT_OK
