"""
Count the readers a node's publishers lose: a recorder or viewer that went away.

A reader that stops cleanly unmatches at once; one that is killed stays matched until its
participant's lease runs out (Fast DDS's default 20 s), and until then its writers keep its
unacknowledged samples (bounded by their keep-last depth: it costs them memory, not time, when
it was reached over UDP, see :mod:`sr4c_contour.ros.transport`). robot_sim and the controller
check, with their diagnostics, how many readers each of their step publishers has matched;
fewer than the most seen is a lost reader, reported in the diagnostics (``readers_lost``) and
warned of once per loss. The loop goes on: only the recording or the view of the run is cut.
"""

from typing import Iterable


class ReaderWatch:
    """
    The matched readers of some publishers, and how many of them were lost.

    :param publishers: rclpy publishers (``get_subscription_count``, ``topic_name``).
    :param logger: the node's logger (``warning``).
    """

    def __init__(self, publishers: Iterable, logger) -> None:
        """Start with nothing matched."""
        self._publishers = tuple(publishers)
        self._logger = logger
        self._most = {p.topic_name: 0 for p in self._publishers}
        self.lost = 0

    def check(self) -> int:
        """
        Count the matched readers now; warn when some are gone since the most seen.

        :return: readers lost, summed over the publishers.
        """
        gone = []
        lost = 0
        for publisher in self._publishers:
            topic = publisher.topic_name
            now = publisher.get_subscription_count()
            self._most[topic] = most = max(self._most[topic], now)
            if most > now:
                lost += most - now
                gone.append(f'{topic} {most} -> {now}')
        if lost > self.lost:
            self._logger.warning(
                f'readers lost ({", ".join(gone)}): a recorder or viewer stopped or was killed; '
                'the run goes on, its recording lacks the rest')
        self.lost = lost
        return lost

    def values(self) -> dict[str, int]:
        """
        Return the diagnostics values.

        :return: ``readers_lost`` and ``readers_matched_max`` (summed over the publishers).
        """
        return {'readers_lost': self.lost, 'readers_matched_max': sum(self._most.values())}
