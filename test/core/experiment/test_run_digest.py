"""The run digest: one value per run configuration, the same in every process (issue 25, 2b)."""

import hashlib
import json
import subprocess
import sys

from sr4c_contour.core.experiment.run_digest import differing_keys, DIGEST_LENGTH, run_digest
from sr4c_contour.core.experiment.scenario import flatten, make_run_config
import yaml


def test_the_digest_is_the_sha256_of_the_canonical_settings():
    """Oracle: hashlib over json.dumps(sort_keys) of the settings, written out here."""
    config = make_run_config('a', {'plant': {'preset': 'realistic'}})
    text = json.dumps(dict(config.values), sort_keys=True, separators=(',', ':'))
    assert run_digest(config.values) == hashlib.sha256(text.encode()).hexdigest()[:12]
    assert len(run_digest(config.values)) == DIGEST_LENGTH


def test_the_name_does_not_count_and_every_setting_does():
    """The same settings under two names are one run; one changed value is another run."""
    a = make_run_config('nurbs_ideal', {})
    b = make_run_config('/robot_sim', {})
    assert run_digest(a.values) == run_digest(b.values)
    changed = make_run_config('x', {'controller': {'local_frame_ccc': {
        'contour_bandwidth_hz': 25}}})  # an int given for a float: validated to 25.0
    assert run_digest(changed.values) != run_digest(a.values)
    assert differing_keys(a.values, changed.values) == [
        'controller.local_frame_ccc.contour_bandwidth_hz']
    assert differing_keys(a.values, a.values) == []


def test_the_digest_survives_yaml_and_another_process():
    """What a node publishes (YAML of the nested settings) reads back to the same digest."""
    config = make_run_config('r', {'plant': {'preset': 'realistic', 'seed': 7},
                                   'rates': {'control_hz': 500}})
    again = make_run_config('r', flatten(yaml.safe_load(yaml.safe_dump(config.nested()))))
    assert run_digest(again.values) == run_digest(config.values)
    code = ('from sr4c_contour.core.experiment.run_digest import run_digest\n'
            'from sr4c_contour.core.experiment.scenario import make_run_config\n'
            "c = make_run_config('r', {'plant': {'preset': 'realistic', 'seed': 7}, "
            "'rates': {'control_hz': 500}})\nprint(run_digest(c.values))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == run_digest(config.values)  # no hash randomisation, no dict-order effect
