"""The Kalman filter's gyro-bias estimate converges to the simulated bias, in the node graph.

The real launcher (``scripts/balance.py``, lockstep, headless) balances the robot on the
Kalman filter while the simulated MPU-6050's gyro bias drifts fast (random walk 1e-2
rad/s/sqrt(s), a hundred times the IMU default). From the recording, stamp by stamp:

- the filter's bias = raw gyro y (``/imu/data_raw``) - bias-corrected rate (``/imu/data``, same
  stamp), which must equal what ``/tilt_estimator/gyro_bias`` publishes;
- the simulated bias = raw gyro y - true rate (``/sim/imu``, same stamp) = bias + noise +
  quantisation, averaged over 1 s (the noise, 0.05 deg/s per sample, averages out; the bias
  moves by about 0.01 rad/s in 1 s at this walk).

Batch-path figures for the same scenario are in docs/estimation.md ("Evidence").
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup.launcher import balance
from bb_bringup.launcher import recording
from bb_common.quaternion import has_orientation

pytestmark = pytest.mark.timeout(240)

WALK = 1.0e-2      # rad/s/sqrt(s)
DURATION = 20.0    # s of sim time
SEED = 1
AVERAGE = 1.0      # s: window of the moving average of the simulated bias


def stamped(records) -> dict[int, object]:
    return {r.msg.header.stamp.sec * 10**9 + r.msg.header.stamp.nanosec: r.msg for r in records}


def estimates(records) -> dict[int, object]:
    """The /imu/data with an estimate (not REP-145's "no estimate" of the start-up)."""
    return {t: m for t, m in stamped(records).items() if has_orientation(m)}


def test_kalman_bias_converges_to_the_simulated_bias(ros_domain, tmp_path):
    path = str(tmp_path / 'run.mcap')
    r = balance.run(domain_id=ros_domain, lockstep=True, quiet=True, estimator='kalman',
                    initial_tilt=0.0, duration=DURATION, seed=SEED, record=path,
                    param_overrides=[f'imu:gyro_bias_random_walk:={WALK!r}'])
    assert r.exit_code == 0 and r.figures['stayed_up'], r.summary
    rec = recording.load(path, topics=['/imu/data_raw', '/imu/data', '/sim/imu',
                                       '/tilt_estimator/gyro_bias'])
    raw, true = (stamped(rec[t]) for t in ('/imu/data_raw', '/sim/imu'))
    est = estimates(rec['/imu/data'])
    # one /imu/data per raw sample the estimator took, "no estimate" before its first estimate
    marked = sorted(set(stamped(rec['/imu/data'])) - set(est))
    assert marked and max(marked) < min(est) and set(stamped(rec['/imu/data'])) <= set(raw)
    common = sorted(set(raw) & set(est) & set(true))
    assert len(common) > 0.9 * DURATION * 200, (len(raw), len(est), len(true), len(common))
    t = np.array(common) * 1e-9
    filt = np.array([raw[s].angular_velocity.y - est[s].angular_velocity.y for s in common])
    sim = np.array([raw[s].angular_velocity.y - true[s].angular_velocity.y for s in common])

    # the published bias is the one /imu/data was corrected with (same values, same order)
    published = np.array([m.data for m in (x.msg for x in rec['/tilt_estimator/gyro_bias'])])
    assert len(published) == len(est), (len(published), len(est))
    in_order = np.array([raw[s].angular_velocity.y - est[s].angular_velocity.y
                         for s in sorted(est) if s in raw])
    assert np.allclose(published[-len(in_order):], in_order, atol=1e-12)

    n = int(round(AVERAGE * 200))
    kernel = np.ones(n) / n
    sim_avg = np.convolve(sim, kernel, mode='valid')            # centred at i + n/2
    filt_c = filt[n // 2: n // 2 + len(sim_avg)]
    t_c = t[n // 2: n // 2 + len(sim_avg)]
    start = filt[0]                                              # the start-up bias
    late = t_c >= 5.0
    err = filt_c[late] - sim_avg[late]
    startup_err = start - sim_avg[late]
    excursion = float(np.max(sim_avg) - np.min(sim_avg))
    rms_err = math.sqrt(np.mean(err ** 2))
    figures = (f'bias: start-up {start:+.4f}, simulated at the end {sim_avg[-1]:+.4f}, filter '
               f'at the end {filt_c[-1]:+.4f} rad/s, simulated range {np.min(sim_avg):+.4f} .. '
               f'{np.max(sim_avg):+.4f}; from 5 s: RMS error of the filter {rms_err:.4f}, mean '
               f'{np.mean(err):+.4f}, of the start-up bias '
               f'{math.sqrt(np.mean(startup_err ** 2)):.4f} rad/s')
    # the simulated bias wandered (measured: over 0.037 rad/s, 2 deg/s) ...
    assert excursion > 0.02, figures
    # ... and the filter followed it: measured RMS error 0.0054 rad/s, i.e. 0.15 of the range
    # and under half the error the start-up bias (the complementary filter's) would have had
    assert rms_err < 0.25 * excursion, figures
    # (most of that error is lag: the bias loop's slow pole, about 1.7 s at the report's tuning,
    # behind a bias that rose by 0.04 rad/s in 15 s; measured mean error -0.0048 rad/s)
    assert rms_err < 0.6 * math.sqrt(np.mean(startup_err ** 2)), figures
