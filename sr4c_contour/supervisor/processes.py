"""
Node processes: how an executable is started, and one started in its own process group.

Executables (:class:`Launcher`). ``ros2 run sr4c_contour <exe>`` when the ``ros2`` command
exists (a Jazzy install); otherwise ``<prefix>/lib/sr4c_contour/<exe>`` of the first prefix in
``AMENT_PREFIX_PATH`` that has it, of the install prefix this package is installed in, or of
the source tree's colcon install space (``.colcon/install``).

A :class:`NodeProcess` runs in a session and process group of its own (so a Ctrl-C in the
supervisor's terminal reaches only the supervisor, which stops the nodes itself), with its
output in a log file and its pid in a pid file. Signals go to its process group; the stack
dump signal (SIGUSR1, :data:`~sr4c_contour.ros.node_main.STACK_DUMP_SIGNAL`) goes to the node
processes only, not to a ``ros2 run`` wrapper, which it would kill. A process can start at a
lower priority (nice) and be raised back (:meth:`NodeProcess.set_nice`): Linux keeps nice
values per thread, and ``setpriority(PRIO_PGRP)`` changes every thread of every process of
the group; raising it back needs CAP_SYS_NICE or an RLIMIT_NICE that allows it
(:func:`can_raise_priority`).
"""

import os
import pathlib
import shutil
import signal
import subprocess
import threading
import time
from typing import Optional, Sequence

from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.ros.node_main import STACK_DUMP_SIGNAL

PACKAGE = 'sr4c_contour'
SIGNAL_EXIT_BASE = 128
"""A process killed by signal N is reported with status 128 + N, as a shell does."""
STACK_MARKERS = ('Current thread 0x', 'Thread 0x')
"""How faulthandler starts the stack of a thread: a log with one of them holds a dump."""


class ExecutableNotFound(Sr4cError):
    """An executable of the package is nowhere to be found (exit code 2)."""


def exit_status(returncode: int) -> int:
    """
    Return a process's exit status as a shell reports it.

    :param returncode: ``Popen.returncode`` (negative for a signal).
    :return: the code, or 128 + N for a process killed by signal N.
    """
    return SIGNAL_EXIT_BASE - returncode if returncode < 0 else returncode


def describe_status(status: int) -> str:
    """
    Return 'exited with status N' (and the signal's name for 128 + N).

    :param status: an :func:`exit_status`.
    :return: the text.
    """
    text = f'exited with status {status}'
    if status > SIGNAL_EXIT_BASE:
        try:
            text += f' ({signal.Signals(status - SIGNAL_EXIT_BASE).name})'
        except ValueError:
            pass
    return text


def install_prefixes(ament_prefix_path: str, package_dir: pathlib.Path) -> list[pathlib.Path]:
    """
    Return the prefixes to look for ``lib/sr4c_contour/<exe>`` in, in order.

    :param ament_prefix_path: ``$AMENT_PREFIX_PATH``.
    :param package_dir: the directory of the imported ``sr4c_contour`` package.
    :return: the sourced prefixes, the prefix this package is installed in
        (``<prefix>/lib/pythonX.Y/site-packages/sr4c_contour``), the source tree's colcon
        install space.
    """
    prefixes = [pathlib.Path(p) for p in ament_prefix_path.split(os.pathsep) if p]
    prefixes.append(package_dir.parents[3])
    prefixes.append(package_dir.parent / '.colcon' / 'install' / PACKAGE)
    return prefixes


class Launcher:
    """
    How executables of the package are started: ``ros2 run`` or an installed file.

    :param ros2: the ``ros2`` command, or None to use the installed executables.
    :param prefixes: where to look for them (:func:`install_prefixes`).
    """

    def __init__(self, ros2: Optional[str], prefixes: Sequence[pathlib.Path]) -> None:
        """Remember the choice; executables are looked up when first needed."""
        self.ros2 = ros2
        self.prefixes = tuple(prefixes)

    @classmethod
    def from_environment(cls) -> 'Launcher':
        """Return the launcher of this environment (``ros2`` on PATH, AMENT_PREFIX_PATH)."""
        package_dir = pathlib.Path(__file__).resolve().parents[1]
        return cls(shutil.which('ros2'),
                   install_prefixes(os.environ.get('AMENT_PREFIX_PATH', ''), package_dir))

    def executable(self, name: str) -> pathlib.Path:
        """
        Return the installed executable ``lib/sr4c_contour/<name>`` of the first prefix.

        :param name: the executable.
        :return: its path.
        :raises ExecutableNotFound: naming where it was looked for.
        """
        for prefix in self.prefixes:
            candidate = prefix / 'lib' / PACKAGE / name
            if os.access(candidate, os.X_OK) and candidate.is_file():
                return candidate.resolve()
        raise ExecutableNotFound(
            f"cannot find the {PACKAGE} executable '{name}': no ros2 command, and not in "
            + ', '.join(str(p / 'lib' / PACKAGE) for p in self.prefixes)
            + '; build the package (colcon build) and source its install/setup.bash, or use '
            'scripts/run_experiment.sh')

    def command(self, name: str) -> list[str]:
        """
        Return the command line that starts an executable.

        :param name: the executable.
        :return: ``['ros2', 'run', 'sr4c_contour', name]`` or ``[path]``.
        :raises ExecutableNotFound: when there is no ros2 and no installed executable.
        """
        if self.ros2:
            return [self.ros2, 'run', PACKAGE, name]
        return [str(self.executable(name))]

    @property
    def wrapped(self) -> bool:
        """Tell whether nodes run as children of a ``ros2 run`` process."""
        return self.ros2 is not None


