"""
identify_friction --bag: the lap recorded in a bag gives the model of the lap run in process.

The bag is written through the package's MCAP writer (the recorder's, byte for byte what
rosbags writes, test/ros/test_bag_writer.py), with messages serialised to CDR by rosbags
(rclpy's serialize_message of these wheels appends 8 bytes that rosbags refuses; the recorder
stores what DDS delivers), and read back by rosbags. What it holds is what the controller
of an in-process identification lap measured and commanded, so the fit from the bag must
equal the in-process fit exactly (CDR carries the float64 bytes unchanged). How close that
fit comes to the plant's friction is test_identification_run.py's subject.
"""

import pathlib

import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis.bag_lap import recorded_lap
from sr4c_contour.analysis.identify_cli import main
from sr4c_contour.core.control.friction import load_friction_model
from sr4c_contour.core.experiment.identification_run import identify_friction
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.nodes.error_logger import rosbag_qos
from sr4c_contour.ros import qos
from sr4c_contour.ros.bag_writer import McapBagWriter
from sr4c_contour.ros.conversions import experiment_config_yaml
from sr4c_contour.ros.topics import JOINT_NAMES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# The second friction set of the issue (Coulomb x1.3, viscous x0.7 the realistic preset's),
# another noise seed, a lemniscate of half the size (5.3 s a lap).
COULOMB = np.array([0.52, 0.52, 0.312, 0.104, 0.104, 0.052])
VISCOUS = np.array([0.028, 0.028, 0.021, 0.007, 0.007, 0.007])
RUN = {'path': {'type': 'nurbs', 'a_mm': 50.0},
       'plant': {'preset': 'realistic', 'seed': 3, 'coulomb_friction_nm': COULOMB.tolist(),
                 'viscous_friction_nm_s_per_rad': VISCOUS.tolist()},
       'controller': {'observer': {'bandwidth_hz': 50.0}}}


def joint_state(stamp_ns: int, field: str, values, frame_id: str = '') -> bytes:
    """Return a CDR JointState with one field filled (the others empty)."""
    types = TYPESTORE.types
    arrays = {name: np.array(values if name == field else [], dtype=np.float64)
              for name in ('position', 'velocity', 'effort')}
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=stamp_ns // NS_PER_S,
                                                   nanosec=stamp_ns % NS_PER_S),
        frame_id=frame_id)
    msg = types['sensor_msgs/msg/JointState'](header=header, name=list(JOINT_NAMES), **arrays)
    return bytes(TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def write_lap_bag(bag: pathlib.Path, lap, skip_state_step=None, with_config=True,
                  extra_commands=()) -> None:
    """
    Write experiment_config, joint_states and joint_effort_command of a lap into a bag.

    ``extra_commands``: (step, efforts, frame_id) written after that step's command (another
    publisher's).
    """
    period_ns = NS_PER_S // lap.config['rates.control_hz']
    writer = McapBagWriter(bag)
    writer.open()

    def connection(topic, msgtype, profile):
        return writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                     offered_qos_profiles=[rosbag_qos(profile)])
    if with_config:
        writer.write(connection('/experiment_config', 'std_msgs/msg/String',
                                qos.RECORD_LATCHED_QOS), 0,
                     bytes(TYPESTORE.serialize_cdr(
                         TYPESTORE.types['std_msgs/msg/String'](
                             data=experiment_config_yaml(lap.config)), 'std_msgs/msg/String')))
    states = connection('/joint_states', 'sensor_msgs/msg/JointState', qos.RECORD_QOS)
    commands = connection('/joint_effort_command', 'sensor_msgs/msg/JointState',
                          qos.RECORD_QOS)
    for k, (q, tau) in enumerate(zip(lap.q_measured_rad, lap.command_nm)):
        stamp = k * period_ns
        if k != skip_state_step:
            writer.write(states, stamp, joint_state(stamp, 'position', q))
        writer.write(commands, stamp, joint_state(stamp, 'effort', tau))
        for step, effort, frame_id in extra_commands:
            if step == k:
                writer.write(commands, stamp, joint_state(stamp, 'effort', effort, frame_id))
    writer.close()


