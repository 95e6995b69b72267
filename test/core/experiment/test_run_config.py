"""
The typed run configuration: sections from declarations, one adapter, rules checked once.

The oracles are the keys themselves: a run's flat mapping read back gives the same run, every
key of the schema is one declared field (or a gain field of its law), and what the sections
hold is what the keys said.
"""

import dataclasses
import enum
import pathlib
import re

import pytest
from sr4c_contour.core.control.gains import CartesianGains, LocalFrameGains
from sr4c_contour.core.control.registry import controller_class, controller_names
from sr4c_contour.core.experiment.controller_section import ControllerSection, VelocitySource
from sr4c_contour.core.experiment.run_config import (
    keys_of, make_run_config, RUN_SCHEMA, RunConfig, SECTION_TYPES)
from sr4c_contour.core.experiment.run_sections import (
    PathSection, PathType, PlantPreset, PlantSwitch, RobotSection, TimeLawType)
from sr4c_contour.core.experiment.scenario import load_scenario, ScenarioError
from sr4c_contour.core.experiment.settings import DECLARATION
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM, JOINT_NAMES

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = load_scenario(ROOT / 'config' / 'paper_experiment.yaml')


@pytest.mark.parametrize('run', SCENARIO.runs, ids=[r.name for r in SCENARIO.runs])
def test_every_run_round_trips_through_its_flat_and_nested_keys(run):
    """Flat keys -> RunConfig -> flat keys is the identity, nested too; the sections agree."""
    again = make_run_config(run.name, dict(run.values))
    assert again == run and dict(again.values) == dict(run.values)
    assert make_run_config(run.name, run.nested()) == run
    assert list(run.values) == [key for key in RUN_SCHEMA if key in run.values]
    for section in run.sections():
        for key, value in section.flat().items():
            assert run.values[key] == value


def test_the_sections_hold_typed_values():
    """Enum keys hold their members, lists tuples, and the gains the law's dataclass."""
    config = make_run_config('typed', {'path.type': 'quintic_spline',
                                       'time_law.type': 'constant_feed',
                                       'plant.preset': 'realistic', 'plant.noise': 'off',
                                       'controller.velocity_source': 'observer',
                                       'controller.type': 'cartesian_ct',
                                       'controller.cartesian_ct.bandwidth_hz': 25})
    assert config.path.type is PathType.QUINTIC_SPLINE
    assert config.time_law.type is TimeLawType.CONSTANT_FEED
    assert config.plant.preset is PlantPreset.REALISTIC and config.plant.noise is PlantSwitch.OFF
    assert config.controller.velocity_source is VelocitySource.OBSERVER
    assert config.tool.ik_seed_rad == (0.0, 0.0, 0.0, 0.0, 0.6, 0.0)
    assert config.controller.gains == CartesianGains(bandwidth_hz=25.0)
    assert config['controller.cartesian_ct.bandwidth_hz'] == 25.0
    assert config['path.type'] == 'quintic_spline' and type(config['path.type']) is str
    assert type(config['tool.ik_seed_rad']) is list


def test_every_key_is_one_declaration_of_a_section_or_a_gain():
    """RUN_SCHEMA is the sections' declared fields and the registered laws' gain fields."""
    declared = [f.setting.key for cls in SECTION_TYPES for f in _declared(cls)]
    gains = [f'controller.{name}.{spec.name}' for name in controller_names()
             for spec in controller_class(name).gains_type.specs()]
    assert sorted(RUN_SCHEMA) == sorted(declared + gains)
    for key in declared:
        section, name = _owner(key)
        item = next(f for f in dataclasses.fields(section) if f.name == name)
        assert DECLARATION in item.metadata, key
        setting = RUN_SCHEMA[key]
        if isinstance(item.default, enum.Enum):
            assert setting.choices == tuple(m.value for m in type(item.default)), key
        elif setting.choices:  # the one open set: the registered laws
            assert key == 'controller.type' and setting.choices == controller_names()