def can_raise_priority() -> bool:
    """
    Tell whether this process may lower a nice value again (raise a priority).

    Tried on a thread of its own (Linux nice values are per thread): nice + 1, then back.

    :return: True when it may (CAP_SYS_NICE, or RLIMIT_NICE allows it).
    """
    result = []

    def probe() -> None:
        tid = threading.get_native_id()
        base = os.getpriority(os.PRIO_PROCESS, tid)
        try:
            os.setpriority(os.PRIO_PROCESS, tid, base + 1)
            os.setpriority(os.PRIO_PROCESS, tid, base)
            result.append(True)
        except OSError:
            result.append(False)

    thread = threading.Thread(target=probe, name='nice_probe')
    thread.start()
    thread.join()
    return result[0]


def _process_groups() -> dict[int, list[int]]:
    groups: dict[int, list[int]] = {}
    for entry in pathlib.Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        groups.setdefault(int(fields[2]), []).append(int(entry.name))
    return groups


class NodeProcess:
    """
    An executable started in a session and process group of its own, output to a log file.

    :param name: the node (for messages).
    :param command: the command line (:meth:`Launcher.command` plus the ROS arguments).
    :param log: the file that receives stdout and stderr (appended to).
    :param pid_file: where the pid (= its process group id) is written.
    :param env: the environment.
    :param nice: the nice value increment it starts with (0: the supervisor's).
    :param wrapped: True when the command is a ``ros2 run`` wrapper around the node.
    """

    def __init__(self, name: str, command: Sequence[str], log: pathlib.Path,
                 pid_file: pathlib.Path, env: dict, nice: int = 0,
                 wrapped: bool = False) -> None:
        """Start the process (its signals at their defaults), write the pid file."""
        self.name = name
        self.log = log
        self.wrapped = wrapped
        self.base_nice = os.getpriority(os.PRIO_PROCESS, 0)
        self.killed = False
        self.signalled: list[int] = []
        with open(log, 'ab') as stream:
            self.process = subprocess.Popen(
                list(command), env=env, stdin=subprocess.DEVNULL, stdout=stream,
                stderr=subprocess.STDOUT, start_new_session=True, restore_signals=True)
        self.pid = self.process.pid
        self.nice = 0
        if nice:
            self.set_nice(nice)
        pid_file.write_text(f'{self.pid}\n')

    def alive(self) -> bool:
        """Tell whether the process is still running (it is reaped once it exited)."""
        return self.process.poll() is None

    @property
    def status(self) -> Optional[int]:
        """Return how it exited (see :func:`exit_status`), or None while it runs."""
        code = self.process.poll()
        return None if code is None else exit_status(code)

    def signal(self, signum: int) -> None:
        """Send a signal to its process group (remembered in :attr:`signalled`)."""
        self.signalled.append(signum)
        try:
            os.killpg(self.pid, signum)
        except ProcessLookupError:
            pass

    def kill(self) -> None:
        """SIGKILL its process group."""
        self.killed = True
        self.signal(signal.SIGKILL)

    def set_nice(self, increment: int) -> bool:
        """
        Set the nice value of every thread of its process group to the supervisor's + increment.

        :param increment: 0 to bring it back to the supervisor's priority.
        :return: False when that was not permitted (raising a priority needs CAP_SYS_NICE).
        """
        try:
            os.setpriority(os.PRIO_PGRP, self.pid, self.base_nice + increment)
        except ProcessLookupError:
            return True
        except PermissionError:
            return False
        self.nice = increment
        return True

    def node_pids(self) -> list[int]:
        """Return the node's processes: the group's members but a ``ros2 run`` wrapper."""
        members = _process_groups().get(self.pid, [])
        if self.wrapped:
            members = [pid for pid in members if pid != self.pid]
        return members

    def dump_stacks(self, wait_s: float = 1.0) -> bool:
        """
        Ask the node for the Python stacks of its threads (into its log), wait for them.

        :param wait_s: longest wait for the dump to appear in the log (s).
        :return: whether the log holds a stack dump afterwards.
        """
        size = self.log.stat().st_size if self.log.exists() else 0
        for pid in self.node_pids():
            try:
                os.kill(pid, STACK_DUMP_SIGNAL)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait_s
        while True:
            text = self._log_tail(size)
            if any(marker in text for marker in STACK_MARKERS) or not self.alive():
                break
            if time.monotonic() >= deadline:
                break
            time.sleep(0.05)
        time.sleep(0.1)  # the other threads' stacks follow the first one
        return any(marker in self._log_tail(size) for marker in STACK_MARKERS)

    def _log_tail(self, offset: int) -> str:
        try:
            with open(self.log, 'rb') as stream:
                stream.seek(offset)
                return stream.read().decode(errors='replace')
        except OSError:
            return ''

    def wait(self, timeout_s: Optional[float] = None) -> Optional[int]:
        """
        Wait for the process to exit.

        :param timeout_s: longest wait (s); None for no limit.
        :return: its exit status, or None after the timeout.
        """
        try:
            return exit_status(self.process.wait(timeout=timeout_s))
        except subprocess.TimeoutExpired:
            return None
