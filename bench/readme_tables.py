#!/usr/bin/env python3
"""
Write the benchmark tables of the README and doc/performance.md from the benchmark JSON files.

The tables between ``<!-- bench-table:NAME -->`` and ``<!-- /bench-table:NAME -->`` are
generated, never edited by hand: the full ``offline`` and ``graph`` tables in
``doc/performance.md``, and in README.md the ``summary``, a few rows of both (the same cells).
``bench/readme_tables.py --write`` rewrites them from the results kept in ``bench/results/``
and ``--check`` (what ``test/test_readme.py`` runs) fails when they differ. A results folder
holds what one measurement campaign wrote:

- ``meta.json``: ``{"commit": ..., "date": ...}``, written by hand (``"commits": {kind:
  commit}`` where kinds were measured at different commits);
- ``offline-*.json``: ``bench/benchmark_offline.py --json`` (all sections), one per invocation;
- ``lockstep-*.json``: ``bench/benchmark_graph.py --sections lockstep --json``;
- ``sweep-*.json``: ``bench/benchmark_graph.py --sections sweep --json`` (optional);
- ``realtime60-*.json``: the same with ``--sweep-hz 1000 --realtime-sim-s 60`` (optional).

``bench/results/current`` is the tree measured; ``bench/results/before``, measured in the same
campaign (alternating invocations), gives the numbers in parentheses. Every number is the median
over the invocations of its kind (each invocation already reports medians of its repeats).

Usage: ``bench/readme_tables.py [--results DIR] [--before DIR] [--readme FILE] [--doc FILE]
(--write | --check | --print)``.
"""

import argparse
import json
import pathlib
import re
import statistics
import sys
from typing import Any, Callable, Optional, Sequence

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO / 'bench') not in sys.path:
    sys.path.insert(0, str(REPO / 'bench'))
RESULTS = REPO / 'bench' / 'results'
TABLES = ('offline', 'graph')
#: The rows of the README's summary: (table, start of the row's label).
SUMMARY_ROWS = (
    ('offline', 'real-time factor, `nurbs_realistic` / `nurbs_ideal`'),
    ('offline', 'wall time per control step / floor, `nurbs_realistic`'),
    ('offline', 'controller step (`ControllerStack.step`'),
    ('graph', 'lockstep real-time factor, `nurbs_realistic`'),
    ('graph', 'lockstep cycle / floor'),
    ('graph', 'lost messages'),
    ('graph', 'highest rate meeting the real-time bound'),
    ('graph', 'real time, 60 s at 1 kHz'),
)
NODES = ('controller', 'robot_sim', 'error_logger', 'trajectory')
#: Where a lockstep file keeps the medians of its runs (kind, then the keys).
EVENTS = ('lockstep', 'lockstep', 'events', 'median')


class TablesError(Exception):
    """The results cannot make the tables, or the README has no place for them."""


class Campaign:
    """The JSON files of one results folder, read once."""

    def __init__(self, folder: pathlib.Path) -> None:
        """
        Read every file of the folder.

        :param folder: a results folder (see the module docstring).
        :raises TablesError: when the folder, its meta.json or its offline and lockstep files
            are missing, or a file is not JSON.
        """
        if not folder.is_dir():
            raise TablesError(f'{folder}: no such results folder')
        self.folder = folder
        self.meta = _read(folder / 'meta.json')
        self.kinds = {kind: [_read(path) for path in sorted(folder.glob(f'{kind}-*.json'))]
                      for kind in ('offline', 'lockstep', 'sweep', 'realtime60')}
        for kind in ('offline', 'lockstep'):
            if not self.kinds[kind]:
                raise TablesError(f'{folder}: no {kind}-*.json file')

    def median(self, kind: str, *keys: str) -> float:
        """
        Return the median over the files of one kind of the value at a key path.

        :param kind: offline, lockstep, sweep or realtime60.
        :param keys: the path of the value in each file.
        :return: the median.
        :raises TablesError: when a file lacks the value.
        """
        return statistics.median(self.values(kind, *keys))

    def values(self, kind: str, *keys: str) -> list:
        """
        Return the value at a key path in every file of one kind.

        :param kind: offline, lockstep, sweep or realtime60.
        :param keys: the path of the value in each file.
        :return: one value per file.
        :raises TablesError: when a file lacks the value.
        """
        found = []
        for data in self.kinds[kind]:
            value = data
            for key in keys:
                if not isinstance(value, dict) or key not in value:
                    raise TablesError(f'{self.folder}: a {kind} file has no {".".join(keys)}')
                value = value[key]
            found.append(value)
        return found

    def loads(self, kinds: Sequence[str]) -> list[float]:
        """
        Return the 1-minute load averages at the start and end of every invocation of kinds.

        :param kinds: which files (offline, lockstep, sweep, realtime60).
        :return: the load averages.
        """
        loads = []
        for kind in kinds:
            for data in self.kinds[kind]:
                start = data.get('load_average_start') or data.get('machine', {}).get(
                    'load_average')
                for load in (start, data.get('load_average_end')):
                    if load:
                        loads.append(float(load[0]))
        return loads


