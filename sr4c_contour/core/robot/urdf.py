"""
Generate the SR4C URDF from Tables 1 and 2 (``config/sr4c.urdf`` is this module's output).

Each URDF link ``link_i`` has the frame ``{i-1} Rz(theta_i)``: joint i rotates about its z axis,
and the fixed part of DH row i, ``Tz(d_i) Tx(a_i) Rx(alpha_i)``, becomes the origin of joint
i+1 (together with joint i+1's angle offset). The inertial origin of ``link_i`` is therefore
Table 2's centre of mass shifted by ``d_i`` along z, which is the frame convention of
PAPER-NOTES.md. The tool centre point is the fixed frame ``tcp`` = DH frame {6}.

Run ``generate_urdf [path]`` (or ``python -m sr4c_contour.core.robot.urdf``) to rewrite the file;
a test checks that the installed file is in sync with the tables.
"""

import math
import pathlib
import sys
from xml.sax.saxutils import quoteattr

import numpy as np

from sr4c_contour.core.robot.tables import (
    DH_TABLE, DhRow, EFFORT_LIMIT_NM, INERTIA_TABLE, JOINT_NAMES, VELOCITY_LIMIT_RAD_S)

BASE_LINK = 'base_link'
TCP_FRAME = 'tcp'


def default_urdf_path(module_file: 'str | pathlib.Path' = __file__) -> pathlib.Path:
    """
    Locate config/sr4c.urdf for a source checkout or an installed package.

    In the source tree the file is ``<repo>/config/sr4c.urdf``. setup.py installs it to
    ``<prefix>/share/sr4c_contour/config/sr4c.urdf`` while this module goes to
    ``<prefix>/lib/pythonX.Y/site-packages/sr4c_contour/core/robot/``, where the source-tree
    path does not exist.

    :param module_file: path of this module (a parameter so the layouts can be tested).
    :return: the first existing candidate, else the source-tree path.
    """
    # The package directory is three levels up: sr4c_contour/core/robot/urdf.py.
    package = pathlib.Path(module_file).resolve().parents[2]
    source = package.parent / 'config' / 'sr4c.urdf'
    candidates = [source]
    if len(package.parents) > 3:
        # <prefix>/lib/pythonX.Y/site-packages/sr4c_contour -> <prefix>/share/sr4c_contour
        candidates.append(package.parents[3] / 'share' / 'sr4c_contour' / 'config' / 'sr4c.urdf')
    return next((path for path in candidates if path.is_file()), source)


URDF_PATH = default_urdf_path()
LINK_RADIUS_M = 0.025


def _rot_x(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def matrix_to_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """
    Convert a rotation matrix to URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)).

    :param rotation: 3x3 rotation matrix.
    :return: (roll, pitch, yaw) in rad.
    """
    pitch = math.asin(max(-1.0, min(1.0, -rotation[2, 0])))
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return roll, pitch, yaw


def _fmt(values) -> str:
    return ' '.join(f'{v:.15g}' if abs(v) > 1e-15 else '0' for v in values)


def _fixed_part(row: DhRow, next_offset_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Return translation and rotation of Tz(d) Tx(a) Rx(alpha) Rz(next offset)."""
    translation = np.array([row.a_m, 0.0, row.d_m])
    rotation = _rot_x(row.alpha_rad) @ _rot_z(next_offset_rad)
    return translation, rotation


def _link_xml(index: int) -> str:
    row, inertia = DH_TABLE[index], INERTIA_TABLE[index]
    com = np.array(inertia.com_m) + np.array([0.0, 0.0, row.d_m])
    ixx, iyy, izz, ixy, ixz, iyz = inertia.inertia_kg_m2
    visuals = []
    if abs(row.d_m) > 0.0:
        visuals.append((f'0 0 {row.d_m / 2:.15g}', '0 0 0', abs(row.d_m)))
    if abs(row.a_m) > 0.0:
        visuals.append((f'{row.a_m / 2:.15g} 0 {row.d_m:.15g}', f'0 {math.pi / 2:.15g} 0',
                        abs(row.a_m)))
    visual_xml = ''.join(
        f'    <visual>\n      <origin xyz="{xyz}" rpy="{rpy}"/>\n'
        f'      <geometry><cylinder radius="{LINK_RADIUS_M}" length="{length:.15g}"/>'
        '</geometry>\n    </visual>\n'
        for xyz, rpy, length in visuals)
    return (
        f'  <link name="link_{index + 1}">\n'
        '    <inertial>\n'
        f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{inertia.mass_kg:.15g}"/>\n'
        f'      <inertia ixx="{ixx:.15g}" ixy="{ixy:.15g}" ixz="{ixz:.15g}" '
        f'iyy="{iyy:.15g}" iyz="{iyz:.15g}" izz="{izz:.15g}"/>\n'
        '    </inertial>\n'
        f'{visual_xml}'
        '  </link>\n')


def _joint_xml(index: int) -> str:
    row = DH_TABLE[index]
    parent = BASE_LINK if index == 0 else f'link_{index}'
    if index == 0:
        translation, rotation = np.zeros(3), _rot_z(row.theta_offset_rad)
    else:
        translation, rotation = _fixed_part(DH_TABLE[index - 1], row.theta_offset_rad)
    return (
        f'  <joint name={quoteattr(JOINT_NAMES[index])} type="revolute">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="link_{index + 1}"/>\n'
        f'    <origin xyz="{_fmt(translation)}" rpy="{_fmt(matrix_to_rpy(rotation))}"/>\n'
        '    <axis xyz="0 0 1"/>\n'
        f'    <limit lower="{row.lower_rad:.15g}" upper="{row.upper_rad:.15g}" '
        f'effort="{EFFORT_LIMIT_NM[index]:.15g}" velocity="{VELOCITY_LIMIT_RAD_S[index]:.15g}"/>\n'
        '  </joint>\n')


def generate_urdf() -> str:
    """
    Build the URDF text of the SR4C arm from the paper's tables.

    :return: the URDF document as a string.
    """
    translation, rotation = _fixed_part(DH_TABLE[-1], 0.0)
    parts = [
        '<?xml version="1.0"?>\n',
        '<!-- Generated by sr4c_contour.core.robot.urdf from Tables 1 and 2 of Wang et al.'
        ' (2022).\n'
        '     Do not edit by hand: run `generate_urdf`. -->\n',
        '<robot name="sr4c">\n',
        f'  <link name="{BASE_LINK}"/>\n',
    ]
    for index in range(len(DH_TABLE)):
        parts.append(_joint_xml(index))
        parts.append(_link_xml(index))
    parts += [
        '  <joint name="tcp_joint" type="fixed">\n',
        '    <parent link="link_6"/>\n',
        f'    <child link="{TCP_FRAME}"/>\n',
        f'    <origin xyz="{_fmt(translation)}" rpy="{_fmt(matrix_to_rpy(rotation))}"/>\n',
        '  </joint>\n',
        f'  <link name="{TCP_FRAME}"/>\n',
        '</robot>\n',
    ]
    return ''.join(parts)


def main(argv: list[str] | None = None) -> int:
    """
    Write the generated URDF to the given path (default: the package's config/sr4c.urdf).

    :param argv: command-line arguments without the program name.
    :return: process exit code.
    """
    args = sys.argv[1:] if argv is None else argv
    target = pathlib.Path(args[0]) if args else URDF_PATH
    target.write_text(generate_urdf())
    print(f'wrote {target}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
