"""Run ament_pep257 on the package, as `colcon test` does in a ROS 2 workspace."""

from ament_pep257.main import main
import pytest


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    """Fail on any docstring style error under the ament configuration."""
    rc = main(argv=['.', 'test'])
    assert rc == 0, 'Found code style errors / warnings'