def _declared(cls):
    out = list(cls.declared())
    for _, sub in cls.subsections():
        out += _declared(sub)
    return out


def _owner(key):
    *prefix, name = key.split('.')
    for cls in SECTION_TYPES:
        for section in [cls, *(sub for _, sub in cls.subsections())]:
            if section.prefix == '.'.join(prefix):
                return section, name
    raise AssertionError(key)


def test_with_values_builds_only_the_sections_it_changes():
    """Unchanged sections are the same objects; a bad value is refused with the run named."""
    base = make_run_config('base', {'plant.preset': 'realistic'})
    changed = base.with_values({'path.a_mm': 90.0}, time_law__laps=2)
    assert changed.path.a_mm == 90.0 and changed.time_law.laps == 2
    assert changed.plant is base.plant and changed.controller is base.controller
    assert changed.values['plant.preset'] == 'realistic'
    assert changed == make_run_config('base', {**base.values, 'path.a_mm': 90.0,
                                               'time_law.laps': 2})
    with pytest.raises(ScenarioError, match=r"run 'base': 'path.a_mm' = 0.5 in mm is out"):
        base.with_values({'path.a_mm': 0.5})
    with pytest.raises(ScenarioError, match=r"unknown key 'path.a'.*did you mean path.a_mm"):
        base.with_values({'path.a': 90.0})
    gains = base.with_values(controller__local_frame_ccc__contour_bandwidth_hz=30.0)
    assert gains.controller.gains == LocalFrameGains(contour_bandwidth_hz=30.0)
    assert gains.controller.friction_model is base.controller.friction_model


PER_JOINT = [key for key, setting in RUN_SCHEMA.items() if setting.per_joint]


def test_the_per_joint_keys_are_the_vectors_of_the_arm():
    """Every per-joint key has one entry per joint of the arm's tables."""
    assert set(PER_JOINT) == {'tool.ik_seed_rad', 'robot.armature_kg_m2',
                              'plant.coulomb_friction_nm', 'plant.viscous_friction_nm_s_per_rad',
                              'plant.stribeck_nm', 'plant.stribeck_velocity_rad_s',
                              'controller.friction_model.coulomb_nm',
                              'controller.friction_model.viscous_nm_s_per_rad',
                              'controller.null_space.rest_posture_rad'}
    config = RunConfig('defaults')
    assert config.robot.joint_count == len(JOINT_NAMES) == 6
    for key in PER_JOINT:
        assert len(config.values[key]) == len(JOINT_NAMES), key


@pytest.mark.parametrize('key', PER_JOINT)
@pytest.mark.parametrize('length', [5, 7])
def test_a_per_joint_key_must_match_the_joint_count(key, length):
    """Five or seven entries for the SR4C's six joints: refused by the adapter and the type."""
    with pytest.raises(ScenarioError, match=rf"'{re.escape(key)}' must have 6 entries, got "
                                            rf'{length}'):
        make_run_config('r', {key: [0.0] * length})
    section_name = key.split('.')[0]
    section = getattr(RunConfig('r'), section_name)
    bad = section.replaced({key: [0.0] * length})  # the section alone does not know the arm
    with pytest.raises(ScenarioError, match='must have 6 entries'):
        dataclasses.replace(RunConfig('r'), **{section_name: bad})


def test_the_joint_count_is_the_robot_sections():
    """The one place the count comes from: a robot of seven joints wants seven entries."""
    class SevenJoints(RobotSection):
        @property
        def joint_names(self):
            return tuple(f'joint_{i}' for i in range(1, 8))

    seven = SevenJoints(armature_kg_m2=(0.0,) * 7)
    with pytest.raises(ScenarioError, match="'tool.ik_seed_rad' must have 7 entries, got 6"):
        RunConfig('r', robot=seven)


@pytest.mark.parametrize('key', ['plant.coulomb_friction_nm',
                                 'controller.friction_model.coulomb_nm'])
