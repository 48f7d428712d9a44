"""Estimation quality: tilt error against the truth, per estimator, on fixed scenarios.

Both scenarios run on the batch path (``bb_sim.batch``: the same plant, MPU-6050 and encoder
models, estimator and controller cores as the graph, in lockstep):

- ``rig square``: the sim's rig mode, the axle held in the air and the body tilted
  kinematically by a square wave (amplitude ``RIG_AMPLITUDE``, period ``RIG_PERIOD``);
- ``balancing``: the robot balancing under the LQR from ``BALANCE_TILT`` with the seed's
  accelerometer noise (the IMU defaults) and a drifting gyro bias (random walk
  ``DRIFT_WALK``, ten times the IMU default, plus the default constant bias); the loop's
  estimator is ``LOOP_ESTIMATOR``.

The rig runs with the Kalman filter in the loop; every estimator is then run over the *same*
raw IMU samples (``/imu/data_raw`` as recorded) through its own ``EstimatorRunner``, so all
see the same data (in the rig there is no feedback, so this equals running each in the loop).
Beside them: the accelerometer-only angle ``atan2(-ax, az)`` of each sample and the
gyro-integrated angle (started, like the filters, from the mean of the start-up samples: angle
from their mean specific force, bias = their mean rate, then ``theta += (rate - bias) dt``).
Errors are taken over the samples after the release (the end of the hold, 0.3 s; the
start-up of the filters is over by then).
"""

from __future__ import annotations

import math

import numpy as np

RIG_AMPLITUDE = 0.2      # rad
RIG_PERIOD = 4.0         # s
RIG_DURATION = 20.0      # s
BALANCE_TILT = 0.05      # rad
BALANCE_DURATION = 30.0  # s
DRIFT_WALK = 1.0e-3      # rad/s/sqrt(s)
SEED = 0
#: The estimator in the loop of the balancing run. With the controller of the morning
#: (git 2b3a5a0 and before) the seed-tuned Kalman filter in the loop let the LQR drop the robot
#: within seconds (see docs/benchmarks.md); every estimator is replayed on the same raw
#: samples anyway, so the loop's filter only decides how the robot moves.
LOOP_ESTIMATOR = ('complementary', {'time_constant': 0.5})


def _replay(kind: str, stamps, gyro, accel, params=None):
    from bb_kalman.complementary import ComplementaryTilt
    from bb_kalman.estimator import EstimatorRunner
    from bb_kalman.tilt_kalman import TiltKalman
    params = params or {}
    f = TiltKalman(**params) if kind == 'kalman' else ComplementaryTilt(**params)
    runner = EstimatorRunner(f)
    out = np.full(len(stamps), np.nan)
    for k in range(len(stamps)):
        if np.isnan(gyro[k, 0]):
            continue
        if runner.process(int(stamps[k]), tuple(gyro[k]), tuple(accel[k])):
            out[k] = f.angle
    return out, f


def _gyro_integrated(stamps, gyro, accel, init_samples: int):
    out = np.full(len(stamps), np.nan)
    idx = [k for k in range(len(stamps)) if not np.isnan(gyro[k, 0])]
    if len(idx) < init_samples:
        return out
    first = idx[:init_samples]
    bias = float(np.mean(gyro[first, 1]))
    theta = math.atan2(-float(np.mean(accel[first, 0])), float(np.mean(accel[first, 2])))
    out[first[-1]] = theta
    prev = stamps[first[-1]]
    for k in idx[init_samples:]:
        theta += (gyro[k, 1] - bias) * (stamps[k] - prev) * 1e-9
        prev = stamps[k]
        out[k] = theta
    return out


