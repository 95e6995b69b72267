"""
The simulator's stepping protocol (doc/node_graph.md) as plain code: no rclpy, no clock.

:class:`StepProtocol` owns the plant, the step index and every counter of the simulator; the
robot_sim node feeds it events (a valid command, a watchdog tick, a real-time tick, a
safe-state step), each with the current wall time in integer nanoseconds, and does what the
returned :class:`Outcome` says: publish the new step, publish step 0 again, or end the run.
What the node must log or start (the run began, the safe state was entered, the run failed)
comes out as :class:`Notice` entries from :meth:`StepProtocol.take_notices`.

States (:class:`SimState`): STARTUP (step 0 published, waiting for its command, re-published
every ``republish_ns``; given up after ``startup_timeout_ns``) -> RUNNING -> SAFE_STATE (after a
command timeout, or in real time a command older than ``max_command_age_s``) -> DONE (the last
step was integrated) or FAILED (plant error, start-up timeout). :class:`RunOutcome` says how a
run ended: COMPLETE, SAFE_STATE (it reached its last step braking, not controlled) or FAILED.

Lockstep (:meth:`StepProtocol.command`): only the command stamped with the published step
advances it, one plant step per command, so the run is the offline closed loop. Real time
(:meth:`StepProtocol.tick` at the control rate): each tick integrates the current step with the
newest valid command received (zero-order hold), then the next step is published, so the
controller has one period to answer.

Step k is stamped :func:`~sr4c_contour.core.sim.step_time.step_stamp_ns`; ``measure()`` of the
plant is called exactly once per step, when the step is prepared.

Its settings are :mod:`~sr4c_contour.core.sim.protocol_settings`, the states and events it
reports :mod:`~sr4c_contour.core.sim.protocol_states`.
"""

import math
from typing import Callable, Optional

import numpy as np

from sr4c_contour.core.sim.plant import PlantError, SimulatedPlant
from sr4c_contour.core.sim.protocol_settings import Mode, ProtocolSettings
from sr4c_contour.core.sim.protocol_states import (Notice, NoticeKind, Outcome, RunOutcome,
                                                   SimState, StepSample)
from sr4c_contour.core.sim.step_time import NS_PER_S, step_stamp_ns

LATENCY_WINDOW = 10000
"""Command latencies kept for the p50/p99 (the most recent ones)."""
PUBLISH_TIMES = 1024
"""Publication times kept in real-time mode to match late commands to their step."""

COUNTERS = ('steps', 'command_timeouts', 'stale_commands', 'duplicate_commands',
            'ignored_commands', 'safe_state_steps', 'missed_deadlines', 'skipped_periods',
            'steps_without_fresh_command', 'republished_step_0')


