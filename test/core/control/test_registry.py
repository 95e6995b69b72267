"""The controller registry, gains as the one home of the controller keys, and torque terms."""

from dataclasses import dataclass
import math

import numpy as np
import pytest

from sr4c_contour.core.control.gains import gain, Gains, LocalFrameGains
from sr4c_contour.core.control.laws.cartesian_ct import CartesianComputedTorqueController
from sr4c_contour.core.control.registry import (
    build_controller, controller_class, controller_names, gains_from_values,
    register_controller, unregister_controller)
from sr4c_contour.core.control.validation import ControllerNameError, GainError
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config, RUN_SCHEMA, ScenarioError
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.robot.model import RobotModel


@dataclass(frozen=True)
class StiffGains(Gains):
    """Gains of the test law: one bandwidth."""

    bandwidth_hz: float = gain(20.0, 'Natural frequency of every axis', 'Hz', (1.0, 50.0))


class CountingCartesian(CartesianComputedTorqueController):
    """Cartesian computed torque under another name, counting its compute() calls."""

    name = 'counting_ct'
    gains_type = StiffGains
    calls = 0

    def __init__(self, model, gains=None, **options):
        """Build it with the test gains."""
        super().__init__(model, StiffGains() if gains is None else gains, **options)

    def _apply_gains(self, gains):
        # The Cartesian law's own derivation of k_p, k_d, from the test law's one field.
        self._set_orientation_gains(10.0, 1.0)
        omega = 2.0 * math.pi * gains.bandwidth_hz
        self._set_axis_gains(omega ** 2, 2.0 * omega)

    def compute(self, *args, **kwargs):
        """Count and delegate."""
        type(self).calls += 1
        return super().compute(*args, **kwargs)


@pytest.fixture
def user_law():
    """Register the test law for one test, and remove it again."""
    register_controller(CountingCartesian)
    CountingCartesian.calls = 0
    yield CountingCartesian
    unregister_controller(CountingCartesian.name)


def test_schema_keys_come_from_each_gains_dataclass():
    """Every gain field is a key controller.<law>.<field> with its default, unit and range."""
    for name in controller_names():
        for spec in controller_class(name).gains_type.specs():
            setting = RUN_SCHEMA[f'controller.{name}.{spec.name}']
            assert setting.default == spec.default and setting.unit == spec.unit
            assert (setting.minimum, setting.maximum) == (spec.minimum, spec.maximum)
            assert not setting.read_only
    assert RUN_SCHEMA['controller.local_frame_ccc.contour_bandwidth_hz'].maximum == 200.0
    assert 'controller.contour_bandwidth_hz' not in RUN_SCHEMA  # nothing shared between laws


def test_a_cross_field_rule_of_the_gains_is_checked_by_the_scenario():
    """The Routh bound of the integral lives in the gains and refuses a scenario."""
    with pytest.raises(ScenarioError, match='controller.local_frame_ccc.*Routh-Hurwitz'):
        make_run_config('r', {'controller.local_frame_ccc.contour_integral_gain_per_s': 300.0})
    # ... but only for the law in use: the other laws' keys do not concern it
    make_run_config('r', {'controller.type': 'cartesian_ct',
                          'controller.local_frame_ccc.contour_bandwidth_hz': 200.0})


