"""
``analyze``: read bags of node-graph runs and write the same results as the offline experiment.

``analyze BAG_DIR [BAG_DIR ...] [--out DIR]`` rebuilds each run's record from its bag
(:func:`sr4c_contour.analysis.bag_records.record_from_bag`: truth from ``sim/true_joint_states``,
contour errors recomputed), prints the Table 3/4 shaped comparison and writes tables, JSON,
records and figures with :func:`sr4c_contour.analysis.results.write_results`, exactly as
``experiment`` does for the in-process runs. robot_sim's last diagnostics found in a bag
(timeouts, rejected commands, real-time factor, ...) are printed and stored in
``graph_diagnostics.json`` and ``results.json``. A directory that holds bag directories (such as
``run_graph.sh``'s ``OUT/bags``) stands for all of them (companion ``*_view`` bags excepted).
``--reindex`` first rebuilds bags that their recorder did not close (no ``metadata.yaml`` or an
MCAP file without footer), as the ``reindex`` command does
(:mod:`sr4c_contour.analysis.reindex`).

``--view`` also writes, beside each bag ``BAG``, the companion bag ``BAG_view`` for 3-D viewers
(TF, robot_description, markers, contour error; :mod:`sr4c_contour.analysis.view`);
``--animate`` writes ``OUT/animation_RUN.gif`` and one frame of it as
``OUT/animation_RUN.png`` (:mod:`sr4c_contour.analysis.animate`).

``analyze --sweep DIR`` draws the map and the table of best points of a sweep directory
written by ``experiment sweep`` (:mod:`sr4c_contour.analysis.sweep_maps`) instead.

Exit codes: 0 on success, 2 for bad input (a missing or unfinished bag, a bag without
``experiment_config`` or ``path_definition``, two bags of the same run).
"""

import argparse
import json
import pathlib
import sys
from typing import Sequence

from sr4c_contour.analysis.animate import render_animation
from sr4c_contour.analysis.bag_reader import BagError
from sr4c_contour.analysis.bag_records import BagRun, record_from_bag
from sr4c_contour.analysis.errors import AnalyzeInputError
from sr4c_contour.analysis.reindex import describe, is_complete, reindex
from sr4c_contour.analysis.results import sample_curve, write_results
from sr4c_contour.analysis.sweep_maps import write_sweep_report
from sr4c_contour.analysis.view import read_run_kinematics, VIEW_SUFFIX, write_view
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.run_record import RunRecord

EXIT_OK = 0
EXIT_BAD_INPUT = 2
DEFAULT_OUT = 'results/analysis'


def _is_bag(path: pathlib.Path, unclosed: bool) -> bool:
    return (path / 'metadata.yaml').is_file() or (unclosed and any(path.glob('*.mcap')))


def expand_bag_dirs(paths: Sequence[str], unclosed: bool = False) -> list[pathlib.Path]:
    """
    Return the bag directories named on the command line, expanding directories of bags.

    :param paths: bag directories, or directories whose subdirectories are bags.
    :param unclosed: count a directory with an MCAP file but no metadata.yaml as a bag.
    :return: the bag directories, in the given order (subdirectories sorted by name; companion
        bags of ``--view``, named ``*_view``, are not recordings and are left out).
    """
    bags = []
    for text in paths:
        path = pathlib.Path(text)
        children = sorted(p for p in path.iterdir() if p.is_dir() and _is_bag(p, unclosed)
                          and not p.name.endswith(VIEW_SUFFIX)) \
            if path.is_dir() and not _is_bag(path, unclosed) else []
        bags.extend(children or [path])
    return bags


def read_runs(bags: Sequence[pathlib.Path], namespace: str = '/'
              ) -> list[tuple[RunRecord, BagRun]]:
    """
    Rebuild the record of every bag.

    :param bags: bag directories.
    :param namespace: namespace the graph ran in.
    :return: (record, bag information) per bag.
    :raises AnalyzeInputError: when two bags hold the same run (labels must be unique).
    :raises BagError: for a missing or unfinished bag.
    :raises BagRecordError: for a bag that lacks what a record needs.
    """
    runs, seen = [], {}
    for bag in bags:
        record, info = record_from_bag(bag, namespace=namespace)
        if record.label in seen:
            raise AnalyzeInputError(f'bags {str(seen[record.label])!r} and {str(bag)!r} both '
                                    f'hold run {record.label!r}; give one bag per run')
        seen[record.label] = bag
        runs.append((record, info))
    return runs


