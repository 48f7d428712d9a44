"""The batch path with late answers (bb_bringup.delayed): the latency that topples the robot
live, and the controller's compensation of it, on the graph's own cores and plant."""

import pytest

from bb_bringup.batch import BatchConfig, run
from bb_bringup.delayed import run_delayed


def _cfg(**kw):
    return BatchConfig(duration=5.0, initial_tilt=0.15, **kw)


def test_no_latency_is_the_batch_path_itself():
    cfg = _cfg(seed=1, imu_seed=1)
    a, b = run(cfg), run_delayed(cfg, 0)
    assert (a.duty == b.duty).all() and (a.tilt == b.tilt).all()


@pytest.mark.parametrize('controller', ['lqr', 'pid'])
def test_three_periods_late_topple_without_compensation_and_balance_with_it(controller):
    cfg = _cfg(controller=controller, seed=2, imu_seed=2)
    off = run_delayed(cfg, 3, compensate=False)
    # LQR: since the observer tests which command acted it swings (2.5 deg, 24 deg/s) instead
    # of falling
    assert off.fell or abs(off.tilt[off.t > 3.0]).max() > 0.03
    on = run_delayed(cfg, 3, compensate=True)
    assert not on.fell
    steady = abs(on.tilt[on.t > 3.0]).max()
    assert steady < 0.03                           # rad: balancing, not swinging


def test_bad_latency_is_refused():
    with pytest.raises(ValueError, match='periods'):
        run_delayed(_cfg(), -1)
    with pytest.raises(ValueError, match='periods'):
        run_delayed(_cfg(), 1.5)


def test_a_stalling_command_path_kicks_the_robot_unless_the_observer_tests_the_commands():
    """The sim receives nothing for 14 periods in every 600 from 1 s on (as measured live: 12
    commands sent, none received in 60 ms): with the observer's test of which command acted
    the robot balances through it; with the former observer it swings or falls."""
    import math
    import numpy as np
    from bb_bringup.delayed import run_stalls
    tails = {}
    for gate in (0.1, math.inf):
        cfg = BatchConfig(duration=8.0, initial_tilt=0.15, seed=0, imu_seed=0,
                          controller_params={'command_gate': gate})
        r = run_stalls(cfg, 14, 600)
        tails[gate] = math.inf if r.fell else float(np.degrees(np.abs(r.tilt[r.t > 2.0]).max()))
    assert tails[0.1] < 2.0, tails
    assert tails[math.inf] > 3 * tails[0.1], tails
    with pytest.raises(ValueError, match='length'):
        run_stalls(_cfg(), 600, 600)
