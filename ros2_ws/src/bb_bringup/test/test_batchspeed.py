"""The batch path's bound (``bb_bringup.bench.batchspeed``): the plant replaying a batch run
moves exactly as in the run, so that its speed is the speed of the run's physics alone."""

import dataclasses

from bb_bringup import batch
from bb_bringup.bench import batchspeed


def test_the_replay_is_the_batch_runs_motion_and_notices_another():
    cfg = batch.BatchConfig(duration=1.0, initial_tilt=0.05)
    res = batch.run(cfg)
    assert res.released_at is not None and res.released_at > 0.0
    out = batchspeed.replay(batch.load_robot_params(), cfg, res)
    assert out['same_trajectory'] and out['realtime_factor'] > 0.0, out
    late = dataclasses.replace(res, released_at=res.released_at + 0.1)   # released later
    assert not batchspeed.replay(batch.load_robot_params(), cfg, late)['same_trajectory']
