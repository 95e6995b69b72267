"""
What robot_sim needs beside its protocol and its ROS wiring: typed parameters, run bookkeeping.

:class:`SimParameters` are robot_sim's own parameters (their table is in
:mod:`sr4c_contour.ros.node_support`), :func:`check_brake` the rule that ties one of them to the
run settings, :func:`protocol_settings` what the stepping protocol gets from them. The protocol
(:class:`sr4c_contour.core.sim.protocol.StepProtocol`) counts steps, timeouts and latencies;
:class:`SimReport` adds what only the node sees (commands the message layer refused, by
:class:`~sr4c_contour.ros.conversions.CommandRejection`, and the number of ``/clock``
publishers in the graph) and turns both into the diagnostics status, the run summary and the
safe-state warning; :func:`configuration_line` is the start-up line. Plain code: the node
passes the protocol and the wall time in; nothing here publishes or reads a clock.
"""

from dataclasses import dataclass
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_settings import Mode, ProtocolSettings
from sr4c_contour.core.sim.protocol_states import RunOutcome, SimState
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros.conversions import CommandRejection
from sr4c_contour.ros.errors import SimConfigError
from sr4c_contour.ros.node_support import MIN_BRAKE_PERIODS


@dataclass(frozen=True)
class SimParameters:
    """The robot_sim node parameters (the run settings are in the RunConfig)."""

    mode: Mode
    command_timeout_s: float
    startup_timeout_s: float
    brake_time_constant_s: float
    safe_state_real_time_factor: float
    exit_when_done: bool
    diagnostics_period_s: float
    max_command_age_s: float

    def __post_init__(self) -> None:
        """Hold the mode as its enum member (the parameter is its string)."""
        object.__setattr__(self, 'mode', Mode(self.mode))


def check_brake(time_constant_s: float, config) -> None:
    """
    Refuse a brake time constant too short for the control period.

    :param time_constant_s: ``brake_time_constant_s``.
    :param config: the run settings (a RunConfig).
    :raises SimConfigError: when it is shorter than MIN_BRAKE_PERIODS control periods.
    """
    minimum = MIN_BRAKE_PERIODS * config.control_period_s
    if time_constant_s < minimum:
        raise SimConfigError(
            f"parameter 'brake_time_constant_s' = {time_constant_s} s is shorter than "
            f'{MIN_BRAKE_PERIODS} control periods ({minimum} s at rates.control_hz = '
            f'{config.rates.control_hz}): the held damping torque would be badly '
            'discretised (see core.sim.brake.brake_damping)')


REPUBLISH_PERIOD_S = 0.1
"""Wall time between re-publications of step 0 while waiting for the first command."""
WATCHDOG_MAX_PERIOD_S = 0.05
"""Longest period of the watchdog timer (it is at most a tenth of command_timeout_s): how late
a timeout may be detected. Every wake-up costs the lockstep a wait-set rebuild (~0.1 ms)."""


def watchdog_period_s(parameters: SimParameters) -> float:
    """
    Return the period of robot_sim's wall-clock watchdog timer.

    :param parameters: robot_sim's parameters.
    :return: a tenth of ``command_timeout_s``, at most WATCHDOG_MAX_PERIOD_S [s].
    """
    return min(WATCHDOG_MAX_PERIOD_S, parameters.command_timeout_s / 10.0)


def protocol_settings(parameters: SimParameters, config, n_steps: int) -> ProtocolSettings:
    """
    Return the stepping protocol's settings for robot_sim's parameters and run.

    :param parameters: robot_sim's parameters.
    :param config: the run settings (a RunConfig).
    :param n_steps: the number of steps of the run.
    :return: the settings; step 0 is re-published on the watchdog tick closest to
        REPUBLISH_PERIOD_S, not on the one after it.
    """
    p = parameters
    return ProtocolSettings(
        mode=p.mode, control_hz=config.rates.control_hz, n_steps=n_steps,
        command_timeout_ns=int(p.command_timeout_s * NS_PER_S),
        startup_timeout_ns=int(p.startup_timeout_s * NS_PER_S),
        republish_ns=int((REPUBLISH_PERIOD_S - 0.5 * watchdog_period_s(p)) * NS_PER_S),
        max_command_age_s=p.max_command_age_s)


OUTCOME_TEXT = {RunOutcome.COMPLETE: 'run complete',
                RunOutcome.SAFE_STATE: 'run NOT complete, it ended in the SAFE STATE',
                RunOutcome.FAILED: 'run FAILED'}
"""How the summary line starts, by outcome."""


