"""PyBullet plant of the two-wheeled robot: rigid bodies, ground contact, two DC gearmotors.

Pure Python (no rclpy). :class:`Plant` owns one PyBullet physics client (DIRECT by default,
GUI on request), a fixed time step (``1 / physics_rate``, ``setRealTimeSimulation(0)``), the robot
loaded from :func:`bb_description.urdf.robot_urdf` with ``URDF_USE_INERTIA_FROM_FILE`` and a ground plane.
The wheel joints' default velocity motors are switched off (``VELOCITY_CONTROL``, force 0) and
the wheels are driven in ``TORQUE_CONTROL`` by one :class:`bb_sim.motor.GearMotor` each,
evaluated at every physics step with the wheel's current speed relative to the body.

Modes
-----
- free: the robot on the ground, driven by its motors (``balance`` mode of the sim node);
- held (:meth:`Plant.hold`): the body is held still at the tilt and position it had when the
  hold began, as a hand holding the robot while the IMU calibrates; on the ground the robot
  rests on its wheels (prismatic constraint along z: tyre friction resists wheel torques),
  lifted it is fixed in space (fixed constraint); after each step the tilt and horizontal
  position are reset exactly; wheels and motors keep running;
- rig (:meth:`Plant.set_rig`): the axle is held fixed ``RIG_CLEARANCE`` above the ground (wheels
  in the air) and the tilt follows a profile (:func:`rig_tilt`) kinematically, for tuning
  estimators without a controller.

Frames, signs and units: SI, REP-103; tilt about +y positive leaning forward; wheel angles and
speeds relative to the body, positive rolling forward; see :class:`Sample`.

IMU signals at the mount point (``imu_height`` above the axle on the body's centre line): the
specific force is ``R^T (a - g)``, with ``a`` the mount point's acceleration from the finite
difference of its world velocity over the last physics step (so it contains the tangential
``h theta_ddot`` and centripetal ``-h theta_dot^2`` terms) and ``g = (0, 0, -g)``; at rest upright
it reads ``(0, 0, +g)``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile

import numpy as np
import pybullet as pb

from bb_description.robot_params import RobotParams
from bb_description.urdf import robot_urdf

from bb_sim.motor import DEFAULT_MOTOR_INERTIA, GearMotor

RIG_PROFILES = ('sine', 'square', 'steps')
RIG_CLEARANCE = 0.02            # wheels above the ground in rig mode [m]
DEFAULT_GROUND_FRICTION = 1.0   # rubber tyre on a floor (Coulomb, lateral)


def check_rates(physics_rate: float, sensor_rate: float) -> int:
    """Physics steps per sensor period; ValueError unless physics_rate = n * sensor_rate."""
    for name, value in (('physics_rate', physics_rate), ('sensor_rate', sensor_rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f'{name} must be a finite number > 0 Hz, got {value!r}')
    ratio = physics_rate / sensor_rate
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(
            f'physics_rate ({physics_rate} Hz) must be an integer multiple of sensor_rate '
            f'({sensor_rate} Hz); the ratio is {ratio:.6g}')
    return int(n)


def rig_tilt(profile: str, t: float, amplitude: float, period: float) -> tuple[float, float]:
    """Tilt [rad] and tilt rate [rad/s] of a rig profile at time ``t`` [s].

    - ``sine``: ``A sin(2 pi t / T)``;
    - ``square``: +A for the first half period, -A for the second, starting at 0 with edges of
      finite slope: ``A clip(sin(2 pi t / T) / sin(0.1 pi), -1, 1)`` (each edge takes 10 % of a
      half period);
    - ``steps``: 0 -> +A -> 0 -> -A, each level held a quarter period, reached by a ramp taking
      20 % of the quarter.
    """
    if period <= 0.0:
        raise ValueError(f'rig period must be > 0 s, got {period!r}')
    w = 2.0 * math.pi / period
    if profile == 'sine':
        return amplitude * math.sin(w * t), amplitude * w * math.cos(w * t)
    if profile == 'square':
        s0 = math.sin(0.1 * math.pi)
        s = math.sin(w * t) / s0
        if s >= 1.0:
            return amplitude, 0.0
        if s <= -1.0:
            return -amplitude, 0.0
        return amplitude * s, amplitude * w * math.cos(w * t) / s0
    if profile == 'steps':
        quarter = period / 4.0
        u = (t % period) / quarter
        k = min(int(u), 3)
        v = u - k
        start = (0.0, amplitude, 0.0, -amplitude)[k]
        end = (amplitude, 0.0, -amplitude, 0.0)[k]
        ramp = 0.2
        if v >= ramp:
            return end, 0.0
        return start + (end - start) * v / ramp, (end - start) / (ramp * quarter)
    raise ValueError(f'rig profile must be one of {", ".join(RIG_PROFILES)}, got {profile!r}')


@dataclasses.dataclass
class Sample:
    """Ground truth at one instant (all SI; vectors as tuples).

    ``t`` sim time [s]; ``tilt`` [rad] / ``tilt_rate`` [rad/s] about +y; ``wheel_angle`` /
    ``wheel_speed`` (left, right) relative to the body [rad, rad/s]; ``wheel_torque`` (left,
    right) transmitted to the wheels over the last physics step [N m]; ``x`` / ``x_dot`` the
    axle's world x position [m] / velocity [m/s]; ``imu_orientation`` (x, y, z, w) of the body in
    the world; ``imu_angular_velocity`` [rad/s] and ``imu_specific_force`` [m/s^2] in the body
    frame at the mount point.
    """

    t: float
    tilt: float
    tilt_rate: float
    wheel_angle: tuple
    wheel_speed: tuple
    wheel_torque: tuple
    x: float
    x_dot: float
    imu_orientation: tuple
    imu_angular_velocity: tuple
    imu_specific_force: tuple


class Plant:
    """The robot in PyBullet (see module docstring).

    Parameters
    ----------
    params : RobotParams
        The robot.
    physics_rate, sensor_rate : float
        Physics steps per second and samples per second [Hz]; physics_rate must be an integer
        multiple of sensor_rate (ValueError otherwise).
    gui : bool
        PyBullet GUI window instead of DIRECT.
    dead_zone, backlash, pwm_bits, motor_inertia :
        Motor options, see :class:`bb_sim.motor.GearMotor`.
    ground_friction : float
        Coulomb friction coefficient between tyres and ground.
    seed : int
        Seed of everything random in the plant (the physics itself is deterministic).
    """

    def __init__(self, params: RobotParams, physics_rate: float = 1000.0,
                 sensor_rate: float = 200.0, gui: bool = False, dead_zone: float = 0.0,
                 backlash: float = 0.0, pwm_bits: int = 0,
                 motor_inertia: float = DEFAULT_MOTOR_INERTIA,
                 ground_friction: float = DEFAULT_GROUND_FRICTION, seed: int = 0):
        self.params = params
        self.steps_per_sample = check_rates(physics_rate, sensor_rate)
        self.physics_rate = float(physics_rate)
        self.sensor_rate = float(sensor_rate)
        self.dt = 1.0 / self.physics_rate
        if not (math.isfinite(ground_friction) and ground_friction > 0.0):
            raise ValueError(f'ground_friction must be > 0, got {ground_friction!r}')
        self.rng = np.random.default_rng(seed)
        self.motors = [self._make_motor(dead_zone, backlash, pwm_bits, motor_inertia)
                       for _ in range(2)]
        self._client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self._client < 0:
            raise RuntimeError('PyBullet: could not connect a physics client')
        cid = self._client
        if gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_GUI, 0, physicsClientId=cid)
            pb.resetDebugVisualizerCamera(0.8, 30.0, -15.0, [0.0, 0.0, 0.1],
                                          physicsClientId=cid)
        pb.resetSimulation(physicsClientId=cid)
        pb.setGravity(0.0, 0.0, -params.gravity, physicsClientId=cid)
        pb.setTimeStep(self.dt, physicsClientId=cid)
        pb.setRealTimeSimulation(0, physicsClientId=cid)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0,
                                     deterministicOverlappingPairs=1, physicsClientId=cid)
        plane_shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=cid)
        self.ground = pb.createMultiBody(0.0, plane_shape, physicsClientId=cid)
        pb.changeDynamics(self.ground, -1, lateralFriction=1.0, rollingFriction=0.0,
                          spinningFriction=0.0, restitution=0.0, physicsClientId=cid)
        with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as f:
            f.write(robot_urdf(params, with_imu=False))
            path = f.name
        try:
            self.robot = pb.loadURDF(path, [0.0, 0.0, params.wheel_radius],
                                     flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        finally:
            os.unlink(path)
        self.joints = [0, 1]  # left_wheel_joint, right_wheel_joint (order of robot_urdf)
        pb.changeDynamics(self.robot, -1, linearDamping=0.0, angularDamping=0.0,
                          physicsClientId=cid)
        for j in self.joints:
            # Bullet multiplies the two friction coefficients: ground 1.0 x tyre mu.
            pb.changeDynamics(self.robot, j, lateralFriction=ground_friction,
                              rollingFriction=0.0, spinningFriction=0.0, restitution=0.0,
                              jointDamping=0.0, maxJointVelocity=1.0e4, physicsClientId=cid)
        pb.setJointMotorControlArray(self.robot, self.joints, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0, 0.0], forces=[0.0, 0.0],
                                     physicsClientId=cid)
        self._rig = None
        self._held = False
        self._hold_pose = None
        self._hold_kinematic = False
        self._hold_constraint = None
        self._push_force = None
        self._axle_height = params.wheel_radius
        self._axle_height = self._settled_axle_height()
        self.reset()

    def _settled_axle_height(self, steps: int = 100) -> float:
        """Axle height of the upright robot resting on its wheels (the contacts' penetration).

        A robot placed with its wheels just touching the ground has no contact force in its
        first step (Bullet's contact needs penetration), so a torque then spins the wheels
        freely; starting at the settled height avoids that slip.
        """
        self.reset(0.0)
        for _ in range(steps):
            self.step_physics(0.0, 0.0)
        pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
        R = pb.getMatrixFromQuaternion(orn)
        return pos[2] - self.params.com_height * R[8]

    # -- configuration -----------------------------------------------------------------------
    def _make_motor(self, dead_zone, backlash, pwm_bits, motor_inertia) -> GearMotor:
        p = self.params
        return GearMotor(p.motor_km, p.motor_ke, p.motor_resistance, p.motor_friction,
                         p.supply_voltage, dead_zone=dead_zone, pwm_bits=pwm_bits,
                         backlash=backlash, motor_inertia=motor_inertia)

    def configure_motors(self, dead_zone: float = 0.0, backlash: float = 0.0, pwm_bits: int = 0,
                         motor_inertia: float = DEFAULT_MOTOR_INERTIA) -> None:
        """Replace both motor models (state restarts: gap centred, not in contact)."""
        motors = [self._make_motor(dead_zone, backlash, pwm_bits, motor_inertia)
                  for _ in range(2)]
        speeds = self._joint_speeds()
        for m, w in zip(motors, speeds):
            m.reset(w)
        self.motors = motors

    def save_state(self) -> int:
        """Snapshot the PyBullet world (bodies and contact points); returns its id.

        :meth:`reset` sets poses, speeds and the models, but Bullet keeps its contact cache
        from the run before, so a reused plant repeats a run only to about 1e-10 rad; after
        :meth:`restore_state` of a snapshot taken at construction it repeats it bit for bit.
        """
        return pb.saveState(physicsClientId=self._client)

    def restore_state(self, state_id: int) -> None:
        """Back to the PyBullet world of :meth:`save_state` (then :meth:`reset` as usual)."""
        pb.restoreState(state_id, physicsClientId=self._client)

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self._client is not None and self._client >= 0:
            try:
                pb.disconnect(physicsClientId=self._client)
            except pb.error:
                pass
        self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- state setting -------------------------------------------------------------------------
    def _set_body(self, axle, tilt: float, tilt_rate: float, axle_velocity=(0.0, 0.0, 0.0)):
        """Body pose from the axle position and the tilt (pure pitch, no yaw)."""
        L = self.params.com_height
        s, c = math.sin(tilt), math.cos(tilt)
        com = (axle[0] + L * s, axle[1], axle[2] + L * c)
        orn = (0.0, math.sin(tilt / 2.0), 0.0, math.cos(tilt / 2.0))
        # v_com = v_axle + omega x (com - axle), omega = (0, tilt_rate, 0)
        v = (axle_velocity[0] + tilt_rate * L * c, axle_velocity[1],
             axle_velocity[2] - tilt_rate * L * s)
        cid = self._client
        pb.resetBasePositionAndOrientation(self.robot, com, orn, physicsClientId=cid)
        pb.resetBaseVelocity(self.robot, v, (0.0, tilt_rate, 0.0), physicsClientId=cid)

    def reset(self, initial_tilt: float = 0.0, lift: float = 0.0) -> None:
        """Robot at rest, axle ``lift`` above the wheels' ground contact, tilted ``initial_tilt``.

        Sim time restarts at 0; hold, rig mode and a pending push are cleared.
        """
        if not (math.isfinite(initial_tilt) and abs(initial_tilt) < math.pi / 2):
            raise ValueError(
                f'initial_tilt must be finite and within +-pi/2, got {initial_tilt!r}')
        self.t = 0.0
        self.step_count = 0
        self._rig = None
        self._remove_hold_constraint()
        self._held = False
        self._push_force = None
        self._axle0 = (0.0, 0.0, self._axle_height + lift)
        self._set_body(self._axle0, initial_tilt, 0.0)
        for j in self.joints:
            pb.resetJointState(self.robot, j, 0.0, 0.0, physicsClientId=self._client)
        for m in self.motors:
            m.reset(0.0)
        self._wheel_torque = (0.0, 0.0)
        self._v_imu_prev = (0.0, 0.0, 0.0)
        self._v_imu = (0.0, 0.0, 0.0)
        self._accel = (0.0, 0.0, 0.0)

    def hold(self, held: bool) -> None:
        """Hold the body still at its present pose (True) or release it (False)."""
        if held and not self._held:
            pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
            tilt = self._tilt_of(pb.getMatrixFromQuaternion(orn))
            L = self.params.com_height
            axle = (pos[0] - L * math.sin(tilt), pos[1], pos[2] - L * math.cos(tilt))
            self._hold_pose = (axle, tilt)
            self._set_body(axle, tilt, 0.0)
            pos, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self._client)
            # On the ground, the hand keeps the tilt and the horizontal position but lets the
            # robot rest on its wheels (a prismatic constraint along z: the weight is on the
            # tyres, whose friction resists a wheel torque). Lifted, the body is fixed in space
            # (a fixed constraint). After each step the tilt (and position, but the height on
            # the ground) is reset exactly.
            on_ground = axle[2] < self._axle_height + 1.0e-3
            self._hold_kinematic = not on_ground
            self._hold_constraint = pb.createConstraint(
                self.robot, -1, -1, -1, pb.JOINT_PRISMATIC if on_ground else pb.JOINT_FIXED,
                [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], pos,
                childFrameOrientation=orn, physicsClientId=self._client)
            pb.changeConstraint(self._hold_constraint, maxForce=1.0e4,
                                physicsClientId=self._client)
        elif not held:
            self._remove_hold_constraint()
        self._held = bool(held)

    def _remove_hold_constraint(self) -> None:
        if self._hold_constraint is not None:
            pb.removeConstraint(self._hold_constraint, physicsClientId=self._client)
            self._hold_constraint = None

    @property
    def held(self) -> bool:
        return self._held

    def set_rig(self, profile: str | None, amplitude: float = 0.1, period: float = 2.0) -> None:
        """Rig mode: axle fixed in the air, tilt = :func:`rig_tilt` (``profile=None``: off)."""
        if profile is None:
            self._rig = None
            return
        rig_tilt(profile, 0.0, amplitude, period)  # validates
        if not (math.isfinite(amplitude) and abs(amplitude) < math.pi / 2):
            raise ValueError(f'rig amplitude must be within +-pi/2 rad, got {amplitude!r}')
        self.hold(False)
        self._rig = (profile, float(amplitude), float(period), self.t)
        axle = (self._axle0[0], self._axle0[1], self.params.wheel_radius + RIG_CLEARANCE)
        self._rig_axle = axle
        theta, rate = rig_tilt(profile, 0.0, amplitude, period)
        self._set_body(axle, theta, rate)

    def push(self, impulse: float, height: float) -> None:
        """A horizontal impulse [N s] (+x forward) at ``height`` [m] above the axle along the body.

        Applied as a constant force ``impulse / dt`` during the next physics step.
        """
        if not (math.isfinite(impulse) and math.isfinite(height)):
            raise ValueError(
                f'push impulse and height must be finite, got {impulse!r}, {height!r}')
        self._push_force = (impulse / self.dt, float(height))

    # -- stepping -------------------------------------------------------------------------------
    def _joint_speeds(self):
        states = pb.getJointStates(self.robot, self.joints, physicsClientId=self._client)
        return states[0][1], states[1][1]

    def step_physics(self, duty_left: float, duty_right: float) -> None:
        """One physics step of ``dt`` with the given duties (motors evaluated at this step)."""
        cid = self._client
        robot = self.robot
        states = pb.getJointStates(robot, self.joints, physicsClientId=cid)
        dt = self.dt
        ml, mr = self.motors
        tl, bl = ml.step(duty_left, states[0][1], dt)
        tr, br = mr.step(duty_right, states[1][1], dt)
        self._wheel_torque = (tl, tr)
        pb.setJointMotorControlArray(robot, self.joints, pb.TORQUE_CONTROL, forces=(tl, tr),
                                     physicsClientId=cid)
        # The joint motor puts -(tl + tr) on the body; with backlash the stator reaction differs.
        extra = bl + br + tl + tr
        push = self._push_force
        if extra != 0.0 or push is not None:
            pos, orn = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
            R = pb.getMatrixFromQuaternion(orn)
            if extra != 0.0:
                # about the body's y axis (column 1 of R), in world coordinates
                pb.applyExternalTorque(robot, -1, (extra * R[1], extra * R[4], extra * R[7]),
                                       pb.WORLD_FRAME, physicsClientId=cid)
            if push is not None:
                force, height = push
                dz = height - self.params.com_height
                point = (pos[0] + dz * R[2], pos[1] + dz * R[5], pos[2] + dz * R[8])
                # horizontal, along the body's heading (y_body x z_world)
                hx, hy = R[4], -R[1]
                n = math.hypot(hx, hy) or 1.0
                pb.applyExternalForce(robot, -1, (force * hx / n, force * hy / n, 0.0), point,
                                      pb.WORLD_FRAME, physicsClientId=cid)
                self._push_force = None
        pb.stepSimulation(physicsClientId=cid)
        self.step_count += 1
        self.t = self.step_count * dt
        if self._rig is not None:
            profile, amplitude, period, t0 = self._rig
            theta, rate = rig_tilt(profile, self.t - t0, amplitude, period)
            self._drive_body(self._rig_axle, theta, rate)
        elif self._held:
            axle, tilt = self._hold_pose
            self._drive_body(axle, tilt, 0.0, free_z=not self._hold_kinematic)

    def _drive_body(self, axle, tilt: float, tilt_rate: float, free_z: bool = False) -> None:
        """Put the body on its held / rig trajectory after a physics step.

        The hand (or the rig) acts on the body only: through the frictionless wheel joints it
        cannot change the wheels' absolute spin, so the joint speeds (relative to the body) are
        corrected by the change of the body's pitch rate. With ``free_z`` the axle keeps the
        height and vertical speed the step gave it (the robot rests on its wheels).
        """
        cid = self._client
        robot = self.robot
        v, w = pb.getBaseVelocity(robot, physicsClientId=cid)
        vz = 0.0
        if free_z:
            pos, _ = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
            axle = (axle[0], axle[1], pos[2] - self.params.com_height * math.cos(tilt))
            vz = v[2]
        delta = w[1] - tilt_rate   # pitch rate the hand removes (pure pitch: world y = body y)
        if delta != 0.0:
            states = pb.getJointStates(robot, self.joints, physicsClientId=cid)
            for j, st in zip(self.joints, states):
                pb.resetJointState(robot, j, st[0], st[1] + delta, physicsClientId=cid)
        self._set_body(axle, tilt, tilt_rate, (0.0, 0.0, vz))

    def step_sensor_period(self, duty_left: float, duty_right: float) -> None:
        """``steps_per_sample`` physics steps with constant duties; IMU acceleration updated."""
        n = self.steps_per_sample
        for _ in range(n - 1):
            self.step_physics(duty_left, duty_right)
        self._v_imu_prev = self._imu_velocity()
        self.step_physics(duty_left, duty_right)
        self.update_imu_acceleration()

    def update_imu_acceleration(self) -> None:
        """Mount-point acceleration from its velocity now and at the previous call/step.

        :meth:`step_sensor_period` calls it; a caller stepping with :meth:`step_physics` calls
        :meth:`mark_imu_velocity` before its last step and this after.
        """
        v = self._imu_velocity()
        p = self._v_imu_prev
        k = 1.0 / self.dt
        self._accel = ((v[0] - p[0]) * k, (v[1] - p[1]) * k, (v[2] - p[2]) * k)
        self._v_imu = v

    def mark_imu_velocity(self) -> None:
        """Remember the mount point's velocity (call before the last step of a sensor period)."""
        self._v_imu_prev = self._imu_velocity()

    def _imu_velocity(self):
        cid = self._client
        _, orn = pb.getBasePositionAndOrientation(self.robot, physicsClientId=cid)
        v, w = pb.getBaseVelocity(self.robot, physicsClientId=cid)
        R = pb.getMatrixFromQuaternion(orn)
        d = self.params.imu_height - self.params.com_height
        rx, ry, rz = d * R[2], d * R[5], d * R[8]          # mount point - centre of mass
        return (v[0] + w[1] * rz - w[2] * ry,               # v + w x r
                v[1] + w[2] * rx - w[0] * rz,
                v[2] + w[0] * ry - w[1] * rx)

    # -- reading ---------------------------------------------------------------------------------
    @staticmethod
    def _tilt_of(R) -> float:
        # heading h = y_body x z_world (horizontal, well defined up to lying flat)
        hx, hy = R[4], -R[1]
        n = math.hypot(hx, hy) or 1.0
        return math.atan2((R[2] * hx + R[5] * hy) / n, R[8])

    def sample(self) -> Sample:
        """Ground truth and ideal IMU signals now (see :class:`Sample`)."""
        cid = self._client
        robot = self.robot
        pos, orn = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
        v, w = pb.getBaseVelocity(robot, physicsClientId=cid)
        states = pb.getJointStates(robot, self.joints, physicsClientId=cid)
        R = pb.getMatrixFromQuaternion(orn)
        tilt = self._tilt_of(R)
        # body-frame angular velocity: R^T w
        gyro = (R[0] * w[0] + R[3] * w[1] + R[6] * w[2],
                R[1] * w[0] + R[4] * w[1] + R[7] * w[2],
                R[2] * w[0] + R[5] * w[1] + R[8] * w[2])
        a = self._accel
        g = self.params.gravity
        f = (a[0], a[1], a[2] + g)          # a - g_world, g_world = (0, 0, -g)
        force = (R[0] * f[0] + R[3] * f[1] + R[6] * f[2],
                 R[1] * f[0] + R[4] * f[1] + R[7] * f[2],
                 R[2] * f[0] + R[5] * f[1] + R[8] * f[2])
        L = self.params.com_height
        x = pos[0] - L * R[2]               # axle = com - L z_body
        # axle velocity = v_com - w x (L z_body)
        zx, zy, zz = L * R[2], L * R[5], L * R[8]
        x_dot = v[0] - (w[1] * zz - w[2] * zy)
        return Sample(t=self.t, tilt=tilt, tilt_rate=gyro[1],
                      wheel_angle=(states[0][0], states[1][0]),
                      wheel_speed=(states[0][1], states[1][1]),
                      wheel_torque=self._wheel_torque, x=x, x_dot=x_dot,
                      imu_orientation=tuple(orn), imu_angular_velocity=gyro,
                      imu_specific_force=force)

    def linear_momentum(self) -> tuple[float, float, float]:
        """Total linear momentum of body and wheels in the world frame [kg m/s]."""
        cid = self._client
        p = self.params
        v, _ = pb.getBaseVelocity(self.robot, physicsClientId=cid)
        links = pb.getLinkStates(self.robot, self.joints, computeLinkVelocity=1,
                                 physicsClientId=cid)
        total = [p.body_mass * v[i] for i in range(3)]
        for link in links:
            for i in range(3):
                total[i] += p.wheel_mass * link[6][i]
        return tuple(total)
