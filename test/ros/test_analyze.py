"""
Bag analysis without the node graph: an offline run published into a real error_logger.

A short offline run (linear time law, 0.2 s, ideal plant) is recorded with the true joint
positions of every step; a probe node publishes it as the contract messages (latched
experiment_config and path_definition, then setpoint, sim/true_joint_states,
contour_error_local and joint_effort_command stamped t_k) into an in-process error_logger.
record_from_bag must rebuild the offline record from the bag alone.
"""

import json
import shutil

from analyze_probe import DELIVERY_TIMEOUT_S, publish_run
import numpy as np
import pytest
from sr4c_contour.analysis import cli
from sr4c_contour.analysis.bag_reader import BagError
from sr4c_contour.analysis.bag_records import (
    BagRecordError, parse_experiment_config, record_from_bag)
from sr4c_contour.analysis.results import sample_curve, write_results
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.ros import topics
from sr4c_contour.ros.conversions import experiment_config_yaml
from std_msgs.msg import String
import yaml

# Every float goes through CDR as the same 8 bytes and record_from_bag recomputes FK and the
# foot points with the same code in the same order as run_closed_loop, so the records agree
# exactly; 1e-12 m (1 pm) only leaves room for a different summation order in a library.
TOLERANCE_M = 1e-12


def max_diff(a, b) -> float:
    """Return max |a - b| over all entries."""
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def test_bag_of_the_offline_run_reproduces_its_record(offline, graph, ros_context, tmp_path):
    """Contour and tracking errors from the bag equal the offline ones to 1e-12 m."""
    config, record, setup, _ = offline
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    # robot_sim re-publishes step 0 while the graph starts: a repeated, identical step
    publish_run(g, offline, [0, *range(setup.n_steps)], latched=False)
    g.close()

    rebuilt, info = record_from_bag(g.bag)
    assert info.complete and not info.truncated and info.notes == ()
    assert info.steps == tuple(range(setup.n_steps))
    assert all(not steps for steps in info.missing_steps.values())
    assert info.duplicate_messages['/sim/true_joint_states'] == 1
    assert all(not steps for steps in info.conflicting_steps.values())
    assert rebuilt.label == 'short_ideal' and rebuilt.path_name == 'nurbs'
    np.testing.assert_array_equal(rebuilt.t_s, record.t_s)
    assert max_diff(rebuilt.tracking_error_m, record.tracking_error_m) <= TOLERANCE_M
    assert max_diff(rebuilt.x_actual_m, record.x_actual_m) <= TOLERANCE_M
    assert max_diff(rebuilt.contour_error_commanded_m,
                    record.contour_error_commanded_m) <= TOLERANCE_M
    assert max_diff(rebuilt.contour_error_exact_m, record.contour_error_exact_m) <= TOLERANCE_M
    assert max_diff(rebuilt.contour_estimate_m, record.contour_estimate_m) <= TOLERANCE_M
    np.testing.assert_array_equal(rebuilt.u_desired, record.u_desired)
    np.testing.assert_array_equal(rebuilt.eps_local_m, record.eps_local_m)
    np.testing.assert_array_equal(rebuilt.tau_nm, record.tau_nm)
    assert rebuilt.metadata['config'] == record.metadata['config']
    assert rebuilt.metadata['max_condition_number'] == record.metadata['max_condition_number']
    # the errors are not trivially zero: the run has a contour error of some um
    assert 1e-6 < np.max(record.contour_error_commanded_m) < 1e-2

    # analyze writes the same tables as the offline experiment for the same record
    out = tmp_path / 'analysis'
    assert cli.main([str(g.bag), '--out', str(out)]) == 0
    offline_out = tmp_path / 'offline'
    _, files = write_results([record], offline_out,
                             {record.label: sample_curve(setup.commanded_path)},
                             sample_curve(setup.exact_path), {})
    assert (out / 'tables.txt').read_text() == (offline_out / 'tables.txt').read_text()
    assert files.figures  # the same figures, under the same names
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [p.name for p in offline_out.iterdir()] + ['graph_diagnostics.json'])
    results = json.loads((out / 'results.json').read_text())
    assert 'short_ideal' in json.dumps(results)
    # a directory of bags stands for the bags in it (here: just 'bag')
    assert cli.main([str(tmp_path), '--out', str(tmp_path / 'again')]) == 0
    assert (tmp_path / 'again' / 'tables.txt').read_text() == (out / 'tables.txt').read_text()


