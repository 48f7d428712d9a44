"""Gymnasium environment speed: balancebot/Balance-v0 stepped by the LQR baseline policy, beside
the batch path with the graph's own controller over the same sim time, alternating, one run.

Real-time factor = sim seconds (hold and episode, as both run them) / wall seconds including
every reset (the environment builds the episode's cores and runs the hold at each reset).
Target (issue 17): at least ``TARGET_RTF`` times real time.
"""

from __future__ import annotations

import time

TARGET_RTF = 20.0
EPISODE_SECONDS = 10.0
EPISODES = 3


def run(quick: bool = False, progress=print) -> dict:
    import gymnasium

    import bb_bringup.envs  # noqa: F401
    from bb_bringup.gym_env import LqrPolicy, evaluate
    from bb_bringup import batch
    seconds = 2.0 if quick else EPISODE_SECONDS
    episodes = 1 if quick else EPISODES
    env = gymnasium.make('balancebot/Balance-v0', episode_seconds=seconds)
    policy = LqrPolicy(env)
    out = {'episode_seconds': seconds, 'episodes': episodes,
           'gym': dict(sim_s=0.0, wall_s=0.0, steps=0), 'batch': dict(sim_s=0.0, wall_s=0.0)}
    try:
        evaluate(env, policy, [10 ** 6])          # warm-up (imports, first design)
        for seed in range(episodes):
            progress(f'gym: episode {seed + 1}/{episodes} of {seconds:g} s, then the batch path')
            t0 = time.perf_counter()
            ep = evaluate(env, policy, [seed])[0]
            wall = time.perf_counter() - t0
            g = out['gym']
            g['sim_s'] += ep.sim_seconds
            g['wall_s'] += wall
            g['steps'] += ep.steps
            cfg = env.unwrapped._graph.cfg
            t0 = time.perf_counter()
            res = batch.run(batch.BatchConfig(duration=ep.sim_seconds, seed=cfg.seed,
                                              imu_seed=cfg.imu_seed,
                                              initial_tilt=cfg.initial_tilt))
            out['batch']['wall_s'] += time.perf_counter() - t0
            out['batch']['sim_s'] += float(len(res.t)) / cfg.sensor_rate
    finally:
        env.close()
    for k in ('gym', 'batch'):
        out[k]['realtime_factor'] = out[k]['sim_s'] / out[k]['wall_s']
    g = out['gym']
    g['us_per_step'] = 1e6 * g['wall_s'] / g['steps']
    out['ratio_to_batch'] = g['realtime_factor'] / out['batch']['realtime_factor']
    return out


def report(res: dict) -> str:
    from bb_bringup.bench.common import table
    g, b = res['gym'], res['batch']
    rows = [['gym env + LQR policy', f"{g['sim_s']:.1f}", f"{g['wall_s']:.2f}",
             f"{g['realtime_factor']:.1f}"],
            ['batch path (its controller)', f"{b['sim_s']:.1f}", f"{b['wall_s']:.2f}",
             f"{b['realtime_factor']:.1f}"]]
    ok = g['realtime_factor'] >= TARGET_RTF
    return (table(rows, ['variant', 'sim s', 'wall s', 'x real time']) +
            f"\n{'MET   ' if ok else 'MISSED'} gym env {g['realtime_factor']:.1f} x real time "
            f"(target >= {TARGET_RTF:g}); {res['ratio_to_batch']:.2f} of the batch path; "
            f"{g['us_per_step']:.0f} us per step incl. resets")