def errors(res, t_from: float = 0.0, loop=('kalman', {})) -> dict:
    """{name: (rms, max, n)} [rad] of every estimator on one batch result.

    Over the samples from ``t_from`` on at which the estimators give an estimate, up to the
    first sample beyond 0.785 rad (a fall) if any. ``loop`` = (kind, params) of the estimator
    that ran in the loop: its replay must equal the loop's /tilt (``replay_equals_loop``), and
    it gets a row of its own when its parameters are not the defaults.
    """
    from bb_kalman.estimator import DEFAULT_INIT_SAMPLES
    est = {}
    for kind in ('kalman', 'complementary'):
        est[kind], _ = _replay(kind, res.stamp_ns, res.raw_gyro, res.raw_accel)
    est['accelerometer only'] = np.arctan2(-res.raw_accel[:, 0], res.raw_accel[:, 2])
    est['gyro integrated'] = _gyro_integrated(res.stamp_ns, res.raw_gyro, res.raw_accel,
                                              DEFAULT_INIT_SAMPLES)
    kind, params = loop
    replay = est[kind]
    if params:
        replay, _ = _replay(kind, res.stamp_ns, res.raw_gyro, res.raw_accel, params)
        label = kind + ' ' + ', '.join(f'{k}={v:g}' for k, v in params.items()) + ' (loop)'
        est[label] = replay
    both = ~np.isnan(res.estimate) & ~np.isnan(replay)
    replay_ok = bool(both.any() and np.array_equal(res.estimate[both], replay[both]))
    ready = ~np.isnan(est['kalman']) & (res.t >= t_from)
    fallen = np.nonzero(np.abs(res.tilt) > 0.785)[0]
    if len(fallen):
        ready[fallen[0]:] = False
    out = {}
    for name, e in est.items():
        m = ready & ~np.isnan(e)
        err = e[m] - res.tilt[m]
        out[name] = (float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))), int(m.sum()))
    return {'errors': out, 'replay_equals_loop': replay_ok}


def run(rig_duration: float = RIG_DURATION, balance_duration: float = BALANCE_DURATION,
        seed: int = SEED, progress=print) -> dict:
    from bb_sim import batch
    scenarios = {}
    cfg = batch.BatchConfig(duration=rig_duration, rig=('square', RIG_AMPLITUDE, RIG_PERIOD),
                            rig_hold=True,
                            seed=seed, imu_seed=seed)
    progress(f'  rig square wave +-{RIG_AMPLITUDE} rad, period {RIG_PERIOD} s, '
             f'{rig_duration} s ...')
    res = batch.run(cfg)
    scenarios['rig square'] = dict(errors(res, t_from=cfg.release_time), fell=False,
                                   duration=rig_duration)
    cfg = batch.BatchConfig(duration=balance_duration, initial_tilt=BALANCE_TILT, seed=seed,
                            imu_seed=seed, imu=dict(gyro_bias_random_walk=DRIFT_WALK),
                            estimator=LOOP_ESTIMATOR[0], estimator_params=LOOP_ESTIMATOR[1])
    progress(f'  balancing (LQR, loop estimator {LOOP_ESTIMATOR[0]} {LOOP_ESTIMATOR[1]}) from '
             f'{BALANCE_TILT} rad, gyro bias walk {DRIFT_WALK} rad/s/sqrt(s), '
             f'{balance_duration} s ...')
    res = batch.run(cfg)
    e = errors(res, t_from=cfg.release_time, loop=LOOP_ESTIMATOR)
    drift = res.gyro_bias_true[~np.isnan(res.gyro_bias_true)]
    scenarios['balancing'] = dict(e, fell=res.fell, fall_time=res.fall_time,
                                  duration=balance_duration,
                                  bias_drift=float(drift[-1] - drift[0]) if len(drift) else 0.0)
    return {'scenarios': scenarios}


def report(res: dict) -> str:
    from bb_bench.common import table
    lines = []
    for name, sc in res['scenarios'].items():
        rows = [[est, f'{math.degrees(rms):.3f}', f'{math.degrees(mx):.3f}',
                 f'{rms:.5f}', f'{mx:.5f}', n]
                for est, (rms, mx, n) in sc['errors'].items()]
        head = f'{name} ({sc["duration"]:.0f} s'
        if sc.get('fell'):
            head += f', ROBOT FELL at {sc["fall_time"]:.2f} s: errors up to the fall'
        if 'bias_drift' in sc:
            head += f', true gyro bias drifted {sc["bias_drift"]:+.2e} rad/s'
        head += f'; in-loop /tilt == replayed Kalman: {sc["replay_equals_loop"]})'
        lines.append(head)
        lines.append(table(rows, ['estimator', 'RMS deg', 'max deg', 'RMS rad', 'max rad',
                                  'samples']))
    return '\n'.join(lines)