def test_truncated_bag_is_analysed_up_to_its_last_complete_step(offline, graph, ros_context):
    """A bag cut at step 120 (plus a truth sample of 121) gives 120 complete steps and notes."""
    config, record, setup, _ = offline
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    # step 50 lost its command; the run stops after robot_sim published the states of 121
    skip = {(topics.JOINT_EFFORT_COMMAND, 50), (topics.SETPOINT, 121),
            (topics.CONTOUR_ERROR_LOCAL, 121), (topics.JOINT_EFFORT_COMMAND, 121)}
    publish_run(g, offline, range(122), skip=skip, latched=False)
    g.close()

    rebuilt, info = record_from_bag(g.bag)
    assert info.truncated and not info.complete
    assert info.last_step == 120
    assert info.steps == tuple(k for k in range(121) if k != 50)
    assert info.missing_steps['/joint_effort_command'] == (50, 121)
    assert info.missing_steps['/setpoint'] == (121,)
    assert info.missing_steps['/sim/true_joint_states'] == ()
    notes = '\n'.join(info.notes)
    assert 'truncated: the last complete step is 120 of 300' in notes
    assert '2 steps missing in /joint_effort_command: 50, 121' in notes
    keep = np.array(info.steps)
    np.testing.assert_array_equal(rebuilt.t_s, record.t_s[keep])
    assert max_diff(rebuilt.contour_error_commanded_m,
                    record.contour_error_commanded_m[keep]) <= TOLERANCE_M
    assert max_diff(rebuilt.tracking_error_m, record.tracking_error_m[keep]) <= TOLERANCE_M
    assert rebuilt.metadata['source']['truncated'] is True


@pytest.mark.parametrize('published, missing', [
    ((), 'experiment_config'),
    ((topics.EXPERIMENT_CONFIG,), 'path_definition'),
])
def test_bag_without_config_or_path_is_a_clear_error(offline, graph, ros_context, tmp_path,
                                                     capsys, published, missing):
    """record_from_bag names the missing latched topic; analyze exits 2 with that message."""
    config = offline[0]
    g = graph()
    if topics.EXPERIMENT_CONFIG in published:
        g.publish(g.latched[topics.EXPERIMENT_CONFIG],
                  String(data=experiment_config_yaml(config)))
    g.start_logger(ros_context)
    publish_run(g, offline, range(3), latched=False)
    g.close()
    with pytest.raises(BagRecordError, match=f'topic /{missing} has no message'):
        record_from_bag(g.bag)
    assert cli.main([str(g.bag), '--out', str(tmp_path / 'out')]) == 2
    assert f'/{missing} has no message' in capsys.readouterr().err


def test_analyze_rejects_missing_bags_and_duplicate_runs(tmp_path, capsys):
    """A bag directory that does not exist, or a directory without metadata: exit code 2."""
    assert cli.main([str(tmp_path / 'nothing')]) == 2
    assert 'does not exist' in capsys.readouterr().err
    (tmp_path / 'unfinished').mkdir()
    (tmp_path / 'unfinished' / 'x.mcap').write_bytes(b'')
    assert cli.main([str(tmp_path / 'unfinished')]) == 2
    assert 'no metadata.yaml' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main([])


def test_experiment_config_round_trip_and_errors():
    """The experiment_config text gives back the run; malformed text names what is expected."""
    config = make_run_config('r', {'plant': {'preset': 'realistic'}, 'rates': {'control_hz': 500}})
    text = experiment_config_yaml(config)  # the node's format (one owner: conversions)
    assert yaml.safe_load(text) == {'name': 'r', **config.nested()}
    again = parse_experiment_config(text)
    assert again.name == 'r' and dict(again.values) == dict(config.values)
    nested = parse_experiment_config(yaml.safe_dump({'name': 'r', 'config': config.nested()}))
    assert dict(nested.values) == dict(config.values)
    with pytest.raises(BagRecordError, match="run name under 'name'"):
        parse_experiment_config('plant: {preset: ideal}\n')
    with pytest.raises(BagRecordError, match='must be a mapping'):
        parse_experiment_config('[1, 2]')
    with pytest.raises(BagRecordError, match="unknown key 'plant.presets'"):
        parse_experiment_config('name: r\nconfig: {plant: {presets: ideal}}\n')
    with pytest.raises(BagError):
        record_from_bag('/nonexistent/bag')


def test_analyze_reindex_reads_the_bag_a_crashed_recorder_left(offline, graph, ros_context,
                                                               tmp_path, capsys):
    """
    A copy of the open bag after a flush (what SIGKILL leaves) is refused, then reindexed.

    ``analyze --reindex`` rebuilds it and gives the tables of the cleanly closed bag.
    """
    _, _, setup, _ = offline
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    publish_run(g, offline, range(setup.n_steps), latched=False)
    assert g.spin_until(g.executor, lambda: all(
        g.logger.message_counts[topic] >= n for topic, n in g.sent.items()), DELIVERY_TIMEOUT_S)
    g.logger.flush()
    crashed = tmp_path / 'crashed' / 'bag'
    shutil.copytree(g.bag, crashed)
    g.close()
    capsys.readouterr()
    assert cli.main([str(crashed), '--out', str(tmp_path / 'refused')]) == 2
    assert 'no metadata.yaml' in capsys.readouterr().err
    assert cli.main(['--reindex', str(crashed.parent), '--out', str(tmp_path / 'out')]) == 0
    assert 'recovered' in capsys.readouterr().out
    assert cli.main([str(g.bag), '--out', str(tmp_path / 'clean')]) == 0
    assert (tmp_path / 'out' / 'tables.txt').read_text() == \
        (tmp_path / 'clean' / 'tables.txt').read_text()
