"""Estimation quality: tilt error against the truth, per estimator, on fixed scenarios.

The evidence of issue 4 (docs/estimation.md, "Evidence"). Every scenario runs on the batch path
(``bb_sim.batch``: the plant, MPU-6050 and encoder models, estimator and controller cores of the
graph, in lockstep; ``tests/test_batch_vs_graph.py`` holds it to the graph bit for bit):

- ``rig square``: the sim's rig mode, the axle held in the air and the body tilted
  kinematically by a square wave (amplitude ``RIG_AMPLITUDE``, period ``RIG_PERIOD``), the body
  held still until the release so that the start-up sees a still IMU;
- ``balancing``: the robot released upright and balanced by the LQR on the seed-tuned Kalman
  filter, with the seed's accelerometer noise (the IMU defaults) and a gyro bias that drifts as
  the seed's tuning assumes: ``Q_gyro`` is the variance rate of the bias, so its random walk
  density is ``sqrt(Q_gyro)`` = 0.1 deg/s/sqrt(s) (:data:`SEED_DRIFT_WALK`). ``BALANCE_SEEDS``
  runs, each with its own noise and drift.

In each run every estimator is replayed over the *same* raw IMU samples (``/imu/data_raw`` as
the loop's IMU produced them) through its own ``EstimatorRunner``; the replay of the loop's
estimator equals the loop's ``/tilt`` (checked: ``replay_equals_loop``). Beside the two filters:
the accelerometer-only angle ``atan2(-ax, az)`` of each sample and the gyro-integrated angle
(started like the filters from the start-up samples: angle from their mean specific force,
bias = their mean rate, then ``theta += (rate - bias) dt``). Both filters at their stated
tunings: the Kalman filter the seed's, the complementary filter the time constant of the same
bandwidth (``bb_kalman.complementary.DEFAULT_TIME_CONSTANT``).

Errors are taken over two windows: from the release (0.3 s) on, and the steady part from
``STEADY_FROM`` on (after the release transient). The Kalman filter's bias estimate is compared
with the simulated bias over the steady window, beside the start-up bias (the complementary
filter's, which never changes).

``drift_sweep`` repeats the balancing run (steady window) for several drift densities: where the
Kalman filter's bias tracking starts to pay.
"""

from __future__ import annotations

import math

import numpy as np

RIG_AMPLITUDE = 0.2      # rad
RIG_PERIOD = 4.0         # s
RIG_DURATION = 20.0      # s
BALANCE_TILT = 0.0       # rad: released upright
BALANCE_DURATION = 60.0  # s
BALANCE_SEEDS = (0, 1, 2, 3, 4)
STEADY_FROM = 5.0        # s: the steady window starts here
SEED = 0
SEED_DRIFT_WALK = math.radians(math.sqrt(0.01))
"""rad/s/sqrt(s): the bias random walk the seed's Q_gyro = 0.01 (deg/s)^2/s stands for."""
SWEEP_WALKS = (1.0e-4, SEED_DRIFT_WALK, 3.0e-3, 1.0e-2)   # rad/s/sqrt(s); 1e-4 = IMU default
SWEEP_SEEDS = (0, 1, 2)
LOOP_ESTIMATOR = ('kalman', {})
ESTIMATORS = ('kalman', 'complementary', 'accelerometer only', 'gyro integrated')


def _replay(kind: str, stamps, gyro, accel, params=None):
    """``(tilt, bias)`` per sample (NaN where none) of estimator ``kind`` over raw samples."""
    from bb_kalman.complementary import ComplementaryTilt
    from bb_kalman.estimator import EstimatorRunner
    from bb_kalman.tilt_kalman import TiltKalman
    params = params or {}
    f = TiltKalman(**params) if kind == 'kalman' else ComplementaryTilt(**params)
    runner = EstimatorRunner(f)
    tilt = np.full(len(stamps), np.nan)
    bias = np.full(len(stamps), np.nan)
    for k in range(len(stamps)):
        if np.isnan(gyro[k, 0]):
            continue
        if runner.process(int(stamps[k]), tuple(gyro[k]), tuple(accel[k])):
            tilt[k] = f.angle
            bias[k] = f.bias
    return tilt, bias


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


