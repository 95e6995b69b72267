"""robot_sim's one commander and the experiment_config check, as plain code (issue 25, 2/2b)."""

from sr4c_contour.core.experiment.run_digest import run_digest
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.ros.commander import Commanders, Verdict
from sr4c_contour.ros.conversions import (experiment_config_yaml, Origin, origin_text,
                                          parse_origin)
from sr4c_contour.ros.run_check import config_mismatch


class Log:
    """A logger that keeps what it was told."""

    def __init__(self) -> None:
        """Start empty."""
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        """Keep an info line."""
        self.lines.append(('info', text))

    def error(self, text: str) -> None:
        """Keep an error line."""
        self.lines.append(('error', text))


def test_an_origin_reads_back_and_any_other_text_is_a_sender():
    """sender=... run=... round trips; '' and foreign text are origins without a run."""
    text = origin_text('/controller', 'abc123def456')
    assert text == 'sender=/controller run=abc123def456'
    assert parse_origin(text) == Origin('/controller', 'abc123def456')
    assert parse_origin(text).text == text
    assert parse_origin('') == Origin('')
    assert parse_origin('base_link') == Origin('base_link')
    assert parse_origin('sender=/c run=x extra=1') == Origin('sender=/c run=x extra=1')


def test_the_first_commander_is_obeyed_and_a_second_is_refused_and_counted():
    """Two controllers: the first to command stays the commander; the other is counted."""
    log = Log()
    commanders = Commanders('d1', log)
    first, second = origin_text('/controller', 'd1'), origin_text('/controller2', 'd1')
    assert commanders.admit(first) and commanders.admit(first)
    assert not commanders.contested
    assert not commanders.admit(second) and not commanders.admit(second)
    assert commanders.foreign == {second: 2} and commanders.contested
    assert commanders.admit(first)  # the commander is still obeyed
    errors = [text for kind, text in log.lines if kind == 'error']
    assert len(errors) == 1 and "'sender=/controller2 run=d1'" in errors[0]  # warned once
    assert commanders.values()['foreign_commands'] == 2
    assert '2 from' in commanders.describe() and 'refused' in commanders.describe()


def test_a_command_of_another_run_is_a_refusal_and_a_second_publisher_a_contest():
    """Another run's digest: OTHER_RUN and a reason; two publishers in the graph: contested."""
    commanders = Commanders('d1', Log())
    assert commanders.check(origin_text('/controller', 'd2')) is Verdict.OTHER_RUN
    assert not commanders.admit(origin_text('/controller', 'd2'))
    assert 'another run' in commanders.refusal and commanders.commander is None
    same_name_twice = Commanders('d1', Log())
    assert same_name_twice.admit(origin_text('/controller', 'd1'))
    same_name_twice.count_publishers('/joint_effort_command', 1)
    assert not same_name_twice.contested
    same_name_twice.count_publishers('/joint_effort_command', 2)  # the same name, twice
    assert same_name_twice.contested and same_name_twice.values()['command_publishers_max'] == 2


def test_experiment_config_of_another_run_names_the_settings_that_differ():
    """The issue's case: robot_sim realistic, experiment_config ideal."""
    realistic = make_run_config('nurbs_realistic', {'plant': {'preset': 'realistic'}})
    ideal = make_run_config('nurbs_ideal', {})
    digest = run_digest(realistic.values)
    assert config_mismatch(experiment_config_yaml(realistic), realistic, digest, 'me') is None
    reason = config_mismatch(experiment_config_yaml(ideal), realistic, digest, 'this simulator')
    assert "plant.preset: 'ideal' there, 'realistic' here" in reason, reason
    assert f"run 'nurbs_ideal' (digest {run_digest(ideal.values)})" in reason
    assert 'give every node the same parameter file' in reason
    assert 'not a run configuration' in config_mismatch('[1, 2]', realistic, digest, 'me')
