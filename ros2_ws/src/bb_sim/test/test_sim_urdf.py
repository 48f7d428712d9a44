"""PyBullet reads the generated URDF with exactly the parameters of robot.yaml."""

import pybullet as pb
import pytest

from bb_description.robot_params import load_robot_params
from bb_description.urdf import WHEEL_JOINTS, robot_urdf


def test_pybullet_reads_the_same_masses_and_inertias(tmp_path):
    p = load_robot_params(body_mass=1.234, wheel_inertia=5e-5)
    path = tmp_path / 'robot.urdf'
    path.write_text(robot_urdf(p, with_imu=False))
    cid = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(path), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        assert pb.getNumJoints(robot, physicsClientId=cid) == 2
        body = pb.getDynamicsInfo(robot, -1, physicsClientId=cid)
        assert body[0] == pytest.approx(1.234)
        assert body[2][1] == pytest.approx(p.body_inertia)
        assert body[3] == pytest.approx((0.0, 0.0, p.com_height))
        for j, name in enumerate(WHEEL_JOINTS):
            assert pb.getJointInfo(robot, j, physicsClientId=cid)[1].decode() == name
            wheel = pb.getDynamicsInfo(robot, j, physicsClientId=cid)
            assert wheel[0] == pytest.approx(p.wheel_mass)
            assert wheel[2][1] == pytest.approx(5e-5)
    finally:
        pb.disconnect(physicsClientId=cid)