def test_a_registered_law_brings_its_keys_and_runs_in_the_closed_loop(user_law):
    """A user law gets controller.type and keys; run_closed_loop runs it like the built-in."""
    assert 'counting_ct' in RUN_SCHEMA['controller.type'].choices
    assert RUN_SCHEMA['controller.counting_ct.bandwidth_hz'].maximum == 50.0
    base = {'plant.preset': 'ideal', 'time_law.type': 'linear', 'time_law.duration_s': 0.05,
            'time_law.settle_s': 0.0}
    mine = make_run_config('mine', {**base, 'controller.type': 'counting_ct',
                                    'controller.counting_ct.bandwidth_hz': 30.0})
    builtin = make_run_config('builtin', {**base, 'controller.type': 'cartesian_ct',
                                          'controller.cartesian_ct.bandwidth_hz': 30.0})
    ours, theirs = run_closed_loop(mine), run_closed_loop(builtin)
    assert CountingCartesian.calls == ours.n_samples == 51
    np.testing.assert_array_equal(ours.tau_nm, theirs.tau_nm)
    with pytest.raises(ScenarioError, match=r'counting_ct.bandwidth_hz.*out of range'):
        make_run_config('bad', {**base, 'controller.counting_ct.bandwidth_hz': 80.0})


def test_registering_checks_the_class():
    """Names become parameter namespaces; gains must be a Gains dataclass."""
    class Nameless(CartesianComputedTorqueController):
        name = 'Not A Name'
    with pytest.raises(ControllerNameError, match='identifier'):
        register_controller(Nameless)

    class Taken(CartesianComputedTorqueController):
        name = 'local_frame_ccc'
    with pytest.raises(ControllerNameError, match='registered already'):
        register_controller(Taken)

    class NoGains(CartesianComputedTorqueController):
        name = 'no_gains'
        gains_type = dict
    with pytest.raises(GainError, match='Gains dataclass'):
        register_controller(NoGains)
    assert 'no_gains' not in controller_names()


def test_live_gain_change_keeps_the_controller_object():
    """update_gains assigns new gains to the same law object (integral and frame kept)."""
    config = make_run_config('r', {'plant.preset': 'ideal'})
    setup = build_setup(config)
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, setup.q0)
    law = stack.controller
    stack.update_gains(config.with_values(controller__local_frame_ccc__contour_bandwidth_hz=30.0))
    assert stack.controller is law and law.gains.contour_bandwidth_hz == 30.0
    assert law.gains == gains_from_values('local_frame_ccc', {'contour_bandwidth_hz': 30.0})
    with pytest.raises(ScenarioError, match='Routh'):  # refused before it reaches the law
        stack.update_gains(config.with_values(
            controller__local_frame_ccc__damping_ratio=0.3,
            controller__local_frame_ccc__contour_integral_gain_per_s=120.0))
    assert law.gains.contour_bandwidth_hz == 30.0


@pytest.mark.parametrize('name', ['local_frame_ccc', 'cartesian_ct', 'classic_ccc', 'joint_pd'])
def test_torque_terms_add_up_and_feedback_vanishes_on_the_path(name):
    """The terms sum to the request; at rest on the path all of it is feed-forward."""
    config = make_run_config('r', {'plant.preset': 'ideal', 'controller.type': name,
                                   'time_law.type': 'constant_feed'})  # starts at rest
    setup = build_setup(config)
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, setup.q0)
    sample = SetpointGenerator(setup.commanded_path, setup.time_law).sample(0.0)
    output = stack.step(setup.q0, sample)
    terms = output.terms
    # The remainder definition makes the sum exact up to rounding of a few N m terms.
    np.testing.assert_allclose(terms.total(), output.tau_requested_nm, rtol=0, atol=1e-12)
    # At rest on the path the command is gravity: all of it feed-forward, no feedback.
    np.testing.assert_allclose(terms.feedforward_nm, RobotModel().gravity(setup.q0), atol=1e-6)
    assert np.max(np.abs(terms.feedback_nm)) < 1e-6
    assert not terms.friction_nm.any() and not terms.disturbance_nm.any()


def test_build_controller_rejects_keywords_of_another_law():
    """A gain of one law is never reinterpreted for another."""
    with pytest.raises(GainError, match="unknown keyword.*'contour_bandwidth_hz'"):
        build_controller('cartesian_ct', RobotModel(), contour_bandwidth_hz=20.0)
    assert LocalFrameGains().specs()[0].name == 'contour_bandwidth_hz'
