"""
Guard a consumer of the simulation clock against ticks that are not the run's next step.

The simulator publishes every control step once, in order: t_0, t_1, t_2, ... (step 0 may
repeat while it waits at start-up), or every ``period_steps``-th step: t_0, t_N, t_2N, ...
(``rates.clock_period_steps`` = N). "The next step" below is then the next tick of that
sequence, k + N, and a stamp on the control grid between two ticks is off the clock's grid.
A tick that is anything else did not come from that sequence, or parts of the sequence were
lost: a stray message from a second publisher (``ros2 topic pub --once /clock ...``), a
restarted simulator, a jump of the clock forwards or backwards. A consumer that followed such a
tick would act at the wrong time, e.g. declare the trajectory done at t = 1000 s or take every
real state for an old one.

:class:`ClockGuard` classifies each tick (:class:`Tick`) against the last accepted one:

- UNCONFIRMED: before anything was accepted, a tick that is not yet known to be the run's:
  the first tick the guard sees, or another that does not follow it. The guarded time stays
  unknown (None). Whatever publishes first, a stray tick or the simulator, the guard does not
  anchor on one tick: a consumer that started while a stray publisher of /clock at 1000 s was
  present would otherwise take 1000 s as the time of the run and every real state as 1000 s
  old, while the simulator repeats step 0 and never gets an answer;
- FIRST: the first tick accepted, the one right after the last unconfirmed tick (two
  consecutive ticks of the clock's grid: the simulator's step 0, repeated while it waits, then
  step 1 once it was answered);
- NEXT (the tick after the accepted one), REPEAT (the accepted tick, or the unconfirmed one,
  again): the run's own sequence (REPEAT answers again what was answered);
- JUMP_FORWARD, JUMP_BACK (a tick on the grid, but not the next one) and OFF_GRID (a stamp that
  is no tick of the clock's grid): not accepted; the consumer reports them and leaves its time
  where it is;
- RESYNC: the tick right after a jump target (the jump target plus one period; the last
  CANDIDATES ticks not followed count as targets, so strays in between do not hide it): two
  consecutive ticks mean the jump was real (ticks lost by a consumer that fell behind in
  real-time mode), so the guard follows it. A single stray tick is never followed: the run's
  next tick arrives instead and is NEXT again.

Plain code without a clock: the consumer passes the stamps in.
"""

import enum
from typing import Optional

from sr4c_contour.core.sim.step_time import step_index


class Tick(enum.StrEnum):
    """How a clock tick relates to the last accepted one."""

    UNCONFIRMED = 'unconfirmed'
    FIRST = 'first'
    NEXT = 'next'
    REPEAT = 'repeat'
    RESYNC = 'resync'
    JUMP_FORWARD = 'jump_forward'
    JUMP_BACK = 'jump_back'
    OFF_GRID = 'off_grid'


ACCEPTED = frozenset({Tick.FIRST, Tick.NEXT, Tick.RESYNC})
"""Ticks that move the guarded time to a new step (REPEAT keeps it)."""
REFUSED = frozenset({Tick.JUMP_FORWARD, Tick.JUMP_BACK, Tick.OFF_GRID})
"""Ticks the guarded time does not follow."""
WAITING = frozenset({Tick.UNCONFIRMED, Tick.REPEAT})
"""Ticks that leave the guarded time where it is without being refused."""
CANDIDATES = 4
"""Recent ticks not followed that the next tick may confirm (the run's, among strays)."""


class ClockGuard:
    """The last accepted step of a simulation clock, and counts of every kind of tick."""

    def __init__(self, control_hz: int, period_steps: int = 1) -> None:
        """
        Start with no tick seen.

        :param control_hz: the control rate: ticks are expected at k / control_hz.
        :param period_steps: control steps from one tick to the next (k multiple of it).
        :raises ValueError: when the period is not a positive integer.
        """
        if isinstance(period_steps, bool) or not isinstance(period_steps, int) \
                or period_steps < 1:
            raise ValueError(f'period_steps must be an integer >= 1, got {period_steps!r}')
        self._hz = int(control_hz)
        self.period_steps = period_steps
        self._k: Optional[int] = None
        self._ns: Optional[int] = None
        self._candidates: tuple[int, ...] = ()  # recent unfollowed ticks, newest last
        self.counts: dict[Tick, int] = dict.fromkeys(Tick, 0)
        self.last_refused_ns: Optional[int] = None

    @property
    def step(self) -> Optional[int]:
        """Return the accepted step k, or None before the first tick."""
        return self._k

    @property
    def time_ns(self) -> Optional[int]:
        """Return the stamp of the accepted step (ns), or None before the first tick."""
        return self._ns

    @property
    def refused(self) -> int:
        """Return how many ticks were not followed (jumps and off-grid stamps)."""
        return sum(self.counts[tick] for tick in REFUSED)

    def classify(self, stamp_ns: int) -> Tick:
        """
        Classify a tick and, if it is accepted, move the guarded time to it.

        :param stamp_ns: the tick's stamp, ns of sim time.
        :return: what the tick is (see the module docstring).
        """
        tick = self._classify(int(stamp_ns))
        self.counts[tick] += 1
        if tick in REFUSED:
            self.last_refused_ns = int(stamp_ns)
        return tick

    def _classify(self, stamp_ns: int) -> Tick:
        k = step_index(stamp_ns, self._hz)
        period = self.period_steps
        if k is None or k % period:
            return Tick.OFF_GRID
        last = self._k
        if last is None:
            return self._confirm(k, stamp_ns)
        if k == last:
            return Tick.REPEAT
        if k == last + period:
            self._accept(k, stamp_ns)
            return Tick.NEXT
        if k - period in self._candidates:
            self._accept(k, stamp_ns)
            return Tick.RESYNC
        self._remember(k)
        return Tick.JUMP_FORWARD if k > last else Tick.JUMP_BACK

    def _confirm(self, k: int, stamp_ns: int) -> Tick:
        """Before the first accepted tick: accept k only when it follows a recent tick."""
        if k - self.period_steps in self._candidates:
            self._accept(k, stamp_ns)
            return Tick.FIRST
        if self._candidates and k == self._candidates[-1]:
            return Tick.REPEAT
        self._remember(k)
        return Tick.UNCONFIRMED

    def _remember(self, k: int) -> None:
        # A few recent ticks, so that a stray publisher interleaving its ticks with the run's
        # (k, stray, k + 1) cannot keep the run's next tick from following k.
        self._candidates = tuple(c for c in self._candidates if c != k)[-CANDIDATES + 1:] + (k,)

    def _accept(self, k: int, stamp_ns: int) -> None:
        self._k, self._ns, self._candidates = k, stamp_ns, ()
