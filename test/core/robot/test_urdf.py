"""The committed URDF is the generator's output and encodes Tables 1 and 2 as documented."""

import math
import pathlib
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from sr4c_contour.core.robot.tables import DH_TABLE, INERTIA_TABLE, JOINT_NAMES
from sr4c_contour.core.robot.urdf import (default_urdf_path, generate_urdf, main, TCP_FRAME,
                                          URDF_PATH)

# Located from the test file, independently of the generator's URDF_PATH.
COMMITTED_URDF = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'sr4c.urdf'


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the URDF rotation Rz(yaw) Ry(pitch) Rx(roll), written out independently."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def _floats(text: str) -> np.ndarray:
    return np.array([float(value) for value in text.split()])


def _root() -> ElementTree.Element:
    return ElementTree.fromstring(COMMITTED_URDF.read_text())


def test_committed_urdf_is_in_sync_with_the_generator():
    """config/sr4c.urdf is byte for byte what generate_urdf() writes today."""
    assert COMMITTED_URDF.is_file()
    assert COMMITTED_URDF.read_text() == generate_urdf(), (
        'config/sr4c.urdf is stale: run `python -m sr4c_contour.core.robot.urdf`')


def test_generator_path_points_at_the_committed_file():
    """URDF_PATH (the default for RobotModel.from_urdf_file) is the committed file."""
    assert URDF_PATH.resolve() == COMMITTED_URDF


def test_default_path_in_an_installed_layout(tmp_path):
    """Installed by setup.py, the module finds <prefix>/share/sr4c_contour/config/sr4c.urdf."""
    module = tmp_path / 'lib' / 'python3.11' / 'site-packages' / 'sr4c_contour' / 'core' / 'robot'
    module.mkdir(parents=True)
    share = tmp_path / 'share' / 'sr4c_contour' / 'config'
    share.mkdir(parents=True)
    (share / 'sr4c.urdf').write_text(generate_urdf())
    assert default_urdf_path(module / 'urdf.py') == share / 'sr4c.urdf'
    # With neither file present it falls back to the source-tree location.
    (share / 'sr4c.urdf').unlink()
    expected = tmp_path / 'lib' / 'python3.11' / 'site-packages' / 'config' / 'sr4c.urdf'
    assert default_urdf_path(module / 'urdf.py') == expected


def test_main_writes_the_generated_document(tmp_path, capsys):
    """The generate_urdf entry point writes generate_urdf() to the given path."""
    target = tmp_path / 'out.urdf'
    assert main([str(target)]) == 0
    assert target.read_text() == generate_urdf()
    assert str(target) in capsys.readouterr().out


def test_urdf_names_six_revolute_joints_and_the_tcp():
    """Six revolute joints joint_1..joint_6 in a chain, then a fixed joint to the tcp link."""
    root = _root()
    assert root.tag == 'robot'
    joints = root.findall('joint')
    revolute = [joint for joint in joints if joint.get('type') == 'revolute']
    assert tuple(joint.get('name') for joint in revolute) == JOINT_NAMES
    fixed = [joint for joint in joints if joint.get('type') == 'fixed']
    assert len(fixed) == 1 and fixed[0].find('child').get('link') == TCP_FRAME
    assert len(joints) == 7
    links = {link.get('name') for link in root.findall('link')}
    assert TCP_FRAME in links
    for index, joint in enumerate(revolute):
        assert joint.find('child').get('link') == f'link_{index + 1}'
        np.testing.assert_array_equal(_floats(joint.find('axis').get('xyz')), [0.0, 0.0, 1.0])
        limit = joint.find('limit')
        # Printed with 15 significant digits: a few 1e-15 rad of rounding on +-2 pi.
        assert float(limit.get('lower')) == pytest.approx(DH_TABLE[index].lower_rad, abs=1e-13)
        assert float(limit.get('upper')) == pytest.approx(DH_TABLE[index].upper_rad, abs=1e-13)


def test_joint_2_carries_the_plus_90_degree_offset():
    """Joint 2's origin is Tz(d1) Tx(a1) Rx(alpha1) Rz(+pi/2): the offset of PAPER-NOTES.md."""
    joint = {j.get('name'): j for j in _root().findall('joint')}['joint_2']
    origin = joint.find('origin')
    rotation = _rpy_matrix(*_floats(origin.get('rpy')))
    row = DH_TABLE[0]
    ca, sa = math.cos(row.alpha_rad), math.sin(row.alpha_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    rz_offset = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(+pi/2)
    # rpy is printed with 15 significant digits, so 1e-12 is a generous bound.
    np.testing.assert_allclose(rotation, rx @ rz_offset, atol=1e-12)
    np.testing.assert_allclose(_floats(origin.get('xyz')), [row.a_m, 0.0, row.d_m], atol=1e-15)
    # Without the offset the same origin would be Rx(alpha1) alone: make sure it is not.
    assert np.abs(rotation - rx).max() > 0.5


def test_inertials_are_table_2_in_the_shifted_frame():
    """Each link's inertial origin is Table 2's COM plus d_i along z; mass and inertia copied."""
    links = {link.get('name'): link for link in _root().findall('link')}
    for index, (row, inertia) in enumerate(zip(DH_TABLE, INERTIA_TABLE)):
        inertial = links[f'link_{index + 1}'].find('inertial')
        expected = np.array(inertia.com_m) + [0.0, 0.0, row.d_m]
        np.testing.assert_allclose(_floats(inertial.find('origin').get('xyz')), expected,
                                   atol=1e-15)
        assert float(inertial.find('mass').get('value')) == inertia.mass_kg
        element = inertial.find('inertia')
        values = [float(element.get(key)) for key in ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')]
        assert tuple(values) == inertia.inertia_kg_m2
