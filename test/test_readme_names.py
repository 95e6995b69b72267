"""
Every parameter key, console script and file the README names exists.

The README is scanned as a reader reads it: the spans in backticks and the lines of its code
blocks. What counts as a name is:

- a dotted key (``plant.coulomb_friction_nm``, ``plant.*``): a key of the run schema
  (``RUN_SCHEMA``, what ``experiment --list-keys`` prints) or, for a wildcard, the start of one;
- a ``NAME:=VALUE`` argument: a run key or a node's own parameter (the tables of
  ``ros/node_support.py``), ``use_sim_time``, or for ``ros2 launch`` an argument the launch
  file declares;
- a console script: ``ros2 run sr4c_contour X``, the first word of a command line in a code
  block, the first word of an inline command (``experiment --list-keys``), and every
  executable of the nodes table (which in turn must list every console script of setup.py);
- a Python module ``sr4c_contour.x.y``;
- a file: a token with a file extension, or a path whose first part is a folder of the
  repository (``sr4c_contour/core``), relative to the repository root or the package folder;
  ``share/sr4c_contour/X`` is ``X`` in the repository. What commands write (``results/...``,
  ``OUTPUT_NAMES``) and placeholders (``/tmp/...``, ``~/...``) are not files of the repository.

The checker is a function of the README's text, so the last test shows it failing on a copy
with one wrong name of each kind.
"""

import importlib.util
import os
import pathlib
import re

import pytest
from sr4c_contour.core.experiment.run_config import RUN_SCHEMA
from sr4c_contour.ros.node_support import NODE_PARAMETERS
from sr4c_contour.supervisor.timing import closing_line, progress_line

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / 'README.md').read_text()
FILE_EXTENSIONS = ('py', 'yaml', 'yml', 'md', 'png', 'gif', 'csv', 'nc', 'urdf', 'rviz', 'txt',
                   'json', 'sh', 'xml', 'cfg', 'npz', 'mcap', 'bash')
#: What the package's commands write, or a user's own file: named in the README, not shipped.
OUTPUT_NAMES = frozenset({'tables.txt', 'results.json', 'graph_timing.json', 'metadata.yaml',
                          'my_path.yaml', 'bags/', 'logs/', '.colcon/', 'install/setup.bash'})
#: Placeholders and output folders: a token starting so is not a file of the repository.
NOT_IN_THE_REPOSITORY = ('results/', '/tmp/', '~/', 'OUT/', 'BAG', '$')
#: Commands of other packages a README code block may start with.
EXTERNAL_COMMANDS = frozenset({'cd', 'rosdep', 'pip', 'colcon', 'ros2', 'dask', 'rviz2',
                               'python3', 'source', 'git'})
#: Parameters every ROS node has.
ROS_PARAMETERS = frozenset({'use_sim_time'})
KEY = re.compile(r'(?<![\w./$-])([a-z][a-z0-9_]*(?:\.[a-z][a-z0-9_]*)+|[a-z][a-z0-9_]*(?=\.\*))'
                 r'(\.\*)?(?![\w/(-])')
ASSIGNMENT = re.compile(r'(?<![\w.-])([A-Za-z_][\w.]*):=')
PACKAGE_RUN = re.compile(r'ros2 run sr4c_contour (\S+)')
PACKAGE_LAUNCH = re.compile(r'ros2 launch sr4c_contour (\S+)((?: \S+:=\S+)*)')
SHARE = re.compile(r'share/sr4c_contour/([\w./-]+)')


def console_scripts() -> set[str]:
    """Return the console scripts of setup.py."""
    return set(re.findall(r"'(\w+) = sr4c_contour[\w.]+:\w+'", (ROOT / 'setup.py').read_text()))


def node_parameters() -> set[str]:
    """Return the names of every node's own parameters."""
    return {parameter.key for table in NODE_PARAMETERS.values() for parameter in table}


def repository_files() -> tuple[set[str], set[str]]:
    """Return the repository's files and folders (relative paths) and the files' base names."""
    paths, names = set(), set()
    skip = {'.git', '.venv', '.colcon', '__pycache__', '.pytest_cache'}
    skip_top = {'results', 'build', 'install', 'log'}  # what the commands write
    for folder, subfolders, files in os.walk(ROOT):
        relative = pathlib.Path(folder).relative_to(ROOT)
        subfolders[:] = [name for name in subfolders if name not in skip
                         and not (str(relative) == '.' and name in skip_top)]
        if str(relative) != '.':
            paths.add(str(relative))
        for name in files:
            paths.add(str(relative / name))
            names.add(name)
    return paths, names