def estimates(res, loop=LOOP_ESTIMATOR) -> dict:
    """Every estimator over one batch result: ``{'tilt': {name: array}, 'bias': {...},
    'replay_equals_loop': bool}``."""
    from bb_kalman.estimator import DEFAULT_INIT_SAMPLES
    tilt, bias = {}, {}
    for kind in ('kalman', 'complementary'):
        tilt[kind], bias[kind] = _replay(kind, res.stamp_ns, res.raw_gyro, res.raw_accel)
    tilt['accelerometer only'] = np.arctan2(-res.raw_accel[:, 0], res.raw_accel[:, 2])
    tilt['gyro integrated'] = _gyro_integrated(res.stamp_ns, res.raw_gyro, res.raw_accel,
                                               DEFAULT_INIT_SAMPLES)
    kind, params = loop
    replay = tilt[kind]
    if params:
        replay, _ = _replay(kind, res.stamp_ns, res.raw_gyro, res.raw_accel, params)
        label = kind + ' ' + ', '.join(f'{k}={v:g}' for k, v in params.items()) + ' (loop)'
        tilt[label] = replay
    both = ~np.isnan(res.estimate) & ~np.isnan(replay)
    replay_ok = bool(both.any() and np.array_equal(res.estimate[both], replay[both]))
    return {'tilt': tilt, 'bias': bias, 'replay_equals_loop': replay_ok}


def _window(res, est, t_from: float):
    """Samples from ``t_from`` on where the Kalman filter gives an estimate, before a fall."""
    m = ~np.isnan(est['tilt']['kalman']) & (res.t >= t_from)
    fallen = np.nonzero(np.abs(res.tilt) > 0.785)[0]
    if len(fallen):
        m[fallen[0]:] = False
    return m


def errors(res, est, t_from: float) -> dict:
    """{name: (rms, max, n)} [rad] of every estimator over the window from ``t_from``."""
    ready = _window(res, est, t_from)
    out = {}
    for name, e in est['tilt'].items():
        m = ready & ~np.isnan(e)
        err = e[m] - res.tilt[m]
        out[name] = (float(np.sqrt(np.mean(err ** 2))) if m.any() else math.nan,
                     float(np.max(np.abs(err))) if m.any() else math.nan, int(m.sum()))
    return out


def bias_tracking(res, est, t_from: float) -> dict:
    """The Kalman filter's bias against the simulated one over the window from ``t_from`` [rad/s].

    ``rms_kalman``: RMS of (Kalman bias - true bias); ``rms_startup``: RMS of (start-up bias -
    true bias), the error the complementary filter keeps; ``drift``: the true bias's change over
    the whole run after the start-up; ``final_error``: Kalman minus true at the last sample.
    """
    m = _window(res, est, t_from)
    b = est['bias']['kalman']
    true = res.gyro_bias_true
    started = np.nonzero(~np.isnan(b))[0]
    if not m.any() or not len(started):
        return {}
    return {'rms_kalman': float(np.sqrt(np.mean((b[m] - true[m]) ** 2))),
            'rms_startup': float(np.sqrt(np.mean((res.init_bias - true[m]) ** 2))),
            'drift': float(true[m][-1] - true[started[0]]),
            'final_error': float(b[m][-1] - true[m][-1]),
            'true_final': float(true[m][-1])}


def rig_config(duration: float = RIG_DURATION, seed: int = SEED):
    from bb_sim import batch
    return batch.BatchConfig(duration=duration, rig=('square', RIG_AMPLITUDE, RIG_PERIOD),
                             rig_hold=True, seed=seed, imu_seed=seed)


def balance_config(duration: float = BALANCE_DURATION, seed: int = SEED,
                   walk: float = SEED_DRIFT_WALK):
    from bb_sim import batch
    return batch.BatchConfig(duration=duration, initial_tilt=BALANCE_TILT, seed=seed,
                             imu_seed=seed, imu=dict(gyro_bias_random_walk=walk),
                             estimator=LOOP_ESTIMATOR[0], estimator_params=LOOP_ESTIMATOR[1])


def run_scenario(cfg, steady_from: float | None = None) -> dict:
    """One batch run: errors after the release (and from ``steady_from``), bias tracking."""
    from bb_sim import batch
    res = batch.run(cfg)
    est = estimates(res)
    out = {'after release': errors(res, est, cfg.release_time),
           'replay_equals_loop': est['replay_equals_loop'], 'fell': res.fell,
           'fall_time': res.fall_time, 'duration': cfg.duration, 'seed': cfg.seed}
    if steady_from is not None:
        out['steady'] = errors(res, est, steady_from)
        out['bias'] = bias_tracking(res, est, steady_from)
    return out


def mean_rms(runs: list[dict], window: str) -> dict:
    """{estimator: mean over the runs of its RMS error} [rad] in ``window``."""
    names = runs[0][window].keys()
    return {n: float(np.mean([r[window][n][0] for r in runs])) for n in names}


