"""
The README documents the real topic contract and the real commands, and its commands work.

The commands of "The two commands" are run as a new user runs them: from the root of a fresh
copy of the checkout (no ``.colcon``, no ``results``), through the scripts, which build the
package with colcon and start the installed executables. The copy's ``.venv`` is a link to the
environment running these tests, whose ``requirements.txt`` stamp ``scripts/bootstrap.sh``
then finds current, so nothing is installed. The runs are short forms: the README's
``[SCENARIO]`` argument names a one-run scenario of 1.25 s of sim time. ``./scripts/run_tests.sh``
is the command that runs this file (``.ci/run`` executes it); it is not started again here.
"""

import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys

import pytest
from sr4c_contour.ros.topics import markdown_table

ROOT = pathlib.Path(__file__).resolve().parents[1]
COMMAND_TIMEOUT_S = 900.0  # a hang guard on a loaded machine, not a speed requirement
RUN = 'readme_short'
SCENARIO = f"""
name: readme_short
description: one short run of the paper's controller on a 20 mm lemniscate
defaults:
  path: {{type: nurbs, a_mm: 10.0}}
  time_law: {{type: constant_feed, feed_mm_s: 50.0, settle_s: 0.05}}
  plant: {{preset: realistic}}
runs:
  - name: {RUN}
"""
N_STEPS = 1250  # 1.249 s of sim time at 1 kHz for this scenario (run_graph.sh prints it)
# The graph and the offline loop run the same code on the same float64 inputs (see
# test/graph/test_full_graph.py), so their tables agree to rounding: 1e-6 um (1 pm).
TABLE_TOLERANCE_UM = 1e-6
# Files outside the tracked sources that a fresh clone does not have.
NOT_IN_A_CLONE = ('.git', '.venv', '.colcon', 'results', '__pycache__', '.pytest_cache')


def readme_script_commands() -> set[str]:
    """Return the ``./scripts/...`` commands of the README's shell blocks and its backticks."""
    text = (ROOT / 'README.md').read_text()
    commands = set()
    for block in re.findall(r'```bash\n(.*?)```', text, flags=re.S):
        for line in block.splitlines():
            line = line.split('#', 1)[0].strip()
            if line.startswith('./scripts/'):
                commands.add(line)
    for quoted in re.findall(r'`((?:\./scripts/)?run_experiment\.sh --offline)`', text):
        commands.add('./scripts/' + quoted.removeprefix('./scripts/'))
    return commands


def test_readme_topic_table_is_the_contract():
    """The topic table in the README is generated from sr4c_contour.ros.topics."""
    assert markdown_table().strip() in (ROOT / 'README.md').read_text()


def test_ci_runs_exactly_the_readme_test_command():
    """.ci/run executes the test command the README gives."""
    readme = (ROOT / 'README.md').read_text()
    ci = (ROOT / '.ci' / 'run').read_text()
    assert './scripts/run_tests.sh' in readme
    assert 'exec ./scripts/run_tests.sh' in ci


def test_every_readme_script_command_is_run_by_this_file():
    """A command added to the README fails here until a test below runs it."""
    run_here = {'./scripts/run_experiment.sh', './scripts/run_experiment.sh --offline'}
    run_by_ci = {'./scripts/run_tests.sh'}
    assert readme_script_commands() == run_here | run_by_ci


@pytest.fixture(scope='module')
def fresh_copy(tmp_path_factory) -> pathlib.Path:
    """Copy the checkout as a clone has it, with .venv linked to this interpreter's venv."""
    copy = tmp_path_factory.mktemp('clone') / 'sr4c_contour'
    shutil.copytree(ROOT, copy, symlinks=True,
                    ignore=shutil.ignore_patterns(*NOT_IN_A_CLONE))
    if sys.prefix != sys.base_prefix:  # in a venv (bootstrap.sh's): use it as the clone's
        (copy / '.venv').symlink_to(pathlib.Path(sys.prefix), target_is_directory=True)
    (copy / 'short.yaml').write_text(SCENARIO)
    return copy


def run_readme_command(copy: pathlib.Path, args: list[str], env: dict,
                       log: pathlib.Path) -> str:
    """Run a command in the copy's root in its own process group; return its output."""
    with open(log, 'wb') as stream:
        process = subprocess.Popen(args, cwd=copy, env=env, stdout=stream,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
    try:
        code = process.wait(timeout=COMMAND_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGTERM)  # run_graph.sh's trap stops its nodes
        try:
            process.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        pytest.fail(f'{args} did not finish within {COMMAND_TIMEOUT_S} s:\n'
                    + log.read_text(errors='replace'))
    output = log.read_text(errors='replace')
    assert code == 0, f'{args} exited with {code}:\n{output[-6000:]}'
    return output


def readme_env(ros_subprocess_env) -> dict:
    """Return a user's environment: the session's domain, nothing of this test's set-up."""
    env = ros_subprocess_env([])
    for key in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'VIRTUAL_ENV',
                'ROS_LOG_DIR'):
        env.pop(key, None)
    return env


def table_rows(results_json: pathlib.Path) -> dict[str, tuple[float, float]]:
    """Return {row name: (max um, rms um)} of the one run in a results.json."""
    runs = json.loads(results_json.read_text())['runs']
    assert list(runs) == [RUN], runs.keys()
    return {row['name']: (row['max_um'], row['rms_um']) for row in runs[RUN]['table']['rows']}