def spans_and_lines(text: str) -> tuple[list[str], list[str]]:
    """Return the inline code spans outside code blocks and the lines of the code blocks."""
    blocks = re.findall(r'^```[a-z]*\n(.*?)^```', text, flags=re.S | re.M)
    prose = re.sub(r'^```[a-z]*\n.*?^```', '', text, flags=re.S | re.M)
    lines = [line for block in blocks for line in block.splitlines()]
    return re.findall(r'`([^`]+)`', prose), lines


def launch_arguments() -> set[str]:
    """Return the arguments launch/graph.launch.py declares."""
    text = (ROOT / 'launch' / 'graph.launch.py').read_text()
    return set(re.findall(r"DeclareLaunchArgument\('(\w+)'", text))


def check_file(token: str, paths: set[str], names: set[str]) -> bool:
    """Tell whether a token that names a file names one of the repository (or an output)."""
    token = token.removeprefix('./')
    if token in OUTPUT_NAMES or token.startswith(NOT_IN_THE_REPOSITORY):
        return True
    bare = token.rstrip('/')
    if '/' not in bare:
        return bare in names or bare in paths
    # in the package folder, or (``sr4c_contour/...`` beside a workspace) in the clone
    return bare in paths or f'sr4c_contour/{bare}' in paths or \
        bare.removeprefix('sr4c_contour/') in paths


def file_tokens(span: str, top_level: set[str]) -> list[str]:
    """Return the tokens of a code span or line that name files."""
    tokens = []
    for raw in span.split():
        token = raw.strip('()[],;:\'"').removesuffix("'s")
        if '://' in token or token.startswith(('-', '/')) or '...' in token or '<' in token:
            continue
        if not re.fullmatch(r'[\w.$~/*-]+', token) or re.fullmatch(r'\.[a-z]+', token):
            continue  # not a path, or only an extension (``.mcap``)
        extension = re.search(r'\.([a-z]+)$', token)
        if extension and extension.group(1) in FILE_EXTENSIONS:
            tokens.append(token)
        elif '/' in token and token.removeprefix('./').split('/')[0] in top_level:
            tokens.append(token)
    return tokens


def readme_problems(text: str) -> tuple[list[str], dict[str, int]]:
    """
    Return what the README names that does not exist, and how many names of each kind it has.

    :param text: the README's text.
    :return: one line per problem; the count of names checked per kind.
    """
    spans, lines = spans_and_lines(text)
    scripts, parameters = console_scripts(), node_parameters()
    paths, names = repository_files()
    top_level = {path for path in paths if '/' not in path}
    problems, counts = [], dict.fromkeys(('keys', 'assignments', 'scripts', 'modules',
                                          'files'), 0)
    everything = spans + lines
    # a refusal the README shows names a wrong key on purpose: it must stay wrong
    refused = set(re.findall(r"unknown parameter '([\w.]+)'", text))
    for key in sorted(refused & (set(RUN_SCHEMA) | parameters)):
        problems.append(f'the refusal of {key} is shown, but {key} is a known key')
    for piece in everything:
        for key, wildcard in KEY.findall(piece):
            if key in refused:
                continue
            if key.startswith('sr4c_contour.'):
                counts['modules'] += 1
                if importlib.util.find_spec(key) is None:
                    problems.append(f'module {key} does not exist')
                continue
            if not wildcard and key.rsplit('.', 1)[1] in FILE_EXTENSIONS:
                continue  # a file name, checked below
            counts['keys'] += 1
            known = (any(k.startswith(key + '.') for k in RUN_SCHEMA) if wildcard
                     else key in RUN_SCHEMA)
            if not known:
                problems.append(f'key {key}{wildcard} is not a run setting')
        if 'ros2 launch' in piece:
            continue  # its NAME:=VALUE are launch arguments, checked below
        for name in ASSIGNMENT.findall(piece):
            if name.startswith('__') or name in refused:
                continue  # a remap of the node's name or namespace, or a refusal shown
            counts['assignments'] += 1
            if name not in RUN_SCHEMA and name not in parameters | ROS_PARAMETERS:
                problems.append(f'parameter {name} is no node parameter and no run setting')
    for piece in everything:
        for launch_file, arguments in PACKAGE_LAUNCH.findall(piece):
            counts['files'] += 1
            if not (ROOT / 'launch' / launch_file).is_file():
                problems.append(f'launch file {launch_file} is not in launch/')
            for name in re.findall(r'(\w+):=', arguments):
                if name not in launch_arguments():
                    problems.append(f'launch argument {name} is not declared in {launch_file}')
        for relative in SHARE.findall(piece):
            counts['files'] += 1
            if not (ROOT / relative).exists():
                problems.append(f'share/sr4c_contour/{relative} is not installed from the '
                                'repository')
    named_scripts = set()
    for piece in everything:
        named_scripts.update(PACKAGE_RUN.findall(piece))
    for line in lines:
        words = line.split('#', 1)[0].removeprefix('$ ').split()
        if words and re.fullmatch(r'[a-z_0-9]+', words[0]) and \
                words[0] not in EXTERNAL_COMMANDS:
            named_scripts.add(words[0])
    for span in spans:
        words = span.split()
        if len(words) > 1 and words[1].startswith('--') and re.fullmatch(r'[a-z_]+', words[0]) \
                and words[0] not in EXTERNAL_COMMANDS:
            named_scripts.add(words[0])
    table = re.search(r'^\| executable \| node \|.*?\n\n', text, flags=re.S | re.M)
    in_table = set()
    if table is None:
        problems.append('the README has no table of executables')
    else:
        for row in table.group(0).strip().splitlines()[2:]:
            in_table.update(re.findall(r'`(\w+)`', row.split('|')[1]))
        for script in sorted(scripts - in_table):
            problems.append(f'console script {script} is missing from the table of executables')
    for script in sorted(named_scripts | in_table):
        counts['scripts'] += 1
        if script not in scripts:
            problems.append(f'{script} is not a console script of setup.py')
    for piece in everything:
        for token in file_tokens(piece, top_level):
            if token.startswith('share/') or SHARE.search(token):
                continue
            counts['files'] += 1
            if not check_file(token, paths, names):
                problems.append(f'file {token} does not exist')
    for image in re.findall(r'!\[[^\]]*\]\(([^)]+)\)', text):
        counts['files'] += 1
        if not (ROOT / image).is_file():
            problems.append(f'image {image} does not exist')
    return problems, counts