def format_bag_summary(record: RunRecord, info: BagRun) -> str:
    """
    Describe what a bag held: steps, truncation, missing steps and robot_sim's diagnostics.

    :param record: the record built from the bag.
    :param info: what else the bag said.
    :return: a few lines of text.
    """
    state = 'complete' if info.complete else ('TRUNCATED' if info.truncated else 'INCOMPLETE')
    lines = [f'{record.label}: {info.bag_dir} -- {len(info.steps)} of {info.n_steps_expected} '
             f'steps ({state}), t = {record.t_s[0]:.6g}..{record.t_s[-1]:.6g} s']
    lines += [f'  note: {note}' for note in info.notes]
    diagnostics = info.graph_diagnostics
    if not diagnostics:
        lines.append('  robot_sim diagnostics: none in the bag')
    for name, status in diagnostics.items():
        values = ', '.join(f'{k}={v}' for k, v in status['values'].items())
        lines.append(f'  {name} [level {status["level"]}] {status["message"]}'
                     + (f': {values}' if values else ''))
    return '\n'.join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """
    Analyse bags of node-graph runs.

    :param argv: command-line arguments without the program name.
    :return: process exit code (2 for bad input).
    """
    parser = argparse.ArgumentParser(prog='analyze', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='*', metavar='BAG_DIR',
                        help='bag directories written by error_logger (or directories of them)')
    parser.add_argument('--sweep', metavar='DIR', help='draw the map and the best points of '
                        'a sweep directory (experiment sweep) instead of reading bags')
    parser.add_argument('--out', default=DEFAULT_OUT, help='output directory (default: '
                        f'{DEFAULT_OUT})')
    parser.add_argument('--namespace', default='/', help='namespace the graph ran in')
    parser.add_argument('--reindex', action='store_true',
                        help='first rebuild bags whose recorder did not close them (see reindex)')
    parser.add_argument('--view', action='store_true', help='also write BAG_view beside each '
                        'bag: TF, robot_description, markers and the contour error for '
                        'Foxglove, RViz (ros2 bag play) and PlotJuggler')
    parser.add_argument('--animate', action='store_true', help='also write '
                        'OUT/animation_RUN.gif (arm, path, error-coloured trace) per bag')
    args = parser.parse_args(argv)
    if args.sweep is not None:
        return _sweep_report(args.sweep, args.bags)
    if not args.bags:
        parser.error('give at least one BAG_DIR (or --sweep DIR)')
    try:
        bags = expand_bag_dirs(args.bags, unclosed=args.reindex)
        for bag in bags if args.reindex else ():
            if bag.is_dir() and not is_complete(bag):
                print(describe(reindex(bag)))
        runs = read_runs(bags, args.namespace)
        records = [record for record, _ in runs]
        commanded = {record.label: sample_curve(info.setup.commanded_path)
                     for record, info in runs}
        exact = next((sample_curve(info.setup.exact_path) for _, info in runs
                      if info.setup.exact_path is not None), None)
        diagnostics = {record.label: info.graph_diagnostics for record, info in runs}
        metadata = {
            'source': 'bags', 'bags': {r.label: str(i.bag_dir) for r, i in runs},
            'runs': {r.label: i.config.nested() for r, i in runs},
            'bag_notes': {r.label: list(i.notes) for r, i in runs},
            'graph_diagnostics': diagnostics}
        text, files = write_results(records, args.out, commanded, exact, metadata)
        extra = _write_views(bags, [r.label for r in records], args)
    except (BagError, ValueError, OSError) as error:
        print(f'analyze: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    out = pathlib.Path(args.out)
    diagnostics_json = out / 'graph_diagnostics.json'
    diagnostics_json.write_text(json.dumps(diagnostics, indent=2) + '\n')
    for record, info in runs:
        print(format_bag_summary(record, info))
    print()
    print(text)
    print(f'\nwrote {files.tables_txt}, {files.results_json}, {diagnostics_json}, '
          f'{len(files.records)} records and {len(files.figures)} figures to {out}')
    for line in extra:
        print(line)
    return EXIT_OK


def _sweep_report(out_dir: str, bags: Sequence[str]) -> int:
    """Draw a sweep's map and best points (``--sweep``)."""
    if bags:
        print('analyze: --sweep takes no BAG_DIR', file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        report = write_sweep_report(out_dir)
    except (Sr4cError, OSError) as error:
        print(f'analyze: {error}', file=sys.stderr)
        return EXIT_BAD_INPUT
    print(report.text)
    print('wrote ' + ', '.join(str(path) for path in report.files))
    return EXIT_OK


def _write_views(bags: Sequence[pathlib.Path], labels: Sequence[str],
                 args: argparse.Namespace) -> list[str]:
    """Write the companion bags and animations that --view and --animate ask for."""
    lines = []
    for bag, label in zip(bags, labels):
        if args.view:
            summary = write_view(bag, namespace=args.namespace)
            counts = ', '.join(f'{t} {n}' for t, n in summary.message_counts.items())
            lines.append(f'wrote {summary.path} ({counts})')
        if args.animate:
            gif = pathlib.Path(args.out) / f'animation_{label}.gif'
            run = read_run_kinematics(bag, namespace=args.namespace)
            render_animation(run, gif, frame_png=gif.with_suffix('.png'))
            lines.append(f'wrote {gif} and {gif.with_suffix(".png")}')
    return lines


if __name__ == '__main__':
    sys.exit(main())
