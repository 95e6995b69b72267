"""
robot_sim's rule of command: one commander per run, configured for this run.

Two controllers answering the same joint states mix their commands into one run (issue 25,
item 2): the arm follows whichever answers a step first. So robot_sim obeys one commander,
the sender of the first valid command, identified by the origin the command states in its
``header.frame_id`` (:mod:`sr4c_contour.ros.conversions.origin`), and refuses every command of
any other origin: counted per origin, warned once per origin, reported in the diagnostics and
the summary. It also counts the publishers of ``joint_effort_command`` in the graph, which
catches a second controller that states the same origin (started twice under one name). A run
that had a second commander is not a result, though the arm obeyed one: the other's errors
are in the bag too. robot_sim then exits 4.

A command whose origin names another run (its configuration digest differs from robot_sim's,
item 2b) is not obeyed either: the first one ends the run as a refused configuration.

The node passes the frame_id and the graph counts in; this logs what the operator must see.
"""

from collections import Counter
import enum
from typing import Optional

from sr4c_contour.ros.conversions.origin import Origin, parse_origin

EXIT_CONTESTED = 4
"""robot_sim's exit code for a run that had a second commander (not a result)."""


class Verdict(enum.StrEnum):
    """What robot_sim does with a command, by its origin."""

    OBEY = 'obey'
    FIRST = 'first'
    """The first valid command: its origin is the commander from now on."""
    FOREIGN = 'foreign'
    """Another origin than the commander's: refused."""
    OTHER_RUN = 'other_run'
    """The origin names another run's configuration: the run cannot go on."""


class Commanders:
    """
    Who commands robot_sim, and who else tried.

    :param run: the digest of robot_sim's run configuration.
    :param logger: the node's logger (``info``, ``error``).
    """

    def __init__(self, run: str, logger) -> None:
        """Start without a commander."""
        self.run = run
        self._logger = logger
        self.refusal: Optional[str] = None
        """Why commands of another run were refused (the run cannot go on), if they were."""
        self.commander: Optional[str] = None
        self.foreign: Counter[str] = Counter()
        self.publishers = 0
        self.publishers_max = 0

    @property
    def origin(self) -> Optional[Origin]:
        """Return the commander's origin, or None before the first command."""
        return None if self.commander is None else parse_origin(self.commander)

    @property
    def contested(self) -> bool:
        """Tell whether anyone but the commander sent commands or published the command topic."""
        return bool(self.foreign) or self.publishers_max > 1

    def check(self, frame_id: str) -> Verdict:
        """
        Decide about one command by the origin it states.

        :param frame_id: the command's ``header.frame_id``.
        :return: the verdict (FOREIGN commands are counted here).
        """
        if frame_id == self.commander:
            return Verdict.OBEY
        if self.commander is None:
            origin = parse_origin(frame_id)
            if origin.run is not None and origin.run != self.run:
                return Verdict.OTHER_RUN
            self.commander = frame_id
            return Verdict.FIRST
        self.foreign[frame_id] += 1
        return Verdict.FOREIGN

    def admit(self, frame_id: str) -> bool:
        """
        Tell whether to obey a command, by its origin; log and count what is refused.

        :param frame_id: the command's ``header.frame_id``.
        :return: True for the commander's commands; False for any other origin, and for
            commands of another run (then :attr:`refusal` says why: end the run).
        """
        if frame_id == self.commander:
            return True
        verdict = self.check(frame_id)
        origin = self.origin
        if verdict is Verdict.FIRST:
            self._logger.info(f'commanded by {origin.sender or "an unnamed sender"!r}'
                              + (f' (run {origin.run})' if origin.run else ' (it states no run)')
                              + ': commands of any other origin are refused')
            return True
        if verdict is Verdict.OTHER_RUN:
            self.refusal = (f'refusing the commands of {frame_id!r}: they are for another run '
                            f'than this simulator was configured for (digest {self.run}); give '
                            'every node the same parameter file')
            return False
        if self.foreign[frame_id] == 1:
            self._logger.error(f'refused a command from {frame_id or "an unnamed sender"!r}: '
                               f'this run is commanded by {self.commander!r}; a second '
                               f'commander makes the run no result (exit code '
                               f'{EXIT_CONTESTED}); further ones are counted')
        return False

    def count_publishers(self, topic: str, count: int) -> None:
        """
        Record the number of publishers of the command topic in the graph; warn of a second.

        :param topic: the resolved command topic (for the message).
        :param count: publishers now.
        """
        self.publishers = count
        if count > max(1, self.publishers_max):
            self._logger.error(
                f'{count} publishers of {topic}: only '
                f'{self.commander or "the first to command"!r} is obeyed; a second commander '
                f'makes the run no result (exit code {EXIT_CONTESTED})')
        self.publishers_max = max(self.publishers_max, count)

    def values(self) -> dict[str, object]:
        """
        Return the diagnostics values.

        :return: ``commander`` (its frame_id, '' before one), ``run_digest``,
            ``foreign_commands`` (total), ``command_publishers`` (now and the most seen) and
            ``contested``.
        """
        return {'commander': self.commander or '', 'run_digest': self.run,
                'foreign_commands': sum(self.foreign.values()),
                'foreign_senders': ', '.join(sorted(self.foreign)) or '',
                'command_publishers': self.publishers,
                'command_publishers_max': self.publishers_max,
                'contested': self.contested}

    def describe(self) -> str:
        """
        Say who else commanded, for the summary (empty when nobody did).

        :return: the text.
        """
        if not self.contested:
            return ''
        parts = [f'{n} from {origin or "an unnamed sender"!r}'
                 for origin, n in self.foreign.most_common()]
        if self.publishers_max > 1:
            parts.append(f'{self.publishers_max} publishers of the command topic at once')
        return 'a second commander: ' + ', '.join(parts) + ' (refused)'