def _read(path: pathlib.Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as error:
        raise TablesError(f'{path}: missing') from error
    except json.JSONDecodeError as error:
        raise TablesError(f'{path}: not JSON ({error})') from error


def _pair(now: str, before: Optional[str]) -> str:
    return now if before is None else f'{now} ({before})'


class Table:
    """Rows of one table: label, the measured value (and the one before), target."""

    def __init__(self, current: Campaign, before: Optional[Campaign]) -> None:
        """
        Start an empty table.

        :param current: the campaign measured.
        :param before: the campaign in parentheses, or None.
        """
        self.current, self.before = current, before
        self.rows: list[str] = []

    def row(self, label: str, render: Callable[[Campaign], str], target: str = '') -> None:
        """
        Add a row rendered from both campaigns.

        :param label: first column.
        :param render: campaign -> the measured cell.
        :param target: last column.
        """
        before = None
        if self.before is not None:
            try:
                before = render(self.before)
            except TablesError:  # not measured before (e.g. no sweep): the value alone
                before = None
        self.rows.append(f'| {label} | {_pair(render(self.current), before)} | {target} |')


def _cell(values: Sequence[float], form: str, best: Callable = min) -> str:
    """
    Format the median of per-invocation values, with the best one in brackets.

    This machine's speed jumps by up to 2x between and within invocations (bench/README.md),
    and noise only ever adds time: the best invocation shows what the code can do, the median
    what a run meets.

    :param values: one value per invocation.
    :param form: format of one value, e.g. '{:.0f}'.
    :param best: min for times and ratios to a floor, max for real-time factors.
    :return: 'median [best]' (only the value when there is one invocation).
    """
    text = form.format(statistics.median(values))
    return text if len(values) < 2 else f'{text} [{form.format(best(values))}]'


def _paired_ratio_cell(campaign: Campaign, run: str) -> str:
    """
    Format loop / floor timed before each loop repeat: median over the invocations [best].

    Each invocation reports the median of its repeats' ratios (``paired_floor_ratio_median``
    of ``benchmark_offline.real_time_factor``); files without it (an older script) give "-".
    """
    ratios = [data['rtf'][run]['paired_floor_ratio_median']
              for data in campaign.kinds['offline']
              if 'paired_floor_ratio_median' in data['rtf'][run]]
    if not ratios:
        return '-'
    if len(ratios) < 2:
        return f'{ratios[0]:.1f}'
    return f'{statistics.median(ratios):.1f} [{min(ratios):.1f}]'


def _floor_ratio_cell(campaign: Campaign, run: str, clock: str) -> str:
    """
    Format loop / floor: the median of the invocations' ratios [fastest loop / fastest floor].

    The best of a ratio would pick an invocation whose floor happened to be slow; the ratio of
    the two bests compares what the loop and the floor each do on the machine at its fastest.
    """
    from benchmark_offline import cpu_us_per_step, floor_ratios, FLOOR_PLANTS
    index = 0 if clock == 'wall' else 1
    ratios = [floor_ratios(data)[run][index] for data in campaign.kinds['offline']]
    if len(ratios) < 2:
        return f'{ratios[0]:.1f}'
    plant = FLOOR_PLANTS[run]
    steps, floors = [], []
    for data in campaign.kinds['offline']:
        row = data['rtf'][run]
        if clock == 'wall':
            steps.append(row['wall_us_per_step'])
            floors.append(data['floor']['floor_us_per_step'][plant])
        else:
            steps.append(cpu_us_per_step(row))
            floors.append(data['floor']['floor_cpu_us_per_step'][plant])
    return f'{statistics.median(ratios):.1f} [{min(steps) / min(floors):.1f}]'


def _per_run(campaign: Campaign, *keys: str, form: str = '{:.0f}', best: Callable = min,
             runs: Sequence[str] = ('nurbs_realistic', 'nurbs_ideal')) -> str:
    return ' / '.join(_cell(campaign.values('offline', 'rtf', run, *keys), form, best)
                      for run in runs)


def offline_table(current: Campaign, before: Optional[Campaign]) -> list[str]:
    """
    Render the offline closed-loop table.

    :param current: the campaign measured.
    :param before: the campaign in parentheses, or None.
    :return: the table's lines.
    """
    table = Table(current, before)
    per_call = ('offline', 'per_call', 'per_call_us')
    for run in ('nurbs_realistic', 'nurbs_ideal'):
        table.row(f'wall time per control step / floor, `{run}`',
                  lambda c, run=run: _floor_ratio_cell(c, run, 'wall'), '<= 3')
    for run in ('nurbs_realistic', 'nurbs_ideal'):
        table.row(f'wall time per control step / floor timed just before each repeat, `{run}`',
                  lambda c, run=run: _paired_ratio_cell(c, run), '<= 3')
    table.row('CPU time per control step / CPU-time floor, `nurbs_realistic` / `nurbs_ideal`',
              lambda c: ' / '.join(_floor_ratio_cell(c, run, 'cpu')
                                   for run in ('nurbs_realistic', 'nurbs_ideal')), '<= 3')
    table.row('wall time per control step, `nurbs_realistic` / `nurbs_ideal`',
              lambda c: _per_run(c, 'wall_us_per_step') + ' us')
    if before is not None and len(before.kinds['offline']) == len(current.kinds['offline']):
        table.rows.append('| wall time per control step, this tree / the one before, median of '
                          'the invocations paired in running order, `nurbs_realistic` / '
                          f'`nurbs_ideal` | {_paired(current, before)} | |')
    table.row('floor per control step (the library calls), realistic / ideal plant',
              lambda c: ' / '.join(
                  _cell(c.values('offline', 'floor', 'floor_us_per_step', plant), '{:.0f}')
                  for plant in ('realistic', 'ideal')) + ' us')
    table.row('real-time factor, `nurbs_realistic` / `nurbs_ideal`',
              lambda c: _per_run(c, 'rtf_median', form='{:.2f}', best=max), '>= 10')
    table.row('NURBS point + 2 derivatives, ours',
              lambda c: _cell(c.values(*per_call, 'nurbs_eval_ours', 'median_us'), '{:.2f}')
              + ' us')
    table.row('same through bare scipy (BSpline in homogeneous coordinates)',
              lambda c: f'{c.median("offline", "per_call", "ratios_to_ours", "scipy"):.1f}x ours',
              '>= 4x')
    table.row('same through geomdl',
              lambda c: f'{c.median("offline", "per_call", "ratios_to_ours", "geomdl"):.1f}x '
              'ours', '>= 10x')
    table.row('foot-point tracker update, commanded NURBS / exact lemniscate',
              lambda c: ' / '.join(
                  _cell(c.values(*per_call, name, 'median_us'), '{:.1f}')
                  for name in ('foot_point_update', 'foot_point_update_exact_lemniscate'))
              + ' us')
    table.row("controller step (`ControllerStack.step`, the node's validating entry)",
              lambda c: _cell(c.values(*per_call, 'controller_stack_step', 'median_us'),
                              '{:.0f}') + ' us')
    table.row('plant, one control period, ideal / realistic',
              lambda c: ' / '.join(_cell(c.values(*per_call, name, 'median_us'), '{:.0f}')
                                   for name in ('plant_step_ideal', 'plant_step_realistic'))
              + ' us')
    table.row('curve-dependent cost per step, 31600 / 316 control points',
              lambda c: f'{c.median("offline", "scaling", "ratio_last_first"):.2f}x', '<= 1.5x')
    return table.rows


def _paired(current: Campaign, before: Campaign) -> str:
    # The machine's speed drifts over minutes: a ratio within each alternating pair cancels
    # most of it, where the medians of each side do not.
    cells = []
    for run in ('nurbs_realistic', 'nurbs_ideal'):
        ratios = [now['rtf'][run]['wall_us_per_step'] / then['rtf'][run]['wall_us_per_step']
                  for now, then in zip(current.kinds['offline'], before.kinds['offline'])]
        cells.append(f'{statistics.median(ratios):.2f}')
    return ' / '.join(cells)


def _cycle_cell(campaign: Campaign) -> str:
    ratios = campaign.values(*EVENTS, 'floor_ratio')
    cycles, floors = campaign.values(*EVENTS, 'cycle_us'), campaign.values(*EVENTS, 'floor_us')
    best = f' [{min(cycles) / min(floors):.2f}x]' if len(ratios) > 1 else ''
    return (f'{statistics.median(ratios):.2f}x{best} (cycle {_cell(cycles, "{:.0f}")} us, '
            f'floor {_cell(floors, "{:.0f}")} us)')


def _sweep_cells(campaign: Campaign, key: str, render: Callable[[Any], str]) -> str:
    if not campaign.kinds['sweep']:
        raise TablesError(f'{campaign.folder}: no sweep-*.json file')
    rates = campaign.kinds['sweep'][0]['sweep']['rates']
    return ' / '.join(
        render(statistics.median(campaign.values('sweep', 'sweep', 'rates', hz, 'variants',
                                                 'events', 'median', key)))
        for hz in rates)


def graph_table(current: Campaign, before: Optional[Campaign]) -> list[str]:
    """
    Render the node-graph table.

    :param current: the campaign measured.
    :param before: the campaign in parentheses, or None.
    :return: the table's lines.
    """
    table = Table(current, before)
    table.row('lockstep real-time factor, `nurbs_realistic`, EventsExecutor',
              lambda c: _cell(c.values(*EVENTS, 'real_time_factor'), '{:.2f}', max))
    table.row('graph RTF / offline RTF in the same invocation',
              lambda c: _cell(c.values(*EVENTS, 'rtf_ratio'), '{:.2f}', max), '>= 0.7')
    table.row('lockstep cycle / floor (floor: ping-pong + `ControllerStack.step` + plant step)',
              _cycle_cell, '<= 1.5x')
    table.row('CPU per step: ' + ', '.join(NODES),
              lambda c: ', '.join(_cell(c.values(*EVENTS, 'cpu_us_per_step', n), '{:.0f}')
                                  for n in NODES) + ' us')
    table.row('lost messages (every bag checked as `analyze` reads it)',
              lambda c: f'{sum(c.values(*EVENTS, "messages_lost"))} in '
              f'{len(c.kinds["lockstep"])} runs', '0')
    if current.kinds['sweep']:
        rates = ' / '.join(current.kinds['sweep'][0]['sweep']['rates'])
        table.row(f'real time, {rates} Hz: missed deadlines',
                  lambda c: _sweep_cells(c, 'missed_fraction', lambda v: f'{100 * v:.2f} %'),
                  '<= 0.1 %')
        table.row('real time, same rates: command latency p99',
                  lambda c: _sweep_cells(c, 'latency_p99_ms', lambda v: f'{v:.1f} ms'),
                  '<= 2 periods')
        table.row('real time, same rates: messages lost to the recorder',
                  lambda c: _sweep_cells(c, 'messages_lost', lambda v: f'{v:.0f}'), '0')
        table.row('highest rate meeting the real-time bound on this machine',
                  lambda c: f'**{_highest_rate(c)}**', '1000 Hz')
    if current.kinds['realtime60']:
        table.row('real time, 60 s at 1 kHz with the recorder', _realtime60,
                  '<= 0.1 %, <= 2 ms')
    return table.rows


def _highest_rate(campaign: Campaign) -> str:
    if not campaign.kinds['sweep']:
        raise TablesError(f'{campaign.folder}: no sweep-*.json file')
    rates = campaign.values('sweep', 'sweep', 'highest_rate_meeting_bound', 'events')
    rate = statistics.median([r or 0 for r in rates])
    return f'{rate:.0f} Hz' if rate else 'none'


def _realtime60(campaign: Campaign) -> str:
    if not campaign.kinds['realtime60']:
        raise TablesError(f'{campaign.folder}: no realtime60-*.json file')
    data = campaign.kinds['realtime60'][0]['sweep']['rates']
    (hz, rate), = data.items()
    median = rate['variants']['events']['median']
    safe = ', safe state' if median['safe_state_steps'] else ''
    return (f'{100 * median["missed_fraction"]:.2f} % missed, p99 '
            f'{median["latency_p99_ms"]:.1f} ms{safe}')


def caption(name: str, current: Campaign, before: Optional[Campaign]) -> str:
    """
    Return the header cell of a table: what was measured, where and when.

    :param name: offline or graph.
    :param current: the campaign measured.
    :param before: the campaign in parentheses, or None.
    :return: the cell's text.
    """
    kinds = ('offline',) if name == 'offline' else ('lockstep', 'sweep', 'realtime60')
    loads = current.loads(kinds)
    what = ('offline closed loop (1 kHz control, 5 kHz plant, true contour error every step), '
            f'{len(current.kinds["offline"])} invocations' if name == 'offline' else
            'node graph (four processes, 1 kHz control), lockstep: '
            f'{len(current.kinds["lockstep"])} invocations')
    where = f'at {_commit(current, kinds[0])}, {current.meta.get("date", "?")}'
    if before is not None:
        where += ', alternating with the tree before it (in parentheses)'
    load = f', load {min(loads):.1f}-{max(loads):.1f}' if loads else ''
    return f'{what} {where}{load}'


def _commit(campaign: Campaign, kind: str) -> str:
    # meta.json: "commit", or "commits": {kind: commit} where kinds were measured apart.
    return campaign.meta.get('commits', {}).get(kind, campaign.meta.get('commit', '?'))


def render(name: str, current: Campaign, before: Optional[Campaign]) -> str:
    """
    Render one table as Markdown.

    :param name: offline or graph.
    :param current: the campaign measured.
    :param before: the campaign in parentheses, or None.
    :return: the table, one line per row, with a trailing newline.
    """
    rows = (offline_table if name == 'offline' else graph_table)(current, before)
    lines = [f'| {caption(name, current, before)} | measured | target |', '|---|---:|---:|']
    return '\n'.join(lines + rows) + '\n'


def summary(current: Campaign, before: Optional[Campaign]) -> str:
    """
    Render the README's summary: the rows of SUMMARY_ROWS, cell for cell as in the full tables.

    :param current: the campaign measured.
    :param before: the campaign in parentheses, or None.
    :return: the table, one line per row, with a trailing newline.
    :raises TablesError: when a summary row is in neither table.
    """
    rows = {'offline': offline_table(current, before), 'graph': graph_table(current, before)}
    lines = []
    for table, label in SUMMARY_ROWS:
        found = [row for row in rows[table] if row.startswith(f'| {label}')]
        if len(found) != 1:
            raise TablesError(f'the {table} table has {len(found)} rows starting {label!r}')
        lines.append(found[0])
    commits = sorted({_commit(current, 'offline'), _commit(current, 'lockstep')})
    where = f'at {", ".join(commits)}, {current.meta.get("date", "?")}'
    if before is not None:
        where += ', the tree before it in parentheses'
    head = (f'| medians over the invocations [the best] {where}; all rows: '
            '`doc/performance.md` | measured | target |')
    return '\n'.join([head, '|---|---:|---:|'] + lines) + '\n'


def _marker(name: str) -> 're.Pattern[str]':
    return re.compile(rf'(<!-- bench-table:{name} -->\n)(.*?)(<!-- /bench-table:{name} -->)',
                      re.DOTALL)


def rewrite(readme: str, tables: dict[str, str]) -> str:
    """
    Replace the generated blocks of a Markdown file.

    :param readme: the file's text.
    :param tables: name -> rendered table.
    :return: the new text.
    :raises TablesError: when a block's markers are missing.
    """
    for name, table in tables.items():
        pattern = _marker(name)
        if not pattern.search(readme):
            raise TablesError(f'no <!-- bench-table:{name} --> ... '
                              f'<!-- /bench-table:{name} --> block')
        readme = pattern.sub(lambda match: match.group(1) + table + match.group(3), readme)
    return readme


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Write, check or print the tables.

    :param argv: command line arguments; None for sys.argv.
    :return: 0, 1 when --check finds a difference, 2 on unusable input.
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--results', type=pathlib.Path, default=RESULTS / 'current')
    parser.add_argument('--before', type=pathlib.Path, default=RESULTS / 'before',
                        help='the campaign in parentheses (skipped when the folder is absent)')
    parser.add_argument('--readme', type=pathlib.Path, default=REPO / 'README.md')
    parser.add_argument('--doc', type=pathlib.Path, default=REPO / 'doc' / 'performance.md',
                        help='the file of the full tables')
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument('--write', action='store_true')
    action.add_argument('--check', action='store_true')
    action.add_argument('--print', action='store_true')
    args = parser.parse_args(argv)
    try:
        current = Campaign(args.results)
        before = Campaign(args.before) if args.before.is_dir() else None
        tables = {name: render(name, current, before) for name in TABLES}
        short = {'summary': summary(current, before)}
        if args.print:
            print('\n'.join([*tables.values(), *short.values()]))
            return 0
        files = {args.readme: short, args.doc: tables}
        texts = {path: path.read_text() for path in files}
        new = {}
        for path, blocks in files.items():
            try:
                new[path] = rewrite(texts[path], blocks)
            except TablesError as error:
                raise TablesError(f'{path}: {error}') from error
    except (TablesError, OSError) as error:
        print(f'readme_tables: {error}', file=sys.stderr)
        return 2
    if args.write:
        for path, text in new.items():
            path.write_text(text)
        return 0
    differ = [str(path) for path in files if new[path] != texts[path]]
    if differ:
        print(f'readme_tables: the tables in {" and ".join(differ)} differ from '
              f'{args.results}; run bench/readme_tables.py --write', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