class StepProtocol:
    """Lockstep and real-time stepping of one run of the simulated arm (module docstring)."""

    def __init__(self, settings: ProtocolSettings, plant: SimulatedPlant,
                 safe_torque: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 now_ns: int) -> None:
        """
        Prepare step 0 (one ``measure()``) in the STARTUP state.

        :param settings: the run's settings.
        :param plant: the plant, at q0; the protocol steps it.
        :param safe_torque: ``safe_torque(q, v) -> tau`` of the safe state (gravity
            compensation plus the brake), called on the true state each safe-state step.
        :param now_ns: wall time of the start, ns (the start-up timeout counts from it).
        """
        self.settings = settings
        self.plant = plant
        self._safe_torque = safe_torque
        self._realtime = settings.mode is Mode.REALTIME
        self._hz = settings.control_hz
        self._dt_s = 1.0 / settings.control_hz
        self._period_ns = NS_PER_S // settings.control_hz
        self._state = SimState.STARTUP
        self._outcome: Optional[RunOutcome] = None
        self.failure: Optional[str] = None
        self._k = 0
        self._stamp_ns = 0
        self._last_applied_ns = -1
        self._counters = dict.fromkeys(COUNTERS, 0)
        self._notices: list[Notice] = []
        self._latency_ns = np.zeros(LATENCY_WINDOW, dtype=np.int64)
        self._latency_count = 0
        self._publish_ns = np.zeros(PUBLISH_TIMES, dtype=np.int64)
        self._held_tau: Optional[np.ndarray] = None
        self._held_step = -1
        self._last_command_ns = 0
        self._start_ns = now_ns
        self._wait_start_ns = now_ns
        self._run_start_ns = 0
        self._run_end_ns = 0
        self._due_ns = 0
        self._sample = self._prepare()

    # ------------------------------------------------------------------------- inspection

    @property
    def state(self) -> SimState:
        """Return the state."""
        return self._state

    @property
    def outcome(self) -> Optional[RunOutcome]:
        """Return how the run ended, or None while it runs."""
        return self._outcome

    @property
    def done(self) -> bool:
        """Tell whether the run has ended (completed, in the safe state, or failed)."""
        return self._state in (SimState.DONE, SimState.FAILED)

    @property
    def k(self) -> int:
        """Return the index of the step prepared last (the one published or to publish)."""
        return self._k

    @property
    def stamp_ns(self) -> int:
        """Return t_k of step k, ns of sim time."""
        return self._stamp_ns

    @property
    def sample(self) -> StepSample:
        """Return what to publish for step k."""
        return self._sample

    @property
    def accepts_commands(self) -> bool:
        """Tell whether a command can still change the run (STARTUP or RUNNING)."""
        return self._state in (SimState.STARTUP, SimState.RUNNING)

    def take_notices(self) -> list[Notice]:
        """
        Return the notices since the last call, oldest first, and forget them.

        :return: the notices.
        """
        notices, self._notices = self._notices, []
        return notices

    def counters(self, now_ns: int) -> dict[str, float]:
        """
        Return the counters, latency p50/p99 (ms), wall time and real-time factor.

        :param now_ns: wall time, ns (for the wall time of a run still going).
        :return: ``COUNTERS`` plus ``latency_samples``, ``latency_p50_ms``, ``latency_p99_ms``
            (NaN before the first command), ``wall_time_s`` and ``real_time_factor`` since the
            first command, and the plant's ``saturated_steps``.
        """
        out: dict[str, float] = dict(self._counters)
        n = min(self._latency_count, LATENCY_WINDOW)
        if n:
            p50, p99 = np.percentile(self._latency_ns[:n], (50.0, 99.0)) * 1e-6
        else:
            p50 = p99 = math.nan
        out['latency_samples'] = self._latency_count
        out['latency_p50_ms'], out['latency_p99_ms'] = float(p50), float(p99)
        wall_s = 0.0
        if self._run_start_ns:
            wall_s = ((self._run_end_ns or now_ns) - self._run_start_ns) * 1e-9
        out['wall_time_s'] = wall_s
        sim_s = self._counters['steps'] * self._dt_s
        out['real_time_factor'] = sim_s / wall_s if wall_s > 0.0 else math.nan
        out['saturated_steps'] = self.plant.saturated_steps
        return out

    # ------------------------------------------------------------------------- events

    def mark_published(self, now_ns: int) -> None:
        """
        Record that step k was published at now_ns (latency and timeouts count from here).

        :param now_ns: wall time, ns.
        """
        self._publish_ns[self._k % PUBLISH_TIMES] = now_ns
        self._wait_start_ns = now_ns

    def restart_startup(self, now_ns: int) -> None:
        """
        Let the start-up timeout count from now_ns (the node held step 0 until now).

        :param now_ns: wall time, ns.
        """
        if self._state is SimState.STARTUP:
            self._start_ns = now_ns

    def ignore_command(self) -> None:
        """Count a command that came when commands no longer matter (safe state, end)."""
        self._counters['ignored_commands'] += 1

    def command(self, tau: np.ndarray, stamp_ns: int, now_ns: int) -> Outcome:
        """
        Take a valid command: finite torques for every joint, with its stamp.

        Lockstep: the command for step k integrates step k (NEW_STEP, or ENDED after the last
        step); another stamp is counted as stale (or duplicate: the previous step's) and
        ignored. Real time: the newest command for a published step is held (NONE); an older
        one, or one for a step never published, is counted and ignored.

        :param tau: the torques, N m (not kept in lockstep; copied in real time).
        :param stamp_ns: the command's stamp, ns.
        :param now_ns: wall time, ns.
        :return: what to do.
        """
        if not self.accepts_commands:
            self.ignore_command()
            return Outcome.NONE
        if self._realtime:
            return self._command_realtime(tau, stamp_ns, now_ns)
        if stamp_ns != self._stamp_ns:
            key = 'duplicate_commands' if stamp_ns == self._last_applied_ns else 'stale_commands'
            self._counters[key] += 1
            return Outcome.NONE
        self._record_latency(now_ns - self._wait_start_ns)
        if self._state is SimState.STARTUP:
            self._begin_run(now_ns)
        self._last_applied_ns = stamp_ns
        return self._advance(tau, now_ns)

    def _command_realtime(self, tau: np.ndarray, stamp_ns: int, now_ns: int) -> Outcome:
        j = (stamp_ns * self._hz + NS_PER_S // 2) // NS_PER_S
        if j <= self._held_step or j > self._k or step_stamp_ns(j, self._hz) != stamp_ns:
            key = 'duplicate_commands' if j == self._held_step else 'stale_commands'
            self._counters[key] += 1
            return Outcome.NONE
        if j > self._k - PUBLISH_TIMES:
            self._record_latency(now_ns - int(self._publish_ns[j % PUBLISH_TIMES]))
        self._held_tau, self._held_step = np.array(tau, dtype=np.float64), j
        self._last_command_ns = now_ns
        if self._state is SimState.STARTUP:
            self._begin_run(now_ns)
            self._due_ns = now_ns + self._period_ns
        return Outcome.NONE

    def watchdog(self, now_ns: int) -> Outcome:
        """
        Check the start-up and command timeouts (call it often: it bounds how late they act).

        :param now_ns: wall time, ns.
        :return: REPUBLISH (step 0 again, during start-up), ENDED (start-up timeout) or NONE;
            a command timeout enters the safe state (a SAFE_STATE notice).
        """
        s = self.settings
        if self._state is SimState.STARTUP:
            if now_ns - self._start_ns > s.startup_timeout_ns:
                self._fail(f'no valid command for step 0 within startup_timeout_s = '
                           f'{s.startup_timeout_ns * 1e-9:g} s (is the controller running on '
                           'this ROS_DOMAIN_ID?)', now_ns)
                return Outcome.ENDED
            if now_ns - self._wait_start_ns >= s.republish_ns:
                self._counters['republished_step_0'] += 1
                return Outcome.REPUBLISH
            return Outcome.NONE
        if self._state is not SimState.RUNNING:
            return Outcome.NONE
        if self._realtime:
            waited, what = now_ns - self._last_command_ns, 'no valid command'
        else:
            waited, what = now_ns - self._wait_start_ns, f'no valid command for step {self._k}'
        if waited > s.command_timeout_ns:
            self._enter_safe_state(f'command timeout: {what} for {waited * 1e-9:.3f} s '
                                   f'(command_timeout_s = {s.command_timeout_ns * 1e-9:g} s)')
        return Outcome.NONE

    def start_ticks(self) -> int:
        """
        Return the wall time (ns) the first real-time tick is due (set by the first command).

        :return: ns.
        """
        return self._due_ns

    def tick(self, now_ns: int) -> Outcome:
        """
        Real time: integrate step k with the held command (or the brake), prepare step k + 1.

        A tick later than one period after its due time counts a missed deadline and the
        skipped periods (the timer skips them too: the real-time factor drops instead of
        catching up). A held command older than ``max_command_age_s`` of sim time enters the
        safe state at once.

        :param now_ns: wall time of the tick, ns.
        :return: NEW_STEP, ENDED, or NONE when not running.
        """
        if self._state not in (SimState.RUNNING, SimState.SAFE_STATE):
            return Outcome.NONE
        late = now_ns - self._due_ns
        if late > self._period_ns:
            periods = late // self._period_ns
            self._counters['missed_deadlines'] += 1
            self._counters['skipped_periods'] += periods
            self._due_ns += periods * self._period_ns
        self._due_ns += self._period_ns
        if self._state is SimState.SAFE_STATE:
            return self._advance(self._braking_torque(), now_ns)
        if self._held_step != self._k:
            self._counters['steps_without_fresh_command'] += 1
        age_s = (self._k - self._held_step) * self._dt_s
        if age_s > self.settings.max_command_age_s:
            # A late controller destabilises the loop as surely as a dead one.
            self._enter_safe_state(
                f'command too old: the command held is {age_s * 1e3:.1f} ms old at step '
                f'{self._k} (max_command_age_s = {self.settings.max_command_age_s} s)')
            return self._advance(self._braking_torque(), now_ns)
        return self._advance(self._held_tau, now_ns)

    def abort(self, reason: str, now_ns: int) -> Outcome:
        """
        End the run as FAILED at once (the node refused something it cannot run with).

        :param reason: why, for the log and the diagnostics.
        :param now_ns: wall time, ns.
        :return: ENDED, or NONE when the run had already ended.
        """
        if self.done:
            return Outcome.NONE
        self._fail(reason, now_ns)
        return Outcome.ENDED

    def safe_step(self, now_ns: int) -> Outcome:
        """
        Lockstep safe state: integrate step k with the brake torque, without a command.

        :param now_ns: wall time, ns.
        :return: NEW_STEP, ENDED, or NONE when not in the safe state.
        """
        if self._state is not SimState.SAFE_STATE:
            return Outcome.NONE
        return self._advance(self._braking_torque(), now_ns)

    # ------------------------------------------------------------------------- internals

    def _record_latency(self, latency_ns: int) -> None:
        self._latency_ns[self._latency_count % LATENCY_WINDOW] = latency_ns
        self._latency_count += 1

    def _begin_run(self, now_ns: int) -> None:
        self._state = SimState.RUNNING
        self._run_start_ns = now_ns
        self._last_command_ns = now_ns
        self._notices.append(Notice(
            NoticeKind.RUN_STARTED, self._k,
            f'first command after {(now_ns - self._start_ns) * 1e-9:.3f} s: running'))

    def _enter_safe_state(self, reason: str) -> None:
        self._counters['command_timeouts'] += 1
        self._state = SimState.SAFE_STATE
        self._notices.append(Notice(NoticeKind.SAFE_STATE, self._k, reason))

    def _braking_torque(self) -> np.ndarray:
        self._counters['safe_state_steps'] += 1
        return self._safe_torque(self.plant.q, self.plant.v)

    def _prepare(self) -> StepSample:
        plant = self.plant
        # q, v, applied_torque and measure() return copies
        return StepSample(self._k, self._stamp_ns, plant.q, plant.v, plant.applied_torque,
                          plant.measure())

    def _advance(self, tau: np.ndarray, now_ns: int) -> Outcome:
        try:
            self.plant.step(tau, self._dt_s)
        except PlantError as error:
            self._fail(f'plant error at step {self._k} (t = {self._stamp_ns * 1e-9:.6f} s): '
                       f'{error}', now_ns)
            return Outcome.ENDED
        self._counters['steps'] += 1
        if self._k + 1 >= self.settings.n_steps:
            self._outcome = (RunOutcome.SAFE_STATE if self._state is SimState.SAFE_STATE
                             else RunOutcome.COMPLETE)
            self._state = SimState.DONE
            self._run_end_ns = now_ns
            return Outcome.ENDED
        self._k += 1
        self._stamp_ns = step_stamp_ns(self._k, self._hz)
        self._sample = self._prepare()
        return Outcome.NEW_STEP

    def _fail(self, message: str, now_ns: int) -> None:
        self.failure = message
        self._state = SimState.FAILED
        self._outcome = RunOutcome.FAILED
        self._run_end_ns = now_ns
        self._notices.append(Notice(NoticeKind.FAILED, self._k, message))