def run(rig_duration: float = RIG_DURATION, balance_duration: float = BALANCE_DURATION,
        seeds=BALANCE_SEEDS, sweep_walks=SWEEP_WALKS, sweep_seeds=SWEEP_SEEDS,
        progress=print) -> dict:
    scenarios = {}
    progress(f'  rig square wave +-{RIG_AMPLITUDE} rad, period {RIG_PERIOD} s, '
             f'{rig_duration} s ...')
    scenarios['rig square'] = run_scenario(rig_config(rig_duration))
    steady_from = min(STEADY_FROM, 0.5 * balance_duration)
    progress(f'  balancing (LQR on the Kalman filter) released upright, gyro bias walk '
             f'{SEED_DRIFT_WALK:.3g} rad/s/sqrt(s), {balance_duration} s, seeds {list(seeds)} ...')
    scenarios['balancing'] = [run_scenario(balance_config(balance_duration, s), steady_from)
                              for s in seeds]
    sweep = []
    for walk in sweep_walks:
        progress(f'  drift sweep: walk {walk:.3g} rad/s/sqrt(s), seeds {list(sweep_seeds)} ...')
        runs = [run_scenario(balance_config(balance_duration, s, walk), steady_from)
                for s in sweep_seeds]
        sweep.append({'walk': walk, 'runs': runs})
    return {'scenarios': scenarios, 'sweep': sweep, 'steady_from': steady_from}


def report(res: dict) -> str:
    from bb_bench.common import table
    lines = []
    rig = res['scenarios']['rig square']
    lines.append(f'rig square ({rig["duration"]:.0f} s after the release; in-loop /tilt == '
                 f'replayed Kalman: {rig["replay_equals_loop"]})')
    lines.append(table([[n, f'{math.degrees(rms):.3f}', f'{math.degrees(mx):.3f}', k]
                        for n, (rms, mx, k) in rig['after release'].items()],
                       ['estimator', 'RMS deg', 'max deg', 'samples']))
    runs = res['scenarios']['balancing']
    fell = [r['seed'] for r in runs if r['fell']]
    lines.append(f'balancing, released upright, {runs[0]["duration"]:.0f} s, seeds '
                 f'{[r["seed"] for r in runs]}' + (f', FELL: seeds {fell}' if fell else '')
                 + '; in-loop /tilt == replayed Kalman: '
                 + str(all(r['replay_equals_loop'] for r in runs)))
    rows = []
    for name in runs[0]['after release']:
        rows.append([name] + [f'{math.degrees(r[w][name][0]):.3f}'
                              for w in ('after release', 'steady') for r in runs]
                    + [f'{math.degrees(mean_rms(runs, w)[name]):.3f}'
                       for w in ('after release', 'steady')])
    seeds = [str(r['seed']) for r in runs]
    lines.append(table(rows, ['RMS deg'] + [f'rel s{s}' for s in seeds]
                       + [f'st s{s}' for s in seeds] + ['mean rel', 'mean steady']))
    lines.append(f'(rel = from the release, st = from {res["steady_from"]:g} s)')
    rows = [[r['seed'], f'{r["bias"]["drift"]:+.4f}', f'{r["bias"]["rms_startup"]:.4f}',
             f'{r["bias"]["rms_kalman"]:.4f}', f'{r["bias"]["final_error"]:+.4f}']
            for r in runs]
    lines.append('gyro bias [rad/s], steady window: the Kalman estimate against the simulated '
                 'bias')
    lines.append(table(rows, ['seed', 'true drift', 'RMS start-up bias err',
                              'RMS Kalman bias err', 'Kalman err at end']))
    if res.get('sweep'):
        lines.append('drift sweep (steady window, mean RMS over seeds, deg)')
        rows = []
        for s in res['sweep']:
            m = mean_rms(s['runs'], 'steady')
            drift = np.mean([abs(r['bias']['drift']) for r in s['runs']])
            rows.append([f'{s["walk"]:.3g}', f'{drift:.4f}',
                         f'{math.degrees(m["kalman"]):.3f}',
                         f'{math.degrees(m["complementary"]):.3f}',
                         f'{m["kalman"] / m["complementary"]:.2f}',
                         f'{math.degrees(m["accelerometer only"]):.3f}',
                         f'{math.degrees(m["gyro integrated"]):.3f}'])
        lines.append(table(rows, ['walk rad/s/rt(s)', 'mean |drift| rad/s', 'kalman',
                                  'complementary', 'K/C', 'accel only', 'gyro int.']))
    return '\n'.join(lines)
