"""When the next run's nodes start and at what priority (supervisor.runner), and the CLI."""

import pytest
from sr4c_contour.supervisor.attempt import AttemptState, Phase
from sr4c_contour.supervisor.cli import domain_ids, parse_arguments, UsageError
from sr4c_contour.supervisor.runner import may_start, nice_for, PREPARE_LEAD_S, PREPARE_NICE

STARTING = AttemptState(Phase.STARTING, False, False)
STEPPING = AttemptState(Phase.STEPPING, True, True, 1.0)
JUST_RELEASED = AttemptState(Phase.STEPPING, True, True, None, 0.1)   # no report yet
SILENT = AttemptState(Phase.STEPPING, True, True, None, 60.0)         # no report at all
ENDING = AttemptState(Phase.STEPPING, True, False)      # lockstep over, robot_sim not exited
STOPPING = AttemptState(Phase.STOPPING, True, False)
FAILED_EARLY = AttemptState(Phase.STOPPING, False, False)
LONG = AttemptState(Phase.STEPPING, True, True, PREPARE_LEAD_S + 1.0)
ENDS_SOON = AttemptState(Phase.STEPPING, True, True, PREPARE_LEAD_S - 1.0)


@pytest.mark.parametrize('prepare, states, free, expected', [
    ('lockstep', [], True, True),
    ('lockstep', [STEPPING], True, True),            # prepared during the lockstep
    ('lockstep', [STEPPING], False, False),          # but only on a free domain
    ('lockstep', [LONG], True, False),               # not long before its turn
    ('lockstep', [ENDS_SOON], True, True),
    ('lockstep', [JUST_RELEASED], True, False),      # its remaining time is not known yet
    ('lockstep', [SILENT], True, True),
    ('lockstep', [STEPPING, STARTING], True, False),  # one prepared at a time
    ('end', [STEPPING], True, False),
    ('end', [ENDING], True, True),                   # the lockstep has ended
    ('end', [STOPPING], True, True),
    ('end', [FAILED_EARLY], True, False),
    ('never', [STOPPING], True, False),
    ('never', [], True, True),
])
def test_may_start(prepare, states, free, expected):
    """Each policy's rule."""
    assert may_start(prepare, states, free) is expected


def test_nice_for():
    """Only nodes started while another lockstep runs, under 'lockstep', start niced."""
    assert nice_for('lockstep', [STEPPING]) == PREPARE_NICE
    assert nice_for('lockstep', [ENDING]) == 0 and nice_for('end', [STEPPING]) == 0


def test_arguments_as_run_graph_sh_took_them():
    """SCENARIO, --runs, --out in either spelling; defaults."""
    args = parse_arguments(['s.yaml', '--runs=a,b', '--out', 'o'])
    assert (args.scenario, args.runs, args.out) == ('s.yaml', 'a,b', 'o')
    args = parse_arguments([])
    assert (args.scenario, args.runs, args.out, args.prepare) == (None, None, 'results/graph',
                                                                  None)


@pytest.mark.parametrize('argv, message', [
    (['--bogus'], "unknown option '--bogus' (usage: run_graph.sh [SCENARIO] [--runs a,b] "
                  '[--out DIR])'),
    (['a.yaml', 'b.yaml'], "more than one scenario given: 'a.yaml' and 'b.yaml'"),
    (['--runs'], '--runs needs a comma-separated list'),
    (['--out'], '--out needs a directory'),
    (['--prepare', 'soon'], "invalid choice: 'soon'"),
])
def test_bad_arguments(argv, message):
    """Refused with the reason (exit code 2 at the command line)."""
    with pytest.raises(UsageError) as info:
        parse_arguments(argv)
    assert message in str(info.value)


def test_domain_ids():
    """ROS_DOMAIN_ID and the next one; --domains; the pid's default; bad values refused."""
    assert domain_ids(None, '21', 1234, 2) == (21, 22)
    assert domain_ids(None, '21', 1234, 1) == (21,)
    assert domain_ids(None, '232', 1234, 2) == (232, 231)
    assert domain_ids(None, None, 1234, 1) == (1234 % 90 + 5,)
    assert domain_ids('25,27', '21', 1234, 2) == (25, 27)
    for option in ('25,25', '300', 'x'):
        with pytest.raises(UsageError):
            domain_ids(option, None, 1, 2)