def check_result_files(out: pathlib.Path) -> None:
    """Check what the README says both commands write: tables, JSON, record, figures."""
    for name in ('tables.txt', 'results.json', f'{RUN}.npz', f'tracking_error_{RUN}.png',
                 'path_nurbs.png', 'contour_error_realistic.png'):
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, f'{path} missing or empty'
    assert RUN in (out / 'tables.txt').read_text()


def test_readme_commands_from_a_fresh_clone(fresh_copy, ros_subprocess_env, tmp_path):
    """
    ``run_experiment.sh --offline [SCENARIO]`` and ``run_experiment.sh [SCENARIO]`` as written.

    Both exit 0 and write the README's output files into results/offline and results/graph;
    the graph run prints progress lines and a closing wall-time line, its bag is complete,
    and its tables equal the offline ones.
    """
    env = readme_env(ros_subprocess_env)
    # The lockstep of this run takes under a second on a fast machine, and a progress line
    # needs robot_sim's diagnostics (every 0.25 s when supervised) to report sim time:
    # ask for one every 0.1 s, so that at least one comes while the run steps.
    env['RUN_GRAPH_PROGRESS_S'] = '0.1'
    offline_output = run_readme_command(
        fresh_copy, ['./scripts/run_experiment.sh', '--offline', 'short.yaml'], env,
        tmp_path / 'offline.log')
    offline = fresh_copy / 'results' / 'offline'
    check_result_files(offline)
    assert 'wrote ' in offline_output, offline_output

    graph_output = run_readme_command(
        fresh_copy, ['./scripts/run_experiment.sh', 'short.yaml'], env, tmp_path / 'graph.log')
    graph = fresh_copy / 'results' / 'graph'
    check_result_files(graph)
    bag = graph / 'bags' / RUN
    assert (bag / 'metadata.yaml').is_file() and list(bag.glob('*.mcap'))
    assert f'{RUN}: {bag} -- {N_STEPS} of {N_STEPS} steps (complete)' in graph_output, \
        graph_output
    assert (graph / 'graph_diagnostics.json').is_file()
    for node in ('error_logger', 'trajectory', 'robot_sim', 'controller'):
        assert (graph / 'logs' / RUN / f'{node}.log').is_file(), node
    # progress while a run is under way, then sim time against wall time at the end
    progress = re.findall(r'\[run_graph\] run readme_short \(1 of 1\): sim time [0-9.]+ of '
                          r'1\.2 s \(\d+ %\), real-time factor [0-9.]+, about [0-9.]+ (?:s|min) '
                          r'left in this run', graph_output)
    assert progress, graph_output
    # the closing line counts the sim time of every attempt (a repeated run steps again)
    attempts = 1 + graph_output.count('the recorder missed steps; running it again')
    stepped = re.search(r'\[run_graph\] 1 run\(s\): ([0-9.]+) s of sim time in [0-9.]+ s of wall '
                        r'time \(real-time factor [0-9.]+ overall\): lockstep [0-9.]+ s',
                        graph_output)
    assert stepped, graph_output
    assert float(stepped.group(1)) == pytest.approx(round(attempts * 1.249, 1)), graph_output

    offline_rows, graph_rows = table_rows(offline / 'results.json'), \
        table_rows(graph / 'results.json')
    assert offline_rows.keys() == graph_rows.keys()
    for name, (max_um, rms_um) in offline_rows.items():
        assert graph_rows[name] == pytest.approx((max_um, rms_um), abs=TABLE_TOLERANCE_UM), name


def _edit_first_digit(text: str, marker: str, row_start: str) -> str:
    """Return the text with the first digit of a row's measured cell changed."""
    start = text.index(marker)
    row = text.index(row_start, start)
    cell = text.index(' | ', row + 2) + 3
    digit = text[cell]
    assert digit.isdigit()
    return text[:cell] + str((int(digit) + 1) % 10) + text[cell + 1:]


def test_readme_benchmark_tables_are_generated_from_the_kept_results(tmp_path):
    """
    The benchmark tables are what bench/readme_tables.py makes of bench/results.

    The README's summary and doc/performance.md's full tables are both checked, and every row
    of the summary is a row of the full tables. The check can fail: a cell edited by hand in a
    copy of either file is found.
    """
    bench = str(ROOT / 'bench')
    sys.path.insert(0, bench)
    try:
        import readme_tables
        assert readme_tables.main(['--check']) == 0
        readme = (ROOT / 'README.md').read_text()
        doc = (ROOT / 'doc' / 'performance.md').read_text()
        summary = readme[readme.index('<!-- bench-table:summary -->'):
                         readme.index('<!-- /bench-table:summary -->')]
        rows = [line for line in summary.splitlines()[3:] if line.startswith('| ')]
        assert len(rows) == len(readme_tables.SUMMARY_ROWS)
        full = set(doc.splitlines())
        for row in rows:
            assert row in full, row
        row = '| wall time per control step / floor'
        edited = tmp_path / 'README.md'
        edited.write_text(_edit_first_digit(readme, '<!-- bench-table:summary -->', row))
        assert readme_tables.main(['--check', '--readme', str(edited)]) == 1
        edited_doc = tmp_path / 'performance.md'
        edited_doc.write_text(_edit_first_digit(doc, '<!-- bench-table:graph -->', '| lockstep'))
        assert readme_tables.main(['--check', '--doc', str(edited_doc)]) == 1
    finally:
        sys.path.remove(bench)
