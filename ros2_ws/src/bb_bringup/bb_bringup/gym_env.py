"""A Gymnasium environment on the batch path: balance the simulated robot (``balancebot/Balance-v0``).

:class:`BalanceEnv` steps :class:`bb_bringup.batch.BatchGraph` (the graph's cores in one process,
bit-identical with the lockstep graph) one sensor period at a time through its
:meth:`~bb_bringup.batch.BatchGraph.periods` generator, with the agent in the balance controller's
place: the action is the ``/wheel_pwm`` duty, both wheels. Nothing of the episode is written
again here: the hold until the estimator and the controller are ready and the release
(:class:`bb_sim.episode.ReleaseGate`), the pushes, the sensors and the estimator are the batch
path's.

Episode (times in the sim's episode time, 0 at the reset, like ``BatchConfig`` and ``sim_node``):

- :meth:`~BalanceEnv.reset` draws the initial tilt (uniform in ``initial_tilt``), the sim and
  IMU seeds and an optional random push from the environment's generator (``seed=`` seeds it),
  then runs the graph as it is -- body held, the graph's own controller answering -- until the
  body is released; the first observation is that of the release sample;
- every :meth:`~BalanceEnv.step` applies the action for one sensor period (``1 / sensor_rate``,
  5 ms by default) and returns the next sample's observation;
- *terminated* when the true tilt is beyond ``fall_angle`` (the controller's default, 0.785
  rad); *truncated* ``episode_seconds`` after the release.

Observation (float32, clipped to the space's bounds), ``observation=``:

- ``'controller'`` (default), what the controller node sees: ``[theta, theta_dot, phi,
  phi_dot]``: the estimator's tilt [rad] (as read back from its ``/imu/data`` quaternion) and
  bias-corrected rate [rad/s] (the newest estimate), the encoders' mean wheel angle [rad] and
  speed [rad/s] relative to the body (``/joint_states``);
- ``'sensors'``, the raw sensors: ``[gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z,
  phi_left, phi_right, phi_dot_left, phi_dot_right]``: the MPU-6050 sample (``/imu/data_raw``:
  rad/s, m/s^2, body frame) and both encoders.

Reward per step: ``1 - tilt_weight (theta / fall_angle)^2 - duty_weight duty^2
- travel_weight min(1, (x / 1 m)^2)`` with the TRUE tilt ``theta`` and axle travel ``x`` after
the step (so within ``(-duty_weight - travel_weight, 1]`` while up), 0 on the step that falls.

``info``: ``t`` [s], ``tilt`` (true) [rad], ``x`` [m], ``duty`` applied, ``released_at`` [s],
``estimate`` the newest estimated tilt [rad].

Nothing here imports rclpy.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import gymnasium
import numpy as np
from gymnasium import spaces

from bb_control.controller import DEFAULT_FALL_ANGLE, BalanceController, SafetyLimits
from bb_description.robot_params import RobotParams, load_robot_params
from bb_bringup.batch import BatchConfig, BatchGraph, Push, estimate_pitch
from bb_common.joint_states import wheel_means
from bb_description.urdf import WHEEL_JOINTS
from bb_sim.plant import Plant

from bb_bringup.envs import ENV_ID  # noqa: E402,F401  (registers the id too)
OBSERVATIONS = ('controller', 'sensors')
#: Bounds of the observation spaces (generous: a robot that drives 10 m has phi ~ 250 rad).
TILT_BOUND = math.pi                # rad
RATE_BOUND = 35.0                   # rad/s (the MPU-6050's widest range, 2000 deg/s)
ACCEL_BOUND = 16.0 * 9.81 * 1.01    # m/s^2 (its widest range, 16 g)
WHEEL_ANGLE_BOUND = 1.0e4           # rad
WHEEL_SPEED_BOUND = 1.0e3           # rad/s
DEFAULT_EPISODE_SECONDS = 10.0
DEFAULT_INITIAL_TILT = (-0.1, 0.1)  # rad
DEFAULT_PUSH_WINDOW = (1.5, 4.0)    # s, episode time of a random push
HOLD_LIMIT = 10.0                   # s: a graph that is not released by then is an error


def _push(p) -> Push:
    return p if isinstance(p, Push) else Push(*p)


class BalanceEnv(gymnasium.Env):
    """Balance the robot of the batch path (see the module docstring).

    Parameters
    ----------
    observation : {'controller', 'sensors'}
    initial_tilt : float or (float, float)
        Initial tilt [rad]: fixed, or drawn uniformly from ``(low, high)`` at each reset.
    dead_zone, backlash : float
        Drive train: motor dead zone (duty) and gear backlash [rad] (``sim_node``'s options).
    imu_height : float, optional
        IMU above the axle [m] (default: the robot's, ``config/robot.yaml``).
    pushes : sequence of Push or (t, impulse[, height])
        Pushes of every episode: impulse [N s] (+x forward) at ``t`` [s, episode time] at
        ``height`` [m] above the axle.
    random_push : float
        If > 0, each episode also gets one push of an impulse drawn uniformly from
        ``[-random_push, random_push]`` N s at a time drawn from ``push_window`` [s].
    estimator : {'kalman', 'complementary', 'model'}
    sensor_rate, physics_rate : float
        Hz; one step is one sensor period.
    episode_seconds : float
        Truncation, s after the release.
    fall_angle : float
        Termination tilt [rad] (also the graph's controller's during the hold).
    tilt_weight, duty_weight, travel_weight : float
        Reward weights.
    robot : RobotParams, optional
    config : dict, optional
        Further :class:`bb_bringup.batch.BatchConfig` fields (``imu``, ``encoder``,
        ``estimator_params``, ``release_time``, ``pwm_bits``, ...).
    """

    metadata = {'render_modes': []}

    def __init__(self, observation: str = 'controller',
                 initial_tilt: float | tuple = DEFAULT_INITIAL_TILT,
                 dead_zone: float = 0.0, backlash: float = 0.0, imu_height: float | None = None,
                 pushes: Sequence = (), random_push: float = 0.0,
                 push_window: tuple = DEFAULT_PUSH_WINDOW, push_height: float = 0.15,
                 estimator: str = 'kalman', sensor_rate: float = 200.0,
                 physics_rate: float = 1000.0,
                 episode_seconds: float = DEFAULT_EPISODE_SECONDS,
                 fall_angle: float = DEFAULT_FALL_ANGLE, tilt_weight: float = 1.0,
                 duty_weight: float = 0.1, travel_weight: float = 0.1,
                 robot: RobotParams | None = None, config: dict | None = None,
                 render_mode: str | None = None):
        if observation not in OBSERVATIONS:
            raise ValueError(f'observation must be one of {OBSERVATIONS}, got {observation!r}')
        if render_mode is not None:
            raise ValueError(f'no render modes, got render_mode={render_mode!r}')
        lo, hi = (-abs(initial_tilt), abs(initial_tilt)) if np.isscalar(initial_tilt) \
            else (float(initial_tilt[0]), float(initial_tilt[1]))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi
                and max(abs(lo), abs(hi)) < fall_angle):
            raise ValueError(f'initial_tilt must be within +-fall_angle ({fall_angle}), got '
                             f'{initial_tilt!r}')
        if not (math.isfinite(episode_seconds) and episode_seconds > 0):
            raise ValueError(f'episode_seconds must be > 0, got {episode_seconds!r}')
        if not (math.isfinite(random_push) and random_push >= 0):
            raise ValueError(f'random_push must be >= 0 N s, got {random_push!r}')
        robot = robot or load_robot_params()
        if imu_height is not None:
            robot = dataclasses.replace(robot, imu_height=float(imu_height))
        self.robot = robot
        self.observation_mode = observation
        self.initial_tilt = (lo, hi)
        self.pushes = tuple(_push(p) for p in pushes)
        self.random_push = float(random_push)
        self.push_window = (float(push_window[0]), float(push_window[1]))
        self.push_height = float(push_height)
        self.sensor_rate = float(sensor_rate)
        self.period = 1.0 / self.sensor_rate
        self.episode_seconds = float(episode_seconds)
        self.fall_angle = float(fall_angle)
        self.weights = (float(tilt_weight), float(duty_weight), float(travel_weight))
        extra = dict(config or {})
        extra.setdefault('controller_params', {})
        extra['controller_params'] = {'fall_angle': self.fall_angle,
                                      **extra['controller_params']}
        # the template of every episode's BatchConfig (checked here, once)
        self._base = BatchConfig(duration=HOLD_LIMIT + self.episode_seconds + 1.0,
                                 sensor_rate=self.sensor_rate, physics_rate=physics_rate,
                                 estimator=estimator, dead_zone=dead_zone, backlash=backlash,
                                 **extra)
        self._plant = Plant(robot, physics_rate=physics_rate, sensor_rate=self.sensor_rate,
                            dead_zone=dead_zone, backlash=backlash,
                            pwm_bits=self._base.pwm_bits)
        self._pristine = self._plant.save_state()   # every episode starts from this world
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        if observation == 'controller':
            high = np.array([TILT_BOUND, RATE_BOUND, WHEEL_ANGLE_BOUND, WHEEL_SPEED_BOUND])
        else:
            high = np.array([RATE_BOUND] * 3 + [ACCEL_BOUND] * 3 + [WHEEL_ANGLE_BOUND] * 2
                            + [WHEEL_SPEED_BOUND] * 2)
        self._high = high.astype(np.float32)
        self.observation_space = spaces.Box(-self._high, self._high, dtype=np.float32)
        self._graph = None
        self._periods = None
        self._period = None
        self._estimate = None

    # ------------------------------------------------------------------ episode
    def _episode_config(self) -> BatchConfig:
        rng = self.np_random
        lo, hi = self.initial_tilt
        tilt = float(rng.uniform(lo, hi)) if hi > lo else lo
        seed, imu_seed = (int(v) for v in rng.integers(0, 2 ** 31 - 1, size=2))
        pushes = list(self.pushes)
        if self.random_push > 0.0:
            pushes.append(Push(float(rng.uniform(*self.push_window)),
                               float(rng.uniform(-self.random_push, self.random_push)),
                               self.push_height))
        return dataclasses.replace(self._base, initial_tilt=tilt, seed=seed, imu_seed=imu_seed,
                                   pushes=pushes)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode (see the module docstring); returns ``(observation, info)``."""
        super().reset(seed=seed)
        self._close_episode()
        self._plant.restore_state(self._pristine)
        self._graph = BatchGraph(self._episode_config(), self.robot, plant=self._plant)
        self._periods = self._graph.periods()
        self._estimate = None
        p = self._advance(None)
        while self._graph.gate.released_at is None:   # the hand holds the body
            if p.sample.t > HOLD_LIMIT:
                raise RuntimeError(f'the graph was not released within {HOLD_LIMIT} s: '
                                   f'{self._graph.gate.describe()}')
            p = self._advance(None)
        self._released_at = self._graph.gate.released_at
        self._graph.detach_controller()      # the agent is the controller from here on
        self._duty = 0.0
        return self._observation(p), self._info(p)

    def _advance(self, duty):
        try:
            p = self._periods.send(duty) if duty is not None else next(self._periods)
        except StopIteration:
            raise RuntimeError('the batch run ended (call reset())') from None
        if p.estimate is not None:
            self._estimate = p.estimate
        self._period = p
        return p

    def step(self, action):
        """Apply ``action`` (duty in [-1, 1], clipped) for one sensor period."""
        if self._periods is None:
            raise RuntimeError('call reset() before step()')
        duty = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        self._duty = duty
        p = self._advance(duty)
        s = p.sample
        terminated = bool(abs(s.tilt) > self.fall_angle)
        if terminated:
            reward = 0.0
        else:
            wt, wd, wx = self.weights
            reward = (1.0 - wt * (s.tilt / self.fall_angle) ** 2 - wd * duty * duty
                      - wx * min(1.0, s.x * s.x))
        truncated = not terminated and \
            s.t - self._released_at >= self.episode_seconds - 0.5 * self.period
        return self._observation(p), float(reward), terminated, truncated, self._info(p)

    # ------------------------------------------------------------------ views
    def _observation(self, p) -> np.ndarray:
        pos, vel = p.joints
        if self.observation_mode == 'controller':
            theta, rate = self._estimate
            # what the controller node computes: the pitch of the /imu/data quaternion and
            # the wheel means of /joint_states
            obs = [estimate_pitch(theta), rate, *wheel_means(WHEEL_JOINTS, pos, vel)]
        else:
            g, a = p.imu.angular_velocity, p.imu.linear_acceleration
            obs = [g[0], g[1], g[2], a[0], a[1], a[2], pos[0], pos[1], vel[0], vel[1]]
        return np.clip(np.asarray(obs, dtype=np.float32), -self._high, self._high)

    def _info(self, p) -> dict:
        s = p.sample
        return dict(t=s.t, tilt=s.tilt, x=s.x, duty=self._duty if self._graph else 0.0,
                    released_at=self._released_at if hasattr(self, '_released_at') else None,
                    estimate=None if self._estimate is None else self._estimate[0])

    def _close_episode(self) -> None:
        if self._periods is not None:
            self._periods.close()
        self._periods = None

    def close(self) -> None:
        self._close_episode()
        if self._plant is not None:
            self._plant.close()
            self._plant = None


class LqrPolicy:
    """The balance controller's LQR as a baseline policy of the ``'controller'`` observation.

    A :class:`bb_control.controller.BalanceController` in mode ``lqr`` with the node's
    defaults (observer state, safety: motors off beyond ``fall_angle``), except ``arm_delay``
    0: the environment hands over at the release, when the node's own delay has run out.
    Call :meth:`reset` at each episode start; ``policy(obs)`` returns the action.
    """

    def __init__(self, env: gymnasium.Env, **controller_kw):
        u = env.unwrapped
        if getattr(u, 'observation_mode', None) != 'controller':
            raise ValueError("LqrPolicy needs observation='controller'")
        self.robot = u.robot
        self.period = u.period
        self.fall_angle = u.fall_angle
        self.controller_kw = controller_kw
        self.reset()

    def reset(self) -> None:
        if getattr(self, 'core', None) is None:
            self.core = BalanceController(
                self.robot, mode='lqr',
                limits=SafetyLimits(fall_angle=self.fall_angle, arm_delay=0.0),
                control_period=self.period, **self.controller_kw)
        self.core.restart()
        self._k = 0

    def __call__(self, obs) -> np.ndarray:
        t = self._k * self.period
        self._k += 1
        res = self.core.step(float(obs[0]), float(obs[1]), float(obs[2]), float(obs[3]), t)
        return np.array([res.duty], dtype=np.float32)


class RandomPolicy:
    """Uniform random duties from the action space, seeded (the other baseline)."""

    def __init__(self, env: gymnasium.Env, seed: int = 0):
        self.space = env.action_space
        self.space.seed(seed)

    def reset(self) -> None:
        pass

    def __call__(self, obs) -> np.ndarray:
        return self.space.sample()


@dataclasses.dataclass
class Episode:
    """One evaluated episode: its reset seed, return, steps, whether it fell, sim seconds."""

    seed: int
    ret: float
    steps: int
    fell: bool
    sim_seconds: float


def evaluate(env: gymnasium.Env, policy, seeds: Sequence[int]) -> list[Episode]:
    """Run one episode of ``policy`` (``reset()``, ``policy(obs) -> action``) per seed."""
    out = []
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        policy.reset()
        ret, steps = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            ret += reward
            steps += 1
            if terminated or truncated:
                break
        out.append(Episode(int(seed), ret, steps, bool(terminated), info['t']))
    return out
