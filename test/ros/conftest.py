"""Fixtures shared by the node tests of this directory (the analysis tests' probe graph)."""

from analyze_probe import Graph
import pytest


@pytest.fixture(scope='module')
def offline(short_offline_run):
    """Run the short offline experiment once (the session caches it): config, record, setup, q."""
    return short_offline_run('short_ideal')


@pytest.fixture
def graph(ros_context, executor, spin_until, tmp_path):
    """Provide ``make(name)`` returning a Graph recording into tmp_path / name."""
    made = []

    def make(name: str = 'bag') -> Graph:
        made.append(Graph(ros_context, executor, spin_until, tmp_path / name))
        return made[-1]

    yield make
    for g in made:
        if g.logger is not None and g.logger.is_open:
            g.logger.destroy_node()
