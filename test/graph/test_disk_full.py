"""
Issue 25, item 6: a recording that runs out of room is not a result, and says so.

error_logger, trajectory, robot_sim and controller run as processes (lockstep, 2.1 s run);
the recorder's files are limited to 1 MiB (``ulimit -f``: the kernel refuses a write past it,
EFBIG, as a full disk refuses one with ENOSPC; making a small filesystem needs root). Before,
the logger died with a traceback and ``analyze --reindex`` exited 0 on a bag holding a part of
its steps. Now the logger says why it stopped and exits 3, the run goes on (robot_sim exit 0),
and ``analyze --reindex`` rebuilds the bag, writes its tables and exits 3: not a result.
"""

from sr4c_contour.analysis import cli

GRAPH_RUN_TIMEOUT_S = 240.0   # 2101 lockstep steps on a loaded machine
EXIT_TIMEOUT_S = 15.0
N_STEPS = 2101
FILE_LIMIT_KIB = 1024  # the bag of this run is about 2.5 MB
FLUSH_PERIOD_S = 0.1  # chunks of steps close before the limit, however fast the machine runs
LIMITED = ('bash', '-c', f'ulimit -f {FILE_LIMIT_KIB} && exec "$0" "$@"')


def test_a_recorder_out_of_room_exits_3_and_its_bag_is_no_result(
        recorded_graph, graph_watch, spin_until, tmp_path, capsys):
    """The logger stops at 1 MiB with exit 3; robot_sim completes; analyze --reindex: 3."""
    watch, executor = graph_watch
    graph = recorded_graph(duration_s=2.0, logger_prefix=LIMITED,
                           logger={'flush_period_s': FLUSH_PERIOD_S})
    logger, sim, logs, bag = graph.logger, graph.sim, graph.logs, graph.bag
    watch.open_gate()
    assert logger.wait(GRAPH_RUN_TIMEOUT_S) == 3, logs()
    output = logger.output()
    assert 'cannot write the bag' in output and 'File too large (EFBIG)' in output, output
    assert 'the bag is incomplete, `reindex BAG_DIR` rebuilds it' in output, output
    assert 'Traceback' not in output, output
    assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs()
    assert sim.wait(EXIT_TIMEOUT_S) == 0, logs()
    assert f'run complete: {N_STEPS}/{N_STEPS} steps' in sim.output(), logs()

    capsys.readouterr()
    assert cli.main(['--reindex', str(bag), '--out', str(tmp_path / 'out')]) == 3
    out, err = capsys.readouterr()
    assert 'rebuilt metadata.yaml' in out, out
    assert 'is NOT a result: the bag holds' in err and f'of {N_STEPS} steps' in err, err
    assert (tmp_path / 'out' / 'tables.txt').is_file()
