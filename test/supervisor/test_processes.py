"""
Node processes (supervisor.processes) with real child processes.

The children are small Python programs: one that registers the nodes' stack dump
(``ros.node_main.register_stack_dump``) and blocks, one that wraps such a child the way
``ros2 run`` does. The oracles are the kernel's own view (``/proc``, ``os.getpgid``,
``os.getpriority``) and what the children wrote.
"""

import os
import pathlib
import signal
import sys
import time

import pytest
from sr4c_contour.supervisor.processes import (
    can_raise_priority, describe_status, ExecutableNotFound, exit_status, install_prefixes,
    Launcher, NodeProcess)

TIMEOUT_S = 20.0
REPO = pathlib.Path(__file__).resolve().parents[2]
HUNG = """
import sys, time
sys.path.insert(0, {repo!r})
from sr4c_contour.ros.node_main import register_stack_dump
register_stack_dump()
def stuck_in_shutdown():
    while True:
        time.sleep(0.05)
print('ready', flush=True)
stuck_in_shutdown()
"""
WRAPPER = """
import subprocess, sys
child = subprocess.Popen([sys.executable, '-c', {child!r}])
print('child', child.pid, flush=True)
sys.exit(child.wait())
"""


def env() -> dict:
    """Return this interpreter's environment (the children import nothing of ROS)."""
    return dict(os.environ)


def start(tmp_path: pathlib.Path, code: str, name: str = 'node', **kwargs) -> NodeProcess:
    """Start ``python -c code`` as a NodeProcess; its log in tmp_path."""
    return NodeProcess(name, [sys.executable, '-c', code], tmp_path / f'{name}.log',
                       tmp_path / f'{name}.pid', env(), **kwargs)


