"""scripts/replay_estimators.py: a recorded run played into each estimator, compared with the
recorded truth (the docs/bags.md example)."""

import math
import os

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup.launcher import balance
from bb_bringup import replay_estimators as replay

pytestmark = pytest.mark.timeout(400)


def test_compare_interpolates_the_truth_and_reports_degrees():
    truth = [(0.0, 0.0), (1.0, 0.1), (2.0, 0.2)]          # tilt = 0.1 t
    estimates = [(0.5, 0.05 + 0.01), (1.5, 0.15 - 0.01), (3.0, 9.0)]   # the last: past the end
    r = replay.compare(truth, estimates)
    assert r['estimates'] == 2
    assert r['rms_error_deg'] == pytest.approx(math.degrees(0.01))
    assert r['peak_error_deg'] == pytest.approx(math.degrees(0.01))
    assert replay.compare(truth, estimates, skip=1.0)['estimates'] == 1
    assert replay.compare(truth, [])['estimates'] == 0


def test_sim_time_of_a_log_time_is_the_newest_clock():
    clock = [(10.0, 0.0), (10.5, 0.005), (11.0, 0.010)]
    assert replay.sim_time_of([10.0, 10.7, 12.0], clock) == [0.0, 0.005, 0.010]
    assert replay.sim_time_of([1.0, 2.0], []) == [1.0, 2.0]


def test_each_estimator_replayed_on_a_recorded_run_tracks_the_recorded_truth(ros_domain, ros_env,
                                                                              tmp_path):
    r = balance.run(domain_id=ros_domain, lockstep=True, quiet=True, duration=4.0,
                    initial_tilt=0.1, record=str(tmp_path / 'run.mcap'),
                    log_dir=str(tmp_path / 'logs'))
    assert r.exit_code == 0, r.summary
    bag = str(tmp_path / 'run')
    results = replay.run(bag, out_dir=str(tmp_path / 'replay'), env=ros_env, quiet=True)
    assert set(results) == {'kalman', 'complementary', 'model'}
    for name, res in results.items():
        # the run has 800 IMU samples; an estimator starts once calibrated on still samples
        assert res['estimates'] >= 200, (name, res)
        assert res['rms_error_deg'] < 3.0, (name, res)
        assert os.path.isfile(os.path.join(res['bag'], 'metadata.yaml'))
