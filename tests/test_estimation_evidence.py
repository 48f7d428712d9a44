"""Issue 4's evidence: the estimators against the true tilt, on the rig and while balancing.

The scenarios of ``ros2_ws/src/bb_bringup/bb_bringup/bench/estimation.py`` (the batch path: the graph's cores in
lockstep, equal to the graph bit for bit, see ``test_batch_vs_graph.py``), each estimator at its
stated tuning: the report's for the Kalman filter, the same bandwidth for the complementary
filter. Every assertion message carries the measured figures; docs/estimation.md ("Evidence")
has the full tables from ``scripts/bench.py estimation``.
"""

from __future__ import annotations

import math
import os

import pytest


from bb_bringup.bench import estimation as ev

pytestmark = pytest.mark.timeout(300)

CI_SEEDS = (0, 1)   # of estimation.BALANCE_SEEDS: two 60 s runs keep the test under 10 s


def table(errors: dict) -> str:
    return '\n' + '\n'.join(f'  {name:20s} RMS {math.degrees(rms):.3f} deg, max '
                            f'{math.degrees(mx):.3f} deg, {n} samples'
                            for name, (rms, mx, n) in errors.items())


def rms(errors: dict, name: str) -> float:
    return errors[name][0]


@pytest.fixture(scope='module')
def rig():
    return ev.run_scenario(ev.rig_config(), filters=ev.RIG_FILTERS)


@pytest.fixture(scope='module')
def balancing():
    return [ev.run_scenario(ev.balance_config(seed=s), ev.STEADY_FROM) for s in CI_SEEDS]


@pytest.fixture(scope='module')
def large_drift():
    return [ev.run_scenario(ev.balance_config(seed=s, walk=1.0e-2), ev.STEADY_FROM,
                            filters=ev.RIG_FILTERS) for s in ev.SWEEP_SEEDS]


def test_rig_kalman_beats_accelerometer_and_gyro(rig):
    e = rig['after release']
    assert rig['replay_equals_loop']
    assert all(n > 3000 for _, _, n in e.values()), table(e)
    assert rms(e, 'kalman') < rms(e, 'accelerometer only'), table(e)
    assert rms(e, 'kalman') < rms(e, 'gyro integrated'), table(e)
    # Measured 0.077 deg for both filters: at the same bandwidth the rig cannot tell them
    # apart (a still, constant bias during 20 s). Not a requirement of the rig run; a guard
    # that neither filter is broken relative to the other.
    assert rms(e, 'kalman') < 1.5 * rms(e, 'complementary'), table(e)


@pytest.mark.parametrize('window', ['after release', 'steady'])
def test_balancing_kalman_beats_accelerometer_and_gyro(balancing, window):
    for r in balancing:
        e = r[window]
        assert not r['fell'] and r['replay_equals_loop'], r
        assert rms(e, 'kalman') < rms(e, 'accelerometer only'), f'seed {r["seed"]}' + table(e)
        assert rms(e, 'kalman') < rms(e, 'gyro integrated'), f'seed {r["seed"]}' + table(e)


def test_balancing_bias_estimate_follows_the_simulated_bias(balancing):
    """The Kalman filter's bias tracks the drifting bias: over the steady window its error is
    smaller than that of the start-up bias (which the complementary filter keeps), and at the
    end it is within 3 mrad/s (0.17 deg/s) of the truth."""
    for r in balancing:
        b = r['bias']
        msg = f'seed {r["seed"]}: {b}'
        assert b['rms_kalman'] < b['rms_startup'], msg
        assert abs(b['final_error']) < 3.0e-3, msg


def test_large_drift_kalman_beats_complementary(large_drift):
    """The crossover the drift sweep shows: with a bias walk of 1e-2 rad/s/sqrt(s) (a drift of
    about 0.05 rad/s = 3 deg/s per minute, measured) the complementary filter's fixed bias leaves
    an offset of tau * (its bias error), and the Kalman filter's bias tracking wins on every
    seed."""
    for r in large_drift:
        e = r['steady']
        assert not r['fell'], r
        b = r['bias']
        assert b['rms_startup'] > 0.015, b   # the bias wanders far from its start-up value
        assert rms(e, 'kalman') < rms(e, 'complementary'), f'seed {r["seed"]}' + table(e)
        # and the Kalman filter follows it (measured 0.21-0.41 of the start-up bias's error)
        assert b['rms_kalman'] < 0.5 * b['rms_startup'], b


@pytest.mark.parametrize('window', ['after release', 'steady'])
def test_balancing_model_filter_beats_every_other_estimator(balancing, window):
    """Issue 14, item 4: the model Kalman filter (replayed over the same samples, encoder
    angles and commands as the others) ranks first on every CI seed, in both windows: below the
    report's filter, the complementary filter, the accelerometer-only and the gyro-integrated angle
    (docs/estimation.md, "The model Kalman filter")."""
    for r in balancing:
        e = r[window]
        for other in ('kalman', 'complementary', 'accelerometer only', 'gyro integrated'):
            assert rms(e, 'model') < rms(e, other), f'{window}, seed {r["seed"]}' + table(e)


def test_balancing_model_filter_bias_stays_near_the_simulated_bias(balancing):
    """Issue 14, target 2: the model filter's bias stays within 0.05 rad/s of the simulated
    (drifting) bias throughout. It tracks it less closely than the report's filter's 2-state bias
    loop (RMS over the steady window 3.3 against 2.2 mrad/s on seed 0, docs/estimation.md)."""
    for r in balancing:
        assert r['max_bias_error_model'] < ev.BIAS_TARGET, f'seed {r["seed"]}: {r["bias"]}'


@pytest.mark.xfail(strict=True, reason=(
    'issue 4, not met: with the report\'s tuning and the report-assumed bias drift the Kalman filter '
    'does not beat the same-bandwidth complementary filter while balancing (mean RMS over 5 '
    'seeds 0.319 vs 0.263 deg from the release, 0.146 vs 0.144 deg from 5 s; '
    'docs/estimation.md, "Evidence")'))
def test_balancing_kalman_beats_complementary(balancing):
    for window in ('after release', 'steady'):
        for r in balancing:
            e = r[window]
            assert rms(e, 'kalman') < rms(e, 'complementary'), \
                f'{window}, seed {r["seed"]}' + table(e)