def wait_for(predicate, timeout_s: float = TIMEOUT_S) -> bool:
    """Poll a condition of a child process (the test waits on it, not on time)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


@pytest.fixture
def reap():
    """Collect NodeProcesses and SIGKILL any still running afterwards."""
    started = []
    yield started.append
    for proc in started:
        if proc.alive():
            proc.kill()
        proc.wait(TIMEOUT_S)


def test_own_process_group_pid_file_and_exit_status(tmp_path, reap):
    """A session of its own (pgid = pid), the pid in its file, 137 after SIGKILL."""
    proc = start(tmp_path, 'import time; print("hi", flush=True); time.sleep(60)')
    reap(proc)
    assert os.getpgid(proc.pid) == proc.pid and os.getsid(proc.pid) == proc.pid
    assert (tmp_path / 'node.pid').read_text() == f'{proc.pid}\n'
    assert wait_for(lambda: 'hi' in proc.log.read_text())
    assert proc.alive() and proc.status is None
    proc.kill()
    assert proc.wait(TIMEOUT_S) == 137 and proc.status == 137 and proc.killed
    assert describe_status(137) == 'exited with status 137 (SIGKILL)'
    assert exit_status(-15) == 143 and exit_status(3) == 3


def test_sigint_reaches_the_child_with_its_default_action(tmp_path, reap):
    """The child starts with SIGINT at its default (Python's KeyboardInterrupt): 130-ish."""
    proc = start(tmp_path, 'import time\ntry:\n    print("ready", flush=True)\n'
                 '    time.sleep(60)\nexcept KeyboardInterrupt:\n    raise SystemExit(42)\n')
    reap(proc)
    assert wait_for(lambda: 'ready' in proc.log.read_text())
    assert _catches_sigint(proc.pid)
    proc.signal(signal.SIGINT)
    assert proc.wait(TIMEOUT_S) == 42 and proc.signalled == [signal.SIGINT]


def _catches_sigint(pid: int) -> bool:
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('SigCgt:'):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
    return False


def test_stack_dump_of_a_hung_process_and_of_a_wrapped_one(tmp_path, reap):
    """SIGUSR1 writes every thread's stack to the log; a ros2-run-like wrapper survives it."""
    proc = start(tmp_path, HUNG.format(repo=str(REPO)))
    reap(proc)
    assert wait_for(lambda: 'ready' in proc.log.read_text())
    assert proc.dump_stacks()
    text = proc.log.read_text()
    assert 'stuck_in_shutdown' in text and ('Current thread 0x' in text or 'Thread 0x' in text)
    assert proc.alive()  # a dump does not end the process

    child = HUNG.format(repo=str(REPO))
    wrapped = start(tmp_path, WRAPPER.format(child=child), name='wrapped', wrapped=True)
    reap(wrapped)
    assert wait_for(lambda: 'ready' in wrapped.log.read_text())
    child_pid = int(wrapped.log.read_text().split('child ')[1].split()[0])
    assert wrapped.node_pids() == [child_pid]
    assert wrapped.dump_stacks() and 'stuck_in_shutdown' in wrapped.log.read_text()
    assert wrapped.alive()  # the wrapper did not get SIGUSR1 (it would have died)
    wrapped.kill()
    assert wrapped.wait(TIMEOUT_S) == 137
    assert wait_for(lambda: not pathlib.Path(f'/proc/{child_pid}').exists()
                    or 'Z' in pathlib.Path(f'/proc/{child_pid}/stat').read_text().split()[2])


def test_nice_of_the_whole_group(tmp_path, reap):
    """Started at +19 (every thread), brought back when the priority may be raised."""
    code = ('import threading, time\nt = threading.Thread(target=time.sleep, args=(60,), '
            'daemon=True)\nt.start()\nprint("ready", flush=True)\ntime.sleep(60)\n')
    proc = start(tmp_path, code, nice=19)
    reap(proc)
    assert wait_for(lambda: 'ready' in proc.log.read_text())
    base = os.getpriority(os.PRIO_PROCESS, 0)
    tids = [int(t.name) for t in pathlib.Path(f'/proc/{proc.pid}/task').iterdir()]
    assert len(tids) >= 2
    assert {os.getpriority(os.PRIO_PROCESS, tid) for tid in tids} == {min(base + 19, 19)}
    raised = proc.set_nice(0)
    assert raised == can_raise_priority()
    if raised:
        assert {os.getpriority(os.PRIO_PROCESS, tid) for tid in tids} == {base}


def test_can_raise_priority_agrees_with_a_separate_process():
    """The probe on a thread gives what a fresh process finds when it tries the same."""
    import subprocess
    code = ('import os\nb = os.getpriority(os.PRIO_PROCESS, 0)\nos.setpriority('
            'os.PRIO_PROCESS, 0, b + 1)\ntry:\n    os.setpriority(os.PRIO_PROCESS, 0, b)\n'
            'except PermissionError:\n    raise SystemExit(1)\n')
    done = subprocess.run([sys.executable, '-c', code], timeout=TIMEOUT_S)
    assert can_raise_priority() == (done.returncode == 0)


def test_launcher_prefers_ros2_and_finds_installed_executables(tmp_path):
    """ros2 run when there is a ros2 command; else the first prefix with the executable."""
    first, second = tmp_path / 'a', tmp_path / 'b'
    for prefix in (first, second):
        (prefix / 'lib' / 'sr4c_contour').mkdir(parents=True)
    exe = second / 'lib' / 'sr4c_contour' / 'robot_sim'
    exe.write_text('#!/bin/sh\n')
    exe.chmod(0o755)
    assert Launcher('/usr/bin/ros2', [first]).command('robot_sim') == \
        ['/usr/bin/ros2', 'run', 'sr4c_contour', 'robot_sim']
    assert Launcher(None, [first, second]).command('robot_sim') == [str(exe.resolve())]
    with pytest.raises(ExecutableNotFound, match="'controller'.*colcon build"):
        Launcher(None, [first, second]).command('controller')
    package = tmp_path / 'p' / 'lib' / 'python3.11' / 'site-packages' / 'sr4c_contour'
    assert install_prefixes(f'{first}:{second}', package)[:3] == [first, second,
                                                                  tmp_path / 'p']
