"""The Gymnasium environment balancebot/Balance-v0 (bb_bringup.gym_env) on the batch path.

Outcomes only (no timing): it passes gymnasium's checker, resets are seeded, its episode is the
batch path's up to the release, the options reach the plant, the LQR baseline balances where
a random policy falls.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bb_bringup.envs  # noqa: F401  (registers the id)
from bb_bringup.gym_env import BalanceEnv, LqrPolicy, RandomPolicy, evaluate
from bb_bringup import batch


@pytest.fixture
def env():
    e = gymnasium.make('balancebot/Balance-v0', episode_seconds=3.0)
    yield e
    e.close()


@pytest.mark.parametrize('observation', ['controller', 'sensors'])
def test_passes_the_environment_checker(observation):
    e = gymnasium.make('balancebot/Balance-v0', observation=observation, episode_seconds=0.5,
                       dead_zone=0.04, backlash=0.05, random_push=0.1).unwrapped
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('error', UserWarning)    # a checker warning fails the test
            check_env(e)
    finally:
        e.close()
    assert e.observation_space.shape == ((4,) if observation == 'controller' else (10,))


def test_made_by_id_and_by_module_prefix():
    for env_id in ('balancebot/Balance-v0', 'bb_bringup.envs:balancebot/Balance-v0'):
        e = gymnasium.make(env_id, episode_seconds=0.1)
        try:
            assert isinstance(e.unwrapped, BalanceEnv)
        finally:
            e.close()


def test_seeded_resets(env):
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=4)
    c, _ = env.reset(seed=3)
    assert np.array_equal(a, c)
    assert not np.array_equal(a, b)
    steps = []
    for _ in range(2):
        env.reset(seed=5)
        steps.append([env.step(np.array([0.2], dtype=np.float32))[0] for _ in range(20)])
    assert np.array_equal(np.array(steps[0]), np.array(steps[1]))


def test_episode_starts_at_the_batch_paths_release(env):
    """Up to the release the environment is the batch path (same seeds, same numbers)."""
    obs, info = env.reset(seed=7)
    cfg = env.unwrapped._graph.cfg
    ref = batch.run(batch.BatchConfig(duration=info['released_at'] + 0.01,
                                      initial_tilt=cfg.initial_tilt, seed=cfg.seed,
                                      imu_seed=cfg.imu_seed))
    assert ref.released_at == info['released_at']
    k = int(np.argmin(np.abs(ref.t - info['released_at'])))
    assert ref.tilt[k] == info['tilt']
    assert np.float32(batch.estimate_pitch(ref.estimate[k])) == obs[0]


def test_options_reach_the_plant_and_sensors():
    e = BalanceEnv(dead_zone=0.04, backlash=0.05, imu_height=0.12, episode_seconds=0.1)
    try:
        assert e.robot.imu_height == 0.12
        assert all(m.dead_zone == 0.04 and m.backlash == 0.05 for m in e._plant.motors)
    finally:
        e.close()


def test_lqr_balances_and_beats_random(env):
    seeds = (0, 1)
    lqr = evaluate(env, LqrPolicy(env), seeds)
    rnd = evaluate(env, RandomPolicy(env, seed=0), seeds)
    steps = int(round(3.0 * env.unwrapped.sensor_rate))
    for e in lqr:
        assert not e.fell and e.steps == steps, e
        assert e.ret > 0.9 * steps, e
    assert all(r.fell for r in rnd), rnd
    assert min(e.ret for e in lqr) > 3 * max(r.ret for r in rnd), (lqr, rnd)


def test_a_push_reaches_the_robot():
    """The LQR survives no push and falls after a hard one (at 1.0 s, 1.0 N s)."""
    out = {}
    for impulse in (0.0, 1.0):
        e = gymnasium.make('balancebot/Balance-v0', episode_seconds=2.0,
                           pushes=[(1.0, impulse)], initial_tilt=0.0)
        try:
            out[impulse] = evaluate(e, LqrPolicy(e), (0,))[0]
        finally:
            e.close()
    assert not out[0.0].fell and out[1.0].fell, out


def test_lqr_policy_needs_the_controller_observation():
    e = BalanceEnv(observation='sensors', episode_seconds=0.1)
    try:
        with pytest.raises(ValueError, match='controller'):
            LqrPolicy(e)
    finally:
        e.close()


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match='observation'):
        BalanceEnv(observation='pixels')
    with pytest.raises(ValueError, match='initial_tilt'):
        BalanceEnv(initial_tilt=1.0)
