"""bb_sim's PyBullet plant behind the small interfaces the benchmarks drive.

- :class:`PlantAdapter`: the plant as the real-time stand-in simulator uses it (``frame()`` /
  ``step(duty_l, duty_r)``): held at 0 rad until ``release_time`` like the sim, then free.
- :func:`make_core_plant`: one physics step and one sensor period as zero-argument callables,
  for the per-core cost table.
"""

from __future__ import annotations

from bb_sim.plant import Plant  # noqa: F401  (ImportError here = plant not available)

from bb_bringup.bench.latency import Frame

RELEASE_TIME = 0.3


class PlantAdapter:
    """A :class:`bb_sim.plant.Plant` with the RestPlant interface of :mod:`bb_bringup.bench.latency`."""

    def __init__(self, sensor_rate: float, seed: int = 0, physics_rate: float | None = None,
                 release_time: float = RELEASE_TIME, robot=None):
        from bb_description.robot_params import load_robot_params
        robot = robot or load_robot_params()
        physics_rate = physics_rate or max(1000.0, float(sensor_rate))
        self.plant = Plant(robot, physics_rate=physics_rate, sensor_rate=sensor_rate, seed=seed)
        self.plant.reset(0.0)
        self.plant.hold(True)
        self.release_time = release_time

    def frame(self) -> Frame:
        s = self.plant.sample()
        return Frame(t=s.t, tilt=s.tilt, quat_xyzw=s.imu_orientation,
                     gyro=s.imu_angular_velocity, accel=s.imu_specific_force,
                     joint_pos=s.wheel_angle, joint_vel=s.wheel_speed)

    def step(self, duty_l: float, duty_r: float) -> None:
        p = self.plant
        if p.held and p.t >= self.release_time - 1e-12:
            p.hold(False)
        p.step_sensor_period(duty_l, duty_r)

    def close(self) -> None:
        self.plant.close()


def make_core_plant(robot, rate: float, physics_rate: float):
    """(plant, one physics step, one sensor period + sample) for timing.

    The robot starts upright and free at zero duty (it falls over); it is reset every
    200 calls so that the figure is that of a robot standing or falling, not lying.
    """
    plant = Plant(robot, physics_rate=physics_rate, sensor_rate=rate)
    plant.reset(0.02)
    n = [0]

    def step():
        n[0] += 1
        if n[0] % 200 == 0:
            plant.reset(0.02)
        plant.step_physics(0.05, 0.05)

    def period():
        n[0] += 1
        if n[0] % 40 == 0:
            plant.reset(0.02)
        plant.step_sensor_period(0.05, 0.05)
        plant.sample()

    return plant, step, period
