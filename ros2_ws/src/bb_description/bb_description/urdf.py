"""The robot's URDF, generated from :class:`bb_description.robot_params.RobotParams` (nothing to sync).

Links and frames (REP-103, x forward, y left, z up):

- ``base_link``: the body. Its frame is on the axle (midway between the wheels); its inertial
  frame is the homogeneous box's centre, ``com_height`` above the axle, with the body's mass and
  ``I_yy = body_inertia`` (J_b, pitch); I_xx and I_zz are those of the box
  (``body_depth`` x ``body_width`` x ``body_height``), which only matter for roll and yaw.
  The box geometry (visual and collision) is centred on the centre of mass.
- ``left_wheel`` / ``right_wheel``: at y = +-wheel_separation/2 on the axle, joints
  ``left_wheel_joint`` / ``right_wheel_joint``, type continuous, axis +y (positive = rolling
  forward). Mass ``wheel_mass``, ``I_yy = wheel_inertia`` (J_w, spin); the two transverse moments
  are those of a solid cylinder but at least J_w / 2, so that the tensor is physically possible
  (triangle inequality: the report's J_w is that of a disc twice the wheel's mass). Visual: a
  cylinder; collision: a sphere of the wheel's radius (a single, smooth contact point with the
  ground; a Bullet cylinder rolls with a faceted, jittery contact).
- ``imu_link``: fixed to ``base_link`` at z = ``imu_height`` on the body's centre line, axes
  aligned with the body (``imu_joint``). It has no inertial element; PyBullet would give such a
  link 1 kg, so the plant loads the URDF without it (``with_imu=False``) and computes the mount
  point from ``imu_height``.
"""

from __future__ import annotations

import math

from bb_description.robot_params import RobotParams

ROBOT_NAME = 'balancebot'
WHEEL_JOINTS = ('left_wheel_joint', 'right_wheel_joint')
WHEEL_LINKS = ('left_wheel', 'right_wheel')
IMU_LINK = 'imu_link'


def box_inertia(p: RobotParams) -> tuple[float, float, float]:
    """(I_xx, I_yy, I_zz) of the body about its centre of mass [kg m^2]; I_yy = J_b."""
    m, d, w, h = p.body_mass, p.body_depth, p.body_width, p.body_height
    return (m / 12.0 * (w * w + h * h), p.body_inertia, m / 12.0 * (d * d + w * w))


def wheel_inertia(p: RobotParams) -> tuple[float, float, float]:
    """(I_xx, I_yy, I_zz) of one wheel about its centre [kg m^2]; I_yy = J_w (spin)."""
    m, r, t = p.wheel_mass, p.wheel_radius, p.wheel_width
    transverse = max(m * (3.0 * r * r + t * t) / 12.0, 0.5 * p.wheel_inertia)
    return (transverse, p.wheel_inertia, transverse)


def _inertial(mass: float, xyz: tuple[float, float, float],
              inertia: tuple[float, float, float]) -> str:
    ixx, iyy, izz = inertia
    return (f'    <inertial>\n'
            f'      <origin xyz="{xyz[0]!r} {xyz[1]!r} {xyz[2]!r}" rpy="0 0 0"/>\n'
            f'      <mass value="{mass!r}"/>\n'
            f'      <inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>\n'
            f'    </inertial>\n')


def robot_urdf(p: RobotParams, with_imu: bool = True) -> str:
    """The URDF (XML string) of the robot described by ``p`` (``imu_link`` if ``with_imu``)."""
    com = (0.0, 0.0, p.com_height)
    body_centre = p.com_height  # the box is homogeneous: its centre is the centre of mass
    box = f'{p.body_depth!r} {p.body_width!r} {p.body_height!r}'
    parts = [f'<?xml version="1.0"?>\n<robot name="{ROBOT_NAME}">\n',
             '  <link name="base_link">\n',
             _inertial(p.body_mass, com, box_inertia(p)),
             '    <visual>\n'
             f'      <origin xyz="0 0 {body_centre!r}" rpy="0 0 0"/>\n'
             f'      <geometry><box size="{box}"/></geometry>\n'
             '    </visual>\n'
             '    <collision>\n'
             f'      <origin xyz="0 0 {body_centre!r}" rpy="0 0 0"/>\n'
             f'      <geometry><box size="{box}"/></geometry>\n'
             '    </collision>\n'
             '  </link>\n']
    for joint, link, sign in zip(WHEEL_JOINTS, WHEEL_LINKS, (1.0, -1.0)):
        y = sign * p.wheel_separation / 2.0
        parts += [
            f'  <link name="{link}">\n',
            _inertial(p.wheel_mass, (0.0, 0.0, 0.0), wheel_inertia(p)),
            '    <visual>\n'
            f'      <origin xyz="0 0 0" rpy="{math.pi / 2!r} 0 0"/>\n'
            f'      <geometry><cylinder radius="{p.wheel_radius!r}" length="{p.wheel_width!r}"/>'
            '</geometry>\n'
            '    </visual>\n'
            '    <collision>\n'
            '      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><sphere radius="{p.wheel_radius!r}"/></geometry>\n'
            '    </collision>\n'
            '  </link>\n',
            f'  <joint name="{joint}" type="continuous">\n'
            '    <parent link="base_link"/>\n'
            f'    <child link="{link}"/>\n'
            f'    <origin xyz="0 {y!r} 0" rpy="0 0 0"/>\n'
            '    <axis xyz="0 1 0"/>\n'
            '    <dynamics damping="0" friction="0"/>\n'
            '  </joint>\n']
    if with_imu:
        parts += [
            f'  <link name="{IMU_LINK}"/>\n',
            '  <joint name="imu_joint" type="fixed">\n'
            '    <parent link="base_link"/>\n'
            f'    <child link="{IMU_LINK}"/>\n'
            f'    <origin xyz="0 0 {p.imu_height!r}" rpy="0 0 0"/>\n'
            '  </joint>\n']
    parts.append('</robot>\n')
    return ''.join(parts)
