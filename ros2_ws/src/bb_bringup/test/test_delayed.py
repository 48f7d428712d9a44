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
def test_three_periods_late_fall_without_compensation_and_balance_with_it(controller):
    cfg = _cfg(controller=controller, seed=2, imu_seed=2)
    assert run_delayed(cfg, 3, compensate=False).fell
    on = run_delayed(cfg, 3, compensate=True)
    assert not on.fell
    steady = abs(on.tilt[on.t > 3.0]).max()
    assert steady < 0.03                           # rad: balancing, not swinging


def test_bad_latency_is_refused():
    with pytest.raises(ValueError, match='periods'):
        run_delayed(_cfg(), -1)
    with pytest.raises(ValueError, match='periods'):
        run_delayed(_cfg(), 1.5)
