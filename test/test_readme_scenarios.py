"""Every scenario the README shows loads as written (a YAML block with ``runs:``)."""

import pathlib
import re

import pytest
from sr4c_contour.core.experiment.scenario import scenario_from_mapping, ScenarioError
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
BLOCKS = [block for block in re.findall(r'```yaml\n(.*?)```', (ROOT / 'README.md').read_text(),
                                        flags=re.S)
          if re.search(r'^runs:', block, flags=re.M)]


def test_the_readme_shows_a_scenario():
    """The scan finds the README's example (a scan that finds nothing would pass vacuously)."""
    assert BLOCKS


@pytest.mark.parametrize('block', BLOCKS)
def test_a_readme_scenario_loads(block):
    """Each example is a valid scenario; runs written as {name, overrides} get their keys."""
    scenario = scenario_from_mapping(yaml.safe_load(block), '<README>')
    data = yaml.safe_load(block)
    for entry, run in zip(data['runs'], scenario.runs):
        assert run.name == entry['name']
        for key, value in scenario_flat(entry.get('overrides', {})).items():
            assert run.values[key] == value


def scenario_flat(mapping, prefix=''):
    """Flatten a nested mapping to dotted keys (independently of the package's flatten)."""
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out.update(scenario_flat(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def test_overrides_and_keys_beside_the_name_must_not_repeat_a_key():
    """The same key beside the name and under overrides is refused, naming it."""
    with pytest.raises(ScenarioError, match=r"'path.a_mm' is given both"):
        scenario_from_mapping({'runs': [{'name': 'r', 'path': {'a_mm': 50.0},
                                         'overrides': {'path': {'a_mm': 60.0}}}]})
    with pytest.raises(ScenarioError, match="'overrides' must be a mapping"):
        scenario_from_mapping({'runs': [{'name': 'r', 'overrides': [1]}]})
    with pytest.raises(ScenarioError, match="unknown key 'overrides.path.a'"):
        scenario_from_mapping({'runs': [{'name': 'r', 'overrides': {'overrides': {
            'path': {'a': 1}}}}]})
