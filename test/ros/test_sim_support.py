"""
robot_sim's bookkeeping without a node: rejections, /clock publishers, status levels, settings.

The protocol is a real :class:`StepProtocol` on a real plant of a short run, left in its
start-up state; the oracles are the counts fed in and the documented rules (the brake's
minimum of MIN_BRAKE_PERIODS control periods, the watchdog at a tenth of the command timeout).
"""

import dataclasses

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_setup import plan_run
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros.conversions import CommandRejection
from sr4c_contour.ros.node_support import MIN_BRAKE_PERIODS
from sr4c_contour.ros.sim_support import (
    check_brake, protocol_settings, REPUBLISH_PERIOD_S, SimConfigError, SimParameters,
    SimReport, watchdog_period_s)

PARAMETERS = SimParameters(mode='lockstep', command_timeout_s=1.0, startup_timeout_s=30.0,
                           brake_time_constant_s=0.05, safe_state_real_time_factor=1.0,
                           exit_when_done=True,
                           diagnostics_period_s=1.0, max_command_age_s=0.02)


@pytest.fixture(scope='module')
def run():
    """Return (config, setup) of a 0.03 s run on the ideal plant."""
    config = make_run_config('sim_support', {
        'path': {'a_mm': 5.0}, 'time_law': {'type': 'linear', 'duration_s': 0.03},
        'plant': {'preset': 'ideal'}})
    return config, plan_run(config)


def report_for(run, parameters: SimParameters = PARAMETERS) -> SimReport:
    """Return a SimReport on a fresh protocol of the run, in its start-up state."""
    config, setup = run
    protocol = StepProtocol(protocol_settings(parameters, config, setup.n_steps),
                            make_plant(config, setup.q0), lambda q, v: np.zeros(6), 0)
    return SimReport(protocol, parameters.mode)


def test_every_rejection_reason_has_a_counter_and_the_total_adds_up(run):
    """Counters for all members of the closed set; the summary names the non-zero ones."""
    report = report_for(run)
    for reason in (CommandRejection.NON_FINITE, CommandRejection.NON_FINITE,
                   CommandRejection.MALFORMED):
        report.reject(reason)
    counters = report.counters(0)
    assert {f'rejected_commands.{r}' for r in CommandRejection} <= set(counters)
    assert counters['rejected_commands'] == 3
    assert counters['rejected_commands.non_finite'] == 2
    assert counters['rejected_commands.malformed'] == 1
    assert counters['rejected_commands.wrong_length'] == 0
    assert '3 rejected commands (non_finite 2, malformed 1)' in report.summary(0)
    assert report.summary(0).startswith('run startup: 0/')


def test_a_second_clock_publisher_warns_once_and_turns_the_status_to_warn(run):
    """A new maximum is reported once; the status stays WARN after the publisher left."""
    report = report_for(run)
    level, message, values = report.status(0)
    assert level == DiagnosticStatus.OK and message.startswith('startup, step 0 of ')
    assert values['clock_publishers'] == 1 and values['state'] == 'startup'
    assert [report.count_clock_publishers(n) for n in (1, 2, 2, 1, 3)] == [
        False, True, False, False, True]
    level, _, values = report.status(0)
    assert level == DiagnosticStatus.WARN
    assert values['clock_publishers'] == 3 and values['clock_publishers_max'] == 3


def test_protocol_settings_follow_the_parameters(run):
    """Watchdog a tenth of the timeout (at most 50 ms); step 0 re-published on its tick."""
    config, setup = run
    settings = protocol_settings(PARAMETERS, config, setup.n_steps)
    assert watchdog_period_s(PARAMETERS) == 0.05
    assert abs(settings.republish_ns - (REPUBLISH_PERIOD_S - 0.025) * NS_PER_S) <= 1
    assert settings.command_timeout_ns == NS_PER_S and settings.n_steps == setup.n_steps
    fast = dataclasses.replace(PARAMETERS, command_timeout_s=0.2)
    assert watchdog_period_s(fast) == pytest.approx(0.02, rel=1e-12)


def test_brake_shorter_than_the_minimum_is_refused_by_name(run):
    """brake_time_constant_s must be at least MIN_BRAKE_PERIODS control periods."""
    config, _ = run
    minimum = MIN_BRAKE_PERIODS * config.control_period_s
    check_brake(minimum, config)
    with pytest.raises(SimConfigError, match="'brake_time_constant_s' = 0.005 s is shorter"):
        check_brake(0.5 * minimum, config)
