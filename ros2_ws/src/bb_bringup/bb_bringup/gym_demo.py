#!/usr/bin/env python3
"""Episode returns of a random policy and of the LQR on ``balancebot/Balance-v0``, same seeds.

    scripts/gym_demo.py [--episodes 5] [--seed 0] [--episode-seconds 10] [--dead-zone 0.04]
                        [--backlash 0.05] [--imu-height 0.1] [--random-push 0.3]

Each episode starts at the release of the body (the hold until the estimator is calibrated is
the batch path's, bb_sim.episode.ReleaseGate); the reward and the termination are documented in
docs/gym.md and bb_bringup/gym_env.py. Prints one line per episode and policy, then the means.
"""

from __future__ import annotations

import argparse
import time

import gymnasium

EPISODES = 5
SEED = 0
EPISODE_SECONDS = 10.0


def run(episodes: int = EPISODES, seed: int = SEED, echo=print, **env_kw) -> dict:
    """``{policy: [Episode, ...]}`` for 'random' and 'lqr' over seeds ``seed .. seed+episodes-1``."""
    import bb_bringup.envs  # noqa: F401  (registers the id)
    from bb_bringup.gym_env import LqrPolicy, RandomPolicy, evaluate
    env_kw.setdefault('episode_seconds', EPISODE_SECONDS)
    env = gymnasium.make('balancebot/Balance-v0', **env_kw)
    seeds = list(range(seed, seed + episodes))
    out = {}
    try:
        for name, policy in (('random', RandomPolicy(env, seed)), ('lqr', LqrPolicy(env))):
            t0 = time.perf_counter()
            out[name] = eps = evaluate(env, policy, seeds)
            wall = time.perf_counter() - t0
            for e in eps:
                echo(f'{name:6s} seed {e.seed:3d}: return {e.ret:8.2f} over {e.steps:5d} steps '
                     f'({"fell" if e.fell else "up"}, {e.sim_seconds:.2f} s sim)')
            sim = sum(e.sim_seconds for e in eps)
            echo(f'{name:6s} mean return {sum(e.ret for e in eps) / len(eps):8.2f}, '
                 f'{sum(e.fell for e in eps)}/{len(eps)} fell, {sim / wall:.1f} x real time')
    finally:
        env.close()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--episodes', type=int, default=EPISODES, help=f'default {EPISODES}')
    p.add_argument('--seed', type=int, default=SEED, help=f'first reset seed (default {SEED})')
    p.add_argument('--episode-seconds', type=float, default=EPISODE_SECONDS,
                   help=f'truncation after the release, s (default {EPISODE_SECONDS:g})')
    p.add_argument('--observation', choices=('controller', 'sensors'), default='controller',
                   help="the LQR needs 'controller' (default)")
    p.add_argument('--estimator', choices=('kalman', 'complementary', 'model'), default='kalman')
    p.add_argument('--dead-zone', type=float, default=0.0, help='motor dead zone, duty')
    p.add_argument('--backlash', type=float, default=0.0, help='gear backlash, rad')
    p.add_argument('--imu-height', type=float, default=None, help='IMU above the axle, m')
    p.add_argument('--random-push', type=float, default=0.0,
                   help='largest random push per episode, N s (default 0: none)')
    a = p.parse_args(argv)
    run(a.episodes, a.seed, episode_seconds=a.episode_seconds, observation=a.observation,
        estimator=a.estimator, dead_zone=a.dead_zone, backlash=a.backlash,
        imu_height=a.imu_height, random_push=a.random_push)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