@pytest.fixture(scope='module')
def lap():
    """Identify the friction of one lap in process (the reference)."""
    return identify_friction(make_run_config('bag_identification', RUN))


def test_the_bag_gives_the_in_process_model_and_the_plants_friction(lap, tmp_path, capsys):
    """Every parameter, and its standard error, equals the in-process fit."""
    bag = tmp_path / 'bag'
    write_lap_bag(bag, lap)
    out = tmp_path / 'friction.yaml'
    assert main(['--bag', str(bag), '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'recorded in' in printed and 'observer 50 Hz' in printed
    model = load_friction_model(out)
    assert model.coulomb_nm == tuple(f.coulomb_nm for f in lap.fits)
    assert model.viscous_nm_s_per_rad == tuple(f.viscous_nm_s_per_rad for f in lap.fits)
    assert model.coulomb_std_nm == tuple(f.coulomb_std_nm for f in lap.fits)
    assert model.viscous_std_nm_s_per_rad == tuple(f.viscous_std_nm_s_per_rad
                                                   for f in lap.fits)
    assert all(c > 0.5 * truth for c, truth in zip(model.coulomb_nm, COULOMB))  # a real fit


def test_a_gap_ends_the_lap_and_says_so(lap, tmp_path):
    """A step without a measurement ends the consecutive steps the observer can run on."""
    bag = tmp_path / 'bag'
    write_lap_bag(bag, lap, skip_state_step=1000)
    recorded = recorded_lap(bag)
    assert recorded.first_step == 0 and len(recorded.q_measured_rad) == 1000
    np.testing.assert_array_equal(recorded.command_nm, lap.command_nm[:1000])
    assert len(recorded.notes) == 1 and 'steps 1000 and later were left out' in \
        recorded.notes[0]


def test_a_bag_without_the_run_configuration_is_refused(lap, tmp_path, capsys):
    """Without experiment_config the period, model and delay are unknown: exit 2, named."""
    bag = tmp_path / 'bag'
    write_lap_bag(bag, lap, with_config=False)
    assert main(['--bag', str(bag), '--out', str(tmp_path / 'f.yaml')]) == 2
    assert 'experiment_config' in capsys.readouterr().err
    assert not (tmp_path / 'f.yaml').exists()


def test_a_malformed_or_foreign_command_does_not_change_the_lap(lap, tmp_path, capsys):
    """
    Issue 25, items 5c and 2: a NaN command and a second controller's commands in the bag.

    Before, the NaN refused the whole bag ('effort is not finite') and a second controller's
    commands were fitted with the first's. Now the NaN is skipped and counted, the second
    commander's commands are left out, and the lap is no result when there was one (exit 3).
    """
    nan = np.array(lap.command_nm[20], dtype=float)
    nan[2] = np.nan
    bag = tmp_path / 'nan'
    write_lap_bag(bag, lap, extra_commands=[(20, nan, '')])
    recorded = recorded_lap(bag)
    np.testing.assert_array_equal(recorded.command_nm, lap.command_nm)
    assert recorded.not_a_result == () and any(
        '1 malformed /joint_effort_command messages skipped' in n for n in recorded.notes)
    assert main(['--bag', str(bag), '--out', str(tmp_path / 'f.yaml')]) == 0

    second = 'sender=/controller2 run=0123456789ab'
    bag = tmp_path / 'two'
    write_lap_bag(bag, lap, extra_commands=[(k, lap.command_nm[k] + 0.5, second)
                                            for k in range(100, 600)])
    recorded = recorded_lap(bag)
    np.testing.assert_array_equal(recorded.command_nm, lap.command_nm)  # the commander's
    assert any(f"500 commands of '{second}' left out" in n for n in recorded.notes)
    assert any('a second commander' in r for r in recorded.not_a_result)
    capsys.readouterr()
    assert main(['--bag', str(bag), '--out', str(tmp_path / 'g.yaml')]) == 3
    assert 'is NOT a result: a second commander' in capsys.readouterr().err
