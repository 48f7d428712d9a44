"""The generated URDF carries exactly the parameters of robot.yaml (PyBullet's reading: bb_sim/test/test_sim_urdf.py)."""

import xml.etree.ElementTree as ET

import pytest

from bb_description.robot_params import load_robot_params
from bb_description.urdf import WHEEL_JOINTS, robot_urdf


def floats(text):
    return [float(v) for v in text.split()]


def test_urdf_values_are_robot_params():
    p = load_robot_params()
    root = ET.fromstring(robot_urdf(p))
    links = {link.get('name'): link for link in root.findall('link')}
    joints = {j.get('name'): j for j in root.findall('joint')}
    assert set(links) == {'base_link', 'left_wheel', 'right_wheel', 'imu_link'}
    body = links['base_link'].find('inertial')
    assert float(body.find('mass').get('value')) == p.body_mass
    assert floats(body.find('origin').get('xyz')) == [0.0, 0.0, p.com_height]
    inertia = body.find('inertia')
    assert float(inertia.get('iyy')) == p.body_inertia
    assert float(inertia.get('ixx')) == pytest.approx(
        p.body_mass / 12 * (p.body_width ** 2 + p.body_height ** 2))
    box = floats(links['base_link'].find('collision/geometry/box').get('size'))
    assert box == [p.body_depth, p.body_width, p.body_height]
    for name, sign in zip(WHEEL_JOINTS, (1, -1)):
        joint = joints[name]
        assert joint.get('type') == 'continuous'
        assert floats(joint.find('axis').get('xyz')) == [0.0, 1.0, 0.0]
        assert floats(joint.find('origin').get('xyz')) == [0.0, sign * p.wheel_separation / 2, 0.0]
        wheel = links[joint.find('child').get('link')].find('inertial')
        assert float(wheel.find('mass').get('value')) == p.wheel_mass
        w = wheel.find('inertia')
        iyy, ixx, izz = (float(w.get(k)) for k in ('iyy', 'ixx', 'izz'))
        assert iyy == p.wheel_inertia
        assert ixx + izz >= iyy and ixx + iyy >= izz  # a physically possible tensor
    imu = joints['imu_joint']
    assert imu.get('type') == 'fixed' and imu.find('child').get('link') == 'imu_link'
    assert floats(imu.find('origin').get('xyz')) == [0.0, 0.0, p.imu_height]
