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
"""

import signal
import threading
import time
from typing import Callable, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor, TimeoutException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

EXIT_OK = 0
EXIT_BAD_CONFIGURATION = 2
_HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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

    def install(self) -> None:
        """Install this object as the handler of its signals (main thread only)."""
        for signum in self._signals:
            self._previous[signum] = signal.signal(signum, self)

    def restore(self) -> None:
        """Restore the handlers that were in place before :meth:`install`."""
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()


def _drain(executor: SingleThreadedExecutor, timeout_s: float, quiet_s: float) -> int:
    """Run callbacks that are ready until none is for quiet_s, at most timeout_s in total."""
    deadline = time.monotonic() + timeout_s
    count = 0
    while time.monotonic() < deadline:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=quiet_s)
        except (TimeoutException, ExternalShutdownException):
            break
        handler()
        if handler.exception() is not None:
            raise handler.exception()
        count += 1
    return count


def run_node(node_class: Callable[..., Node], args: Optional[Sequence[str]] = None, *,
             spin_period_s: float = 0.1, drain_timeout_s: float = 0.0,
             drain_quiet_s: float = 0.05) -> int:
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
    :return: process exit code: 0, or 2 when the node refused its configuration (a
        ValueError from its constructor, logged without a traceback).
    """
    request = ShutdownRequest()
    request.install()
    node = None
    executor = None
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = node_class()
        except ValueError as error:
            name = getattr(node_class, '__name__', str(node_class))
            get_logger(name).fatal(f'refusing to start: {error}')
            return EXIT_BAD_CONFIGURATION
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not request.requested and rclpy.ok():
            executor.spin_once(timeout_sec=spin_period_s)
        if request.requested:
            node.get_logger().info(
                f'{signal.Signals(request.signum).name} received, shutting down')
            if drain_timeout_s > 0.0 and rclpy.ok():
                drained = _drain(executor, drain_timeout_s, drain_quiet_s)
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
            if executor is not None:
                executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            request.restore()
    return EXIT_OK