class SimReport:
    """
    Counters of one robot_sim run beside its protocol's, and the texts that report them.

    :param protocol: the run's stepping protocol (read, never driven, from here).
    :param mode: robot_sim's ``mode`` parameter, reported in the diagnostics.
    """

    def __init__(self, protocol: StepProtocol, mode: str) -> None:
        """Start with no rejection and robot_sim as the only /clock publisher."""
        self._protocol = protocol
        self._mode = mode
        self.rejected = dict.fromkeys(CommandRejection, 0)
        self.clock_publishers = 1
        self.clock_publishers_max = 1

    def reject(self, reason: CommandRejection) -> None:
        """Count one refused command."""
        self.rejected[reason] += 1

    def count_clock_publishers(self, count: int) -> bool:
        """
        Record the number of /clock publishers in the graph (robot_sim included).

        :param count: publishers now.
        :return: True when it is a new maximum above 1 (worth a warning).
        """
        self.clock_publishers = count
        if count <= self.clock_publishers_max:
            return False
        self.clock_publishers_max = count
        return True

    def counters(self, now_ns: int) -> dict[str, float]:
        """
        Return the counters the diagnostics publish.

        :param now_ns: wall time, ns (for the protocol's wall-time counters).
        :return: the protocol's counters (:meth:`StepProtocol.counters`),
            ``rejected_commands`` (total) and ``rejected_commands.<reason>`` for every
            :class:`CommandRejection`, and ``clock_publishers`` (now and the most seen).
        """
        out = self._protocol.counters(now_ns)
        out['rejected_commands'] = sum(self.rejected.values())
        out.update({f'rejected_commands.{r}': n for r, n in self.rejected.items()})
        out['clock_publishers'] = self.clock_publishers
        out['clock_publishers_max'] = self.clock_publishers_max
        return out

    def summary(self, now_ns: int) -> str:
        """
        Return the one-line run summary that is logged at the end (or on an interruption).

        :param now_ns: wall time, ns.
        :return: the text, starting with the outcome ('run complete', ...).
        """
        p = self._protocol
        c = self.counters(now_ns)
        rejected = ', '.join(f'{r} {n}' for r, n in self.rejected.items() if n)
        outcome = OUTCOME_TEXT.get(p.outcome, f'run {p.state}')
        return (f'{outcome}: {c["steps"]}/{p.settings.n_steps} steps, '
                f'{c["command_timeouts"]} command timeouts, {c["rejected_commands"]} rejected '
                'commands' + (f' ({rejected})' if rejected else '')
                + f', {c["stale_commands"]} stale, {c["safe_state_steps"]} safe-state steps, '
                f'{c["missed_deadlines"]} missed deadlines, '
                f'{c["steps_without_fresh_command"]} steps without a fresh command, '
                f'latency p50 {c["latency_p50_ms"]:.3f} ms p99 {c["latency_p99_ms"]:.3f} ms, '
                f'wall time {c["wall_time_s"]:.3f} s, real-time factor '
                f'{c["real_time_factor"]:.3f}')

    def safe_state_text(self, step: int, brake_time_constant_s: float, exit_code: int,
                        real_time_factor: float = 0.0) -> str:
        """
        Return the warning logged when the run enters the safe state.

        :param step: the step at which it entered.
        :param brake_time_constant_s: the brake's time constant (sim time).
        :param exit_code: the exit code of a run that ends in the safe state.
        :param real_time_factor: lockstep: the pace of the safe state
            (``safe_state_real_time_factor``; 0 = as fast as possible).
        :return: the text.
        """
        if self._protocol.settings.mode is Mode.REALTIME:
            how = 'stepping at the control rate'
        elif real_time_factor > 0.0:
            how = f'stepping at up to {real_time_factor:g} x real time'
        else:
            how = 'stepping at full speed'
        return (f'entering the SAFE STATE at step {step} (t = '
                f'{self._protocol.stamp_ns * 1e-9:.6f} s): gravity compensation plus joint '
                f'damping (time constant {brake_time_constant_s} s), {how} without waiting '
                'for commands until the end of the run, which then does not count as complete '
                f'(exit code {exit_code})')

    def status(self, now_ns: int) -> tuple[bytes, str, dict[str, Any]]:
        """
        Return the diagnostics status: (level, message, values).

        :param now_ns: wall time, ns.
        :return: ERROR when the run failed; WARN in the safe state, after a command timeout or
            with a second /clock publisher; else OK. The values are the mode, state, outcome,
            step, sim time and :meth:`counters`.
        """
        p = self._protocol
        state, outcome = p.state, p.outcome
        counters = self.counters(now_ns)
        if state is SimState.FAILED:
            level, message = DiagnosticStatus.ERROR, p.failure or 'failed'
        else:
            warn = (state is SimState.SAFE_STATE or counters['command_timeouts'] > 0
                    or self.clock_publishers_max > 1)
            level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
            message = f'{state}, step {p.k} of {p.settings.n_steps}'
            if outcome is RunOutcome.SAFE_STATE:
                message += ': ended in the safe state, not complete'
        values = {'mode': self._mode, 'state': state, 'outcome': outcome or '', 'step': p.k,
                  'n_steps': p.settings.n_steps, 'sim_time_s': f'{p.stamp_ns * 1e-9:.9f}',
                  **counters}
        return level, message, values


def configuration_line(parameters: SimParameters, config, setup) -> str:
    """
    Return the start-up line with robot_sim's effective configuration.

    :param parameters: robot_sim's own parameters.
    :param config: the run settings (a RunConfig).
    :param setup: the planned run (:func:`~sr4c_contour.core.experiment.run_setup.plan_run`).
    :return: the text.
    """
    p, c = parameters, config
    q0 = ', '.join(f'{x:.6f}' for x in setup.q0)
    return (f'mode {p.mode}; {setup.n_steps} steps of {c.control_period_s * 1e3:g} ms '
            f'(rates.control_hz {c.rates.control_hz}, plant {c.rates.plant_hz} Hz), '
            f'end time {setup.end_time_s:.6f} s; path {c.path.type}, time law '
            f'{c.time_law.type} ({setup.time_law.duration_s:.6f} s + settle '
            f'{c.time_law.settle_s} s); plant {c.plant.preset} (seed {c.plant.seed}); '
            f'q0 [{q0}] rad; command_timeout_s {p.command_timeout_s}, startup_timeout_s '
            f'{p.startup_timeout_s}, brake_time_constant_s {p.brake_time_constant_s}, '
            f'exit_when_done {p.exit_when_done}, diagnostics every {p.diagnostics_period_s} s')
