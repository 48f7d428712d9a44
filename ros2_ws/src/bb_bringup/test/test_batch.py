"""Unit tests of the batch path (bb_bringup.batch): the node graph's data flow in one process.

The comparison with the real graph over DDS is tests/test_batch_vs_graph.py; these tests hold
the pieces to the rules of the nodes they replicate, without DDS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_bringup import batch
from bb_sim.plant import rig_tilt


@pytest.fixture(scope='module')
def robot():
    return load_robot_params()


@pytest.fixture(scope='module')
def short_run():
    return batch.run(batch.BatchConfig(duration=1.0, initial_tilt=0.05))


def test_same_config_gives_bit_identical_runs(short_run):
    again = batch.run(batch.BatchConfig(duration=1.0, initial_tilt=0.05))
    for name in ('tilt', 'estimate', 'duty', 'raw_gyro', 'raw_accel'):
        a, b = getattr(short_run, name), getattr(again, name)
        assert np.array_equal(a, b, equal_nan=True), f'{name} differs between identical runs'
    assert short_run.final_state == again.final_state


def test_the_cores_designed_on_one_blas_thread_give_the_same_run(short_run, monkeypatch):
    from threadpoolctl import threadpool_info
    before = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']
    with batch.one_blas_thread():
        inside = [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas']
    assert inside and all(n == 1 for n in inside), inside
    assert [i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'] == before
    # the designs with BLAS' own threads give the same numbers
    import contextlib
    monkeypatch.setattr(batch, 'one_blas_thread', contextlib.nullcontext)
    free = batch.run(batch.BatchConfig(duration=1.0, initial_tilt=0.05))
    for name in ('tilt', 'estimate', 'duty', 'raw_gyro', 'raw_accel'):
        assert np.array_equal(getattr(short_run, name), getattr(free, name), equal_nan=True), name
    assert short_run.final_state == free.final_state


def test_imu_seed_changes_the_noise_not_the_start(short_run):
    other = batch.run(batch.BatchConfig(duration=1.0, initial_tilt=0.05, imu_seed=1))
    k = np.nonzero(~np.isnan(short_run.raw_accel[:, 0]))[0]
    assert len(k) and not np.array_equal(short_run.raw_accel[k], other.raw_accel[k])
    # the held truth before the first command does not depend on the IMU's noise
    assert short_run.tilt[0] == other.tilt[0] == pytest.approx(0.05, abs=1e-12)


def test_sample_flow_matches_the_nodes(short_run):
    r = short_run
    period = 1.0 / 200.0
    # stamps: the sim's round(step_count * 1e9 / physics_rate), one per period
    assert list(r.stamp_ns[:3]) == [0, 5_000_000, 10_000_000]
    # the IMU node publishes nothing for the first sample it gets (it starts its clock)
    assert np.isnan(r.raw_gyro[0]).all() and not np.isnan(r.raw_gyro[1]).any()
    # the estimator's first estimate is on its 50th raw sample: sim sample 50
    first = int(np.nonzero(~np.isnan(r.estimate))[0][0])
    assert first == 50, f'first estimate at sample {first}, expected 50'
    # before it, every sample is answered [0, 0] by the joint-state rule ("no estimate")
    assert r.answered[:first].all() and r.cut[:first].all() and not r.duty[:first].any()
    # afterwards every sample is answered once (lockstep never waits in vain)
    assert r.answered.all(), f'{int((~r.answered).sum())} samples unanswered'
    assert r.unanswered == 0
    assert r.t[1] - r.t[0] == pytest.approx(period)


def test_body_held_until_release():
    r = batch.run(batch.BatchConfig(duration=0.6, initial_tilt=0.1, release_time=0.3))
    held = r.t < 0.3 - 1e-9
    assert np.all(np.abs(r.tilt[held] - 0.1) < 1e-9), (
        f'tilt moved while held: max deviation {np.max(np.abs(r.tilt[held] - 0.1)):.2e} rad')
    assert np.max(np.abs(r.tilt[~held] - 0.1)) > 1e-4, 'the body never moved after the release'


def test_no_answers_means_motors_off_after_command_timeout():
    # nodes that never receive a sample never answer: the sim keeps duty 0
    r = batch.run(batch.BatchConfig(duration=0.3, initial_tilt=0.05, first_sample=10 ** 6))
    assert r.unanswered == len(r.t) and not r.duty.any()


def test_rig_mode_follows_the_profile_from_t0():
    cfg = batch.BatchConfig(duration=1.0, rig=('sine', 0.2, 1.0))
    r = batch.run(cfg)
    expected = np.array([rig_tilt('sine', t, 0.2, 1.0)[0] for t in r.t])
    assert np.max(np.abs(r.tilt - expected)) < 1e-6, (
        f'rig tilt off the profile by {np.max(np.abs(r.tilt - expected)):.2e} rad')


def test_held_rig_starts_at_release():
    cfg = batch.BatchConfig(duration=1.0, rig=('sine', 0.2, 1.0), rig_hold=True,
                            release_time=0.3)
    r = batch.run(cfg)
    before = r.t < 0.3 - 1e-9
    assert np.max(np.abs(r.tilt[before])) < 1e-9
    after = ~before
    expected = np.array([rig_tilt('sine', t - 0.3, 0.2, 1.0)[0] for t in r.t[after]])
    assert np.max(np.abs(r.tilt[after] - expected)) < 1e-6


def test_estimate_pitch_round_trip():
    rng = np.random.default_rng(0)
    for theta in rng.uniform(-1.2, 1.2, 200):
        assert batch.estimate_pitch(float(theta)) == pytest.approx(theta, abs=1e-12)


def test_lost_first_estimates_delay_the_first_control(robot):
    runs = {n: batch.run(batch.BatchConfig(duration=0.5, initial_tilt=0.05,
                                           lost_first_estimates=n,
                                           controller_params=dict(arm_delay=0.0)))
            for n in (0, 3)}
    first_est = int(np.nonzero(~np.isnan(runs[0].estimate))[0][0])
    first_ctl = {n: int(np.nonzero(~r.cut)[0][0]) for n, r in runs.items()}
    # only the very first estimate can lose the race: once one is noted, joint states wait
    assert first_ctl[0] == first_est and first_ctl[3] == first_est + 1, first_ctl


def test_config_is_checked():
    with pytest.raises(ValueError, match='estimator'):
        batch.BatchConfig(estimator='ekf')
    with pytest.raises(ValueError, match='controller'):
        batch.BatchConfig(controller='mpc')
    with pytest.raises(ValueError, match='duration'):
        batch.BatchConfig(duration=-1.0)
    with pytest.raises(ValueError, match='lost_first_estimates'):
        batch.BatchConfig(lost_first_estimates=-1)


def test_complementary_and_pid_run(short_run):
    r = batch.run(batch.BatchConfig(duration=1.0, initial_tilt=0.05, estimator='complementary',
                                    controller='pid'))
    assert r.answered.all()
    # same plant and IMU seeds: the raw samples are those of the Kalman/LQR run until the
    # first command that is not 0 (the motors start differing only then)
    first_ctl = int(np.nonzero(~r.cut)[0][0])
    assert np.array_equal(r.raw_accel[:first_ctl + 1], short_run.raw_accel[:first_ctl + 1],
                          equal_nan=True)
    assert math.isfinite(r.final_state['tilt'])


def test_the_batch_path_refuses_the_estimator_tunings_the_node_refuses():
    """bb_kalman.tuning, as the estimator node applies it."""
    from bb_bringup.batch import BatchConfig, make_estimator
    from bb_description.robot_params import load_robot_params
    robot = load_robot_params()
    with pytest.raises(ValueError, match='not above the sample period'):
        make_estimator(BatchConfig(estimator='complementary',
                                   estimator_params={'time_constant': 0.004}), robot)
    f, _ = make_estimator(BatchConfig(estimator='complementary', estimator_params={
        'time_constant': 0.004, 'allow_unsafe_tuning': True}), robot)
    assert f.time_constant == 0.004
