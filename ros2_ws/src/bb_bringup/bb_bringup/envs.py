"""Registers the Gymnasium id ``balancebot/Balance-v0`` (import this module, it is all it does).

    import gymnasium
    import bb_bringup.envs  # noqa: F401
    env = gymnasium.make('balancebot/Balance-v0', observation='sensors', dead_zone=0.04)

or without the import: ``gymnasium.make('bb_bringup.envs:balancebot/Balance-v0')`` (gymnasium
imports the module named before the colon). Gymnasium 1.x has no plugin entry points (0.26-0.29
loaded a ``gymnasium.envs`` entry-point group; 1.0 removed it), so a package cannot register an
id on ``import gymnasium`` alone. The environment itself (``bb_bringup.gym_env``) is imported
only by ``gymnasium.make``.
"""

from gymnasium.envs.registration import register, registry

ENV_ID = 'balancebot/Balance-v0'

if ENV_ID not in registry:
    # no max_episode_steps: the environment truncates itself after episode_seconds of sim time,
    # whatever the sensor rate
    register(id=ENV_ID, entry_point='bb_bringup.gym_env:BalanceEnv')
