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


def test_pieces_time_every_core_of_a_run_and_add_up():
    cfg = batch.BatchConfig(duration=1.5, initial_tilt=0.05)    # the controller steps from 0.55 s
    out = batchspeed.pieces(batch.load_robot_params(), cfg, repeats=1)
    labels = [label for label, _, _ in batchspeed.PIECES]
    assert all(out[label] > 0.0 for label in labels), out      # every piece was called
    top = sum(out[label] for label in labels if not label.startswith(' '))
    assert out['loop, episode, records'] > 0.0 and top < out['total'], out
    inner = [out[label] for label in labels if label.startswith('  ') and not
             label.startswith('   ')]
    assert sum(inner) < out['sensors + estimator (_sense)'] + out[
        'controller (_controller_answer)'], out
