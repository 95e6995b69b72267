"""
A bad controller friction-model file is refused when the run is made, with one line.

Each file is written here as a user would get it wrong (missing, not YAML, joints missing or
unknown, NaN, negative, absurd); the run that names it is refused by ``load_scenario`` (and so
by ``experiment``, which exits 2 with one line, and by ``--emit-ros-params``, which writes no
file), naming the key, the file and the entry.
"""

import pathlib

import pytest
from sr4c_contour.analysis.experiment_cli import main
from sr4c_contour.core.experiment.scenario import load_scenario, ScenarioError
import yaml

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
GOOD = yaml.safe_load((CONFIG / 'identified_friction.yaml').read_text())


def _joints(**changes):
    joints = {name: dict(entry) for name, entry in GOOD['joints'].items()}
    for name, entry in changes.items():
        if entry is None:
            del joints[name]
        else:
            joints[name] = entry
    return yaml.safe_dump({'type': 'joint_friction', 'joints': joints})


BAD_FILES = [
    ('missing', None, r'cannot read friction model file .*No such file'),
    ('not_yaml', 'type: [joint_friction\n', 'is not valid YAML'),
    ('five_joints', _joints(joint_6=None), 'joints must map each of joint_1'),
    ('unknown_joint', _joints(joint_6=None, joint_7={'coulomb_nm': 0.04,
                                                     'viscous_nm_s_per_rad': 0.01}),
     r"joints must map each of joint_1.*'joint_7'"),
    ('nan', _joints(joint_2={'coulomb_nm': float('nan'), 'viscous_nm_s_per_rad': 0.04}),
     'coulomb_nm must be 6 finite numbers >= 0'),
    ('negative', _joints(joint_3={'coulomb_nm': 0.2, 'viscous_nm_s_per_rad': -0.01}),
     'viscous_nm_s_per_rad must be 6 finite numbers >= 0'),
    ('absurd', _joints(joint_1={'coulomb_nm': 1e6, 'viscous_nm_s_per_rad': 0.04}),
     r"'controller.friction_model.coulomb_nm' = 1000000.0 in N m is out of range"),
    ('above_effort', _joints(joint_6={'coulomb_nm': 3.0, 'viscous_nm_s_per_rad': 0.01}),
     'Coulomb friction 3.0 N m of joint_6 is more than its effort limit 2.0 N m'),
]


def _scenario(tmp_path, text):
    friction = tmp_path / 'friction.yaml'
    if text is not None:
        friction.write_text(text)
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump({'runs': [
        {'name': 'ok'},
        {'name': 'identified', 'controller': {'friction_feedforward': True,
                                              'friction_model': {'file': 'friction.yaml'}}}]}))
    return scenario


@pytest.mark.parametrize('name, text, match', BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_a_bad_friction_file_is_refused_when_the_scenario_is_read(tmp_path, name, text, match):
    """load_scenario names the run, the key and the file, and says what is wrong."""
    scenario = _scenario(tmp_path, text)
    with pytest.raises(ScenarioError, match=match) as info:
        load_scenario(scenario)
    assert "run 'identified': 'controller.friction_model.file' = " in str(info.value)
    assert str(tmp_path / 'friction.yaml') in str(info.value)


@pytest.mark.parametrize('name, text, match', BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_experiment_exits_2_with_one_line_and_writes_no_parameter_file(
        tmp_path, capsys, name, text, match):
    """``experiment`` and ``--emit-ros-params`` refuse before anything runs or is written."""
    scenario = _scenario(tmp_path, text)
    assert main([str(scenario), '--quiet', '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err, err
    out = tmp_path / 'ok.params.yaml'
    assert main([str(scenario), '--emit-ros-params', 'ok', str(out)]) == 2
    assert not out.exists() and not (tmp_path / 'out').exists()


def test_the_shipped_file_is_accepted_and_read_once(tmp_path):
    """The identified model of config/ passes, and the stack gets the model that was checked."""
    run = load_scenario(_scenario(tmp_path, (CONFIG / 'identified_friction.yaml').read_text())
                        ).run('identified')
    model = run.controller.friction_model.model()
    assert model is run.controller.friction_model.model()
    assert model.coulomb_nm == tuple(GOOD['joints'][f'joint_{i}']['coulomb_nm']
                                     for i in range(1, 7))
