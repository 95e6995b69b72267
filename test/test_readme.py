"""The README documents the real topic contract and the real commands."""

import pathlib

from sr4c_contour.ros.topics import markdown_table

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_readme_topic_table_is_the_contract():
    """The topic table in the README is generated from sr4c_contour.ros.topics."""
    assert markdown_table().strip() in (ROOT / 'README.md').read_text()


def test_ci_runs_exactly_the_readme_test_command():
    """.ci/run executes the test command the README gives."""
    readme = (ROOT / 'README.md').read_text()
    ci = (ROOT / '.ci' / 'run').read_text()
    assert './scripts/run_tests.sh' in readme
    assert 'exec ./scripts/run_tests.sh' in ci