def test_every_name_in_the_readme_exists():
    """Every key, parameter, console script, module and file the README names exists."""
    problems, _ = readme_problems(README)
    assert not problems, '\n'.join(problems)


def test_the_output_the_readme_shows_is_what_graph_prints():
    """The README's progress and closing lines are the supervisor's formatters' own output."""
    # run 1 of 29 (10.736 s) at 4.1 s and RTF 0.81; 427.8 s in all, 0.02 s per run outside
    progress = progress_line('nurbs_realistic (1 of 29)', 4.1, 10.736, 0.81, 427.8 - 10.736,
                             28, 0.02)
    # the measured run of 2026-12-24 on a quiet machine: wall, lockstep and analyze time
    closing = closing_line(29, 427.8, 1095.7, 937.4, 134.4)
    _, lines = spans_and_lines(README)
    assert progress in lines
    assert closing in lines


def test_the_scan_finds_the_readme_names():
    """The scan finds names of every kind (a scan that finds nothing would pass vacuously)."""
    _, counts = readme_problems(README)
    assert counts['keys'] >= 15, counts
    assert counts['assignments'] >= 5, counts
    assert counts['scripts'] >= len(console_scripts()), counts
    assert counts['modules'] >= 1, counts
    assert counts['files'] >= 30, counts


@pytest.mark.parametrize('addition, problem', [
    ('`plant.coulomb_frictoin_nm`', 'key plant.coulomb_frictoin_nm is not a run setting'),
    ('`plnt.*`', 'key plnt.* is not a run setting'),
    ('```\n$ controller --ros-args -p stale_state:=1.0\n```',
     'parameter stale_state is no node parameter'),
    ('```bash\nros2 run sr4c_contour analyse /tmp/bag\n```',
     'analyse is not a console script of setup.py'),
    ('`identify_frictions --bag BAG`', 'identify_frictions is not a console script'),
    ('```bash\nros2 launch sr4c_contour graph.launch.py params:=$P\n```',
     'launch argument params is not declared'),
    ('`config/paper_experment.yaml`', 'file config/paper_experment.yaml does not exist'),
    ('`sr4c_contour/core/control/registy.py`',
     'file sr4c_contour/core/control/registy.py does not exist'),
    ('`core/control/gain.py`', 'file core/control/gain.py does not exist'),
    ('![a figure](doc/figures/no_such_figure.png)',
     'image doc/figures/no_such_figure.png does not exist'),
    ('`python3 -m sr4c_contour.core.warm_upp`', 'module sr4c_contour.core.warm_upp'),
])
def test_a_wrong_name_is_found(addition, problem):
    """The checker reports one wrong name of each kind added to a copy of the README."""
    problems, _ = readme_problems(README + '\n' + addition + '\n')
    assert any(problem in line for line in problems), problems


def test_a_console_script_missing_from_the_table_is_found():
    """A console script of setup.py that the table of executables lacks is reported."""
    copy = re.sub(r'^\| `reindex` \|.*\n', '', README, flags=re.M)
    copy = copy.replace('`reindex`, ', '')
    problems, _ = readme_problems(copy)
    assert 'console script reindex is missing from the table of executables' in problems
