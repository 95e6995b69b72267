"""
The installed executables refuse bad parameters with one FATAL line and exit code 2.

Each case starts the real executable (an install space whose sources are this checkout's, else
``python -m sr4c_contour.nodes.<name>``: ``node_command`` in conftest.py) with ``--ros-args`` as
a user would type them, in its own process group with this session's ROS_DOMAIN_ID, and waits
for it to exit.
The expected output is: exit code 2, ``[FATAL] [<node name>]: refusing to start:`` with the
key, the value and what is allowed, and no Python traceback.
"""

import pathlib
import signal
import time

import pytest
import yaml

EXIT_TIMEOUT_S = 60.0  # interpreter re-exec, imports, build_setup on a loaded machine
START_TIMEOUT_S = 60.0


def run_to_exit(name: str, ros_args: list[str], start_node, cwd: pathlib.Path
                ) -> tuple[int, str]:
    """Run an executable until it exits; return (exit code, stdout + stderr)."""
    process = start_node(name, ['--ros-args', *ros_args], cwd=cwd)
    code = process.wait(EXIT_TIMEOUT_S)
    return code, process.output()


def params_file(tmp_path: pathlib.Path, content: dict) -> str:
    """Write a ROS params file and return its path."""
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(content))
    return str(path)


CASES = [
    ('controller', ['-p', 'stale_state_s:=-1.0'],
     ["'stale_state_s' = -1.0 in s is out of range [1e-06, 3600.0]"]),
    ('controller', ['-p', 'min_error_subscribers:=abc'],
     ["'min_error_subscribers' must be an integer, got 'abc'"]),
    ('controller', ['-p', 'controller.local_frame_ccc.contour_bandwith_hz:=20.0'],
     ["unknown parameter 'controller.local_frame_ccc.contour_bandwith_hz' (given 20.0)",
      'did you mean controller.local_frame_ccc.contour_bandwidth_hz']),
    ('trajectory', ['-p', 'path_samples:=1'],
     ["'path_samples' = 1 in count is out of range [2, 100000]"]),
    ('trajectory', ['-p', 'path.type:=file', '-p', 'path.file:=/nonexistent.yaml'],
     ["'path.file' = '/nonexistent.yaml'", 'No such file or directory']),
    ('robot_sim', ['-p', 'mode:=fast'], ["'mode' is 'fast'; allowed values: lockstep, realtime"]),
    ('error_logger', ['-p', 'topics:=[1.0]'], ["'topics' must be a list of strings, got [1.0]"]),
    # rclpy declares use_sim_time itself, in Node.__init__: its refusal is reported the same way
    ('error_logger', ['-p', 'use_sim_time:=abc'],
     ["'use_sim_time' to 'abc' of type 'STRING', expecting type 'BOOL'"]),
    ('trace_markers', ['-p', 'trace_period_s:=0'],
     ["'trace_period_s' = 0.0 in s is out of range [0.001, 10.0]"]),
]


@pytest.mark.parametrize('name, ros_args, expected', CASES,
                         ids=[f'{c[0]}:{" ".join(c[1])}' for c in CASES])
def test_bad_parameter_exits_2_with_one_fatal_line(name, ros_args, expected, start_node,
                                                   tmp_path):
    """Exit code 2 and ``[FATAL] [<node>]: refusing to start: <key, value, rule>``."""
    code, output = run_to_exit(name, ros_args, start_node, tmp_path)
    assert code == 2, output
    fatal = [line for line in output.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, output
    assert f'[{name}]: refusing to start: ' in fatal[0], output
    for text in expected:
        assert text in fatal[0], output
    assert 'Traceback' not in output and 'np.float64' not in output, output


@pytest.mark.parametrize('coulomb_nm', [1e6, float('nan')])
def test_a_bad_friction_model_file_exits_2_at_start_up(coulomb_nm, start_node, tmp_path):
    """The controller reads its friction-model file at start-up and refuses it in one line."""
    friction = tmp_path / 'friction.yaml'
    friction.write_text(yaml.safe_dump({'type': 'joint_friction', 'joints': {
        f'joint_{i}': {'coulomb_nm': coulomb_nm if i == 1 else 0.1,
                       'viscous_nm_s_per_rad': 0.01} for i in range(1, 7)}}))
    code, output = run_to_exit('controller', ['-p', f'controller.friction_model.file:={friction}'],
                               start_node, tmp_path)
    assert code == 2, output
    fatal = [line for line in output.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, output
    assert f"'controller.friction_model.file' = '{friction}'" in fatal[0], output
    assert 'Traceback' not in output, output


@pytest.mark.parametrize('section', ['/**', 'robot_sim'])
def test_params_file_typo_exits_2(section, start_node, tmp_path):
    """A misspelt key in a params file, under /** or the node's name, is refused by name."""
    path = params_file(tmp_path, {section: {'ros__parameters': {'command_timeout': 2.0}}})
    code, output = run_to_exit('robot_sim', ['--params-file', path], start_node, tmp_path)
    assert code == 2, output
    assert "[robot_sim]: refusing to start: unknown parameter 'command_timeout'" in output
    assert 'did you mean command_timeout_s' in output
    assert 'Traceback' not in output, output


def test_integer_for_float_starts_and_stops_cleanly(start_node, tmp_path):
    """``-p controller.local_frame_ccc.contour_bandwidth_hz:=25`` starts with 25.0, exits 0."""
    process = start_node('controller', [
        '--ros-args', '-p', 'controller.local_frame_ccc.contour_bandwidth_hz:=25'], cwd=tmp_path)
    deadline = time.monotonic() + START_TIMEOUT_S
    while 'spinning with' not in process.output() and process.alive() \
            and time.monotonic() < deadline:
        time.sleep(0.05)  # polls the log for a condition; nothing is timed
    assert 'spinning with' in process.output(), process.output()
    process.signal(signal.SIGINT)
    assert process.wait(EXIT_TIMEOUT_S) == 0, process.output()
    text = process.output()
    assert 'controller.local_frame_ccc.contour_bandwidth_hz=25.0' in text, text
    assert 'FATAL' not in text and 'Traceback' not in text, text