def test_coulomb_friction_above_the_effort_limit_is_refused(key):
    """The plausibility bound: Coulomb friction at most each joint's rated torque."""
    at_limit = list(EFFORT_LIMIT_NM)
    assert make_run_config('r', {key: at_limit}).values[key] == at_limit
    above = list(EFFORT_LIMIT_NM)
    above[5] = 2.5
    with pytest.raises(ScenarioError, match=rf"'{re.escape(key)}': Coulomb friction 2.5 N m of "
                                            r'joint_6 is more than its effort limit 2.0 N m'):
        make_run_config('r', {key: above})


def test_the_gains_are_built_once_and_given_to_the_law():
    """The section's gains object is the one the controller stack's law holds."""
    from sr4c_contour.core.experiment.controller_stack import ControllerStack
    from sr4c_contour.core.experiment.run_setup import plan_run
    config = make_run_config('r', {'controller.local_frame_ccc.damping_ratio': 0.8})
    plan = plan_run(config)
    stack = ControllerStack(config, plan.commanded_path, plan.tool_rotation, plan.plane_normal,
                            plan.q0)
    assert stack.controller.gains is config.controller.gains
    assert config.controller.gains.damping_ratio == 0.8


def test_learning_is_for_the_laws_whose_gains_give_a_loop():
    """The law's gains say whether it can learn; the refusal lists the laws that can."""
    able = [name for name in controller_names()
            if controller_class(name).gains_type().learning_loop() is not None]
    assert able == ['local_frame_ccc', 'cartesian_ct']
    for name in able:
        assert make_run_config('r', {'controller.type': name,
                                     'controller.learning.gain': 0.5}).controller.learning.on
    with pytest.raises(ScenarioError, match='needs controller.type local_frame_ccc or '
                                            "cartesian_ct, got 'classic_ccc'"):
        make_run_config('r', {'controller.type': 'classic_ccc', 'controller.learning.gain': 0.5})


def test_a_section_refuses_bad_values_itself():
    """Typed construction validates like the keys: a section is never invalid."""
    with pytest.raises(ScenarioError, match=r"'path.n_points' = 3 is out of range"):
        PathSection(n_points=3)
    with pytest.raises(ScenarioError, match=r"'path.type' is 'spiral'; allowed values"):
        PathSection(type='spiral')
    assert PathSection(type='file', file='a.yaml').type is PathType.FILE
    with pytest.raises(ScenarioError, match="'controller.type' is 'pid'"):
        ControllerSection(type='pid')
    with pytest.raises(ScenarioError, match=r"unknown gain\(s\) \['gain_hz'\]"):
        ControllerSection(law_values={'local_frame_ccc': {'gain_hz': 1.0}})


def test_nodes_declare_the_keys_of_their_sections():
    """keys_of gives a section's keys in schema order."""
    assert keys_of('rates') == ('rates.control_hz', 'rates.plant_hz', 'rates.clock_period_steps')
    assert keys_of('metrics') == ('metrics.settle_window_s',)


# Package code reads the typed sections; a dotted key in brackets is the flat view's.
_KEY_LOOKUP = re.compile(r"""[\w)\]]\[\s*f?['"][a-z_]+\.[a-z_.{}]+['"]\s*\]""")
ADAPTER = {'core/experiment/run_config.py'}


def test_no_code_outside_the_adapter_reads_a_key_by_its_string():
    """``config['x.y']`` appears nowhere in the package but in the adapter."""
    package = ROOT / 'sr4c_contour'
    found = []
    for path in sorted(package.rglob('*.py')):
        if str(path.relative_to(package)) in ADAPTER:
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if _KEY_LOOKUP.search(line):
                found.append(f'{path.relative_to(ROOT)}:{number}: {line.strip()}')
    assert found == []
    assert _KEY_LOOKUP.search("x = config['rates.control_hz']")  # the scan can find one
