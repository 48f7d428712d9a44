"""Bare PyBullet stepping of the same robot with the same per-step I/O, no DDS, no cores.

The baseline of the lockstep simulation speed: the robot of ``bb_description.urdf.robot_urdf`` on a
plane, in its own DIRECT client, wheel motors switched off and driven by torque; per physics
step it reads both wheel joint states, sets two wheel torques and the opposite body torque,
and steps; per sensor period it also reads the base pose and velocity (what the sim publishes).
That is the physics and the state I/O every lockstep period needs, with nothing else.
"""

from __future__ import annotations

import os
import tempfile
import time


class BarePyBullet:
    """Minimal PyBullet loop of the robot (see module docstring)."""

    def __init__(self, robot, physics_rate: float = 1000.0, sensor_rate: float = 200.0):
        import pybullet as p
        from bb_description.urdf import WHEEL_JOINTS, robot_urdf
        ratio = physics_rate / sensor_rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f'physics_rate ({physics_rate}) must be an integer multiple of '
                             f'sensor_rate ({sensor_rate})')
        self.p = p
        self.steps_per_period = int(round(ratio))
        self.dt = 1.0 / physics_rate
        self.cid = p.connect(p.DIRECT)
        cid = self.cid
        p.setGravity(0, 0, -robot.gravity, physicsClientId=cid)
        p.setTimeStep(self.dt, physicsClientId=cid)
        p.setRealTimeSimulation(0, physicsClientId=cid)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        p.createMultiBody(0, plane, physicsClientId=cid)
        fd, path = tempfile.mkstemp(suffix='.urdf', prefix='bb-bench-')
        with os.fdopen(fd, 'w') as f:
            f.write(robot_urdf(robot, with_imu=False))
        try:
            self.body = p.loadURDF(path, [0, 0, robot.wheel_radius],
                                   flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        finally:
            os.unlink(path)
        names = {p.getJointInfo(self.body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(p.getNumJoints(self.body, physicsClientId=cid))}
        self.joints = [names[n] for n in WHEEL_JOINTS]
        p.setJointMotorControlArray(self.body, self.joints, p.VELOCITY_CONTROL,
                                    forces=[0.0, 0.0], physicsClientId=cid)
        self.km_r = robot.motor_km / robot.motor_resistance
        self.c = robot.motor_km * robot.motor_ke / robot.motor_resistance + robot.motor_friction
        self.v = robot.supply_voltage

    def period(self, duty_l: float, duty_r: float):
        """One sensor period: per physics step joint states in, torques out, step; then pose."""
        p, cid, body, joints = self.p, self.cid, self.body, self.joints
        for _ in range(self.steps_per_period):
            (pl, wl, _, _), (pr, wr, _, _) = p.getJointStates(body, joints, physicsClientId=cid)
            tl = self.km_r * duty_l * self.v - self.c * wl
            tr = self.km_r * duty_r * self.v - self.c * wr
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=[tl, tr],
                                        physicsClientId=cid)
            p.applyExternalTorque(body, -1, [0.0, -(tl + tr), 0.0], p.LINK_FRAME,
                                  physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
        js = p.getJointStates(body, joints, physicsClientId=cid)
        return pos, orn, lin, ang, js

    def close(self) -> None:
        try:
            self.p.disconnect(physicsClientId=self.cid)
        except Exception:  # noqa: BLE001 - already gone
            pass


def speed(robot, seconds_sim: float = 5.0, physics_rate: float = 1000.0,
          sensor_rate: float = 200.0) -> dict:
    """Sim seconds per wall second of :class:`BarePyBullet` held at zero duty."""
    bare = BarePyBullet(robot, physics_rate, sensor_rate)
    try:
        periods = max(1, int(round(seconds_sim * sensor_rate)))
        t0 = time.perf_counter()
        for _ in range(periods):
            bare.period(0.0, 0.0)
        wall = time.perf_counter() - t0
    finally:
        bare.close()
    sim = periods / sensor_rate
    return {'sim_s': sim, 'wall_s': wall, 'realtime_factor': sim / wall,
            'physics_steps_per_s': periods * bare.steps_per_period / wall}
