"""Estimation quality: tilt error against the truth, per estimator, on fixed scenarios.

The evidence of issue 4 (docs/estimation.md, "Evidence"). Every scenario runs on the batch path
(``bb_bringup.batch``: the plant, MPU-6050 and encoder models, estimator and controller cores of the
graph, in lockstep; ``tests/test_batch_vs_graph.py`` holds it to the graph bit for bit):

- ``rig square``: the sim's rig mode, the axle held in the air and the body tilted
  kinematically by a square wave (amplitude ``RIG_AMPLITUDE``, period ``RIG_PERIOD``), the body
  held still until the release so that the start-up sees a still IMU;
- ``balancing``: the robot released upright and balanced by the LQR on the report-tuned Kalman
  filter, with the report's accelerometer noise (the IMU defaults) and a gyro bias that drifts as
  the report's tuning assumes: ``Q_gyro`` is the variance rate of the bias, so its random walk
  density is ``sqrt(Q_gyro)`` = 0.1 deg/s/sqrt(s) (:data:`REPORT_DRIFT_WALK`). ``BALANCE_SEEDS``
  runs, each with its own noise and drift.

In each run every estimator is replayed over the *same* raw IMU samples (``/imu/data_raw`` as
the loop's IMU produced them) through its own ``EstimatorRunner``; the replay of the loop's
estimator equals the loop's ``/tilt`` (checked: ``replay_equals_loop``). Beside the two filters:
the accelerometer-only angle ``atan2(-ax, az)`` of each sample and the gyro-integrated angle
(started like the filters from the start-up samples: angle from their mean specific force,
bias = their mean rate, then ``theta += (rate - bias) dt``). Both filters at their stated
tunings: the Kalman filter the report's, the complementary filter the time constant of the same
bandwidth (``bb_kalman.complementary.DEFAULT_TIME_CONSTANT``).

Errors are taken over two windows: from the release on (the sim holds the body until the
estimator and the controller are ready, then ``release_time`` more: about 0.55 s in lockstep;
the run's own ``released_at``), and the steady part from ``STEADY_FROM`` on (after the release
transient). The Kalman filter's bias estimate is compared
with the simulated bias over the steady window, beside the start-up bias (the complementary
filter's, which never changes).

``drift_sweep`` repeats the balancing run (steady window) for several drift densities: where the
Kalman filter's bias tracking starts to pay.

The model Kalman filter (``bb_kalman.model_kalman``) is replayed like the other two; it also
reads the encoders and the command, which the batch result records per sample
(``encoder_angle``, ``command``). :func:`run_targets` measures issue 14's targets with *each
filter in the loop* (its own runs, the same seeds): 3a (the default scenario, LQR from 0.15 rad,
20 s, and the balancing-upright one, both windows), 3b (IMU heights, LQR and PID), and target 2
(the model filter's gyro bias against the simulated one, the default run and one with a push).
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
REPORT_DRIFT_WALK = math.radians(math.sqrt(0.01))
"""rad/s/sqrt(s): the bias random walk the report's Q_gyro = 0.01 (deg/s)^2/s stands for."""
SWEEP_WALKS = (1.0e-4, REPORT_DRIFT_WALK, 3.0e-3, 1.0e-2)   # rad/s/sqrt(s); 1e-4 = IMU default
SWEEP_SEEDS = (0, 1, 2)
LOOP_ESTIMATOR = ('kalman', {})
FILTERS = ('kalman', 'complementary', 'model')
ESTIMATORS = FILTERS + ('accelerometer only', 'gyro integrated')
RIG_FILTERS = ('kalman', 'complementary')
"""The rig turns the body about a fixed axle in the air: not the robot on its wheels whose model
the model filter runs, so it is not replayed there."""
# issue 14's targets
DEFAULT_TILT = 0.15          # rad: the default scenario (LQR from 0.15 rad)
DEFAULT_DURATION = 20.0      # s
TARGET_SEEDS = BALANCE_SEEDS
TARGET_RATIO_COMPLEMENTARY = 0.6
TARGET_RATIO_KALMAN = 0.5
IMU_HEIGHTS = (0.001, 0.05, 0.102, 0.15, 0.20)
"""m above the axle (3b); 0.0 runs at 0.001 m: ``RobotParams`` refuses an IMU height of 0."""
HEIGHT_STEADY_FROM = 10.0    # s: 3b's steady window
HEIGHT_TARGET_DEG = 0.5
BIAS_TARGET = 0.05           # rad/s (target 2)
PUSH = (1.5, 0.3, 0.15)      # t [s], impulse [N s], height [m] (target 2's push)


def _replay(kind: str, res, params=None, robot=None, smooth: bool = False, gyro=None,
            accel=None, encoder=None):
    """``(tilt, bias)`` per sample (NaN where none) of estimator ``kind`` over a run's samples.

    Built as the batch path builds its estimator (``bb_bringup.batch.make_estimator``) and fed as
    the loop feeds it: the raw IMU sample, and for the model filter the encoder angle of the
    sample before it and the command that answered it after it. ``smooth`` (model filter
    only): the fixed-interval smoother's tilt and bias over the filter's recorded steps
    (``bb_kalman.model_kalman.rts_smooth``) instead of the filter's. ``gyro``, ``accel``
    ((n, 3) arrays) and ``encoder`` ((n,)) replace the recorded sensor data.
    """
    from bb_description.robot_params import load_robot_params
    from bb_bringup import batch
    f, runner = batch.make_estimator(
        batch.BatchConfig(estimator=kind, estimator_params=dict(params or {})),
        robot or load_robot_params())
    feeds = hasattr(f, 'set_wheel_angle')
    if smooth:
        f.record = []
    stamps = res.stamp_ns
    gyro = res.raw_gyro if gyro is None else gyro
    accel = res.raw_accel if accel is None else accel
    encoder = res.encoder_angle if encoder is None else encoder
    tilt = np.full(len(stamps), np.nan)
    bias = np.full(len(stamps), np.nan)
    started = False
    steps = []
    for k in range(len(stamps)):
        if not np.isnan(gyro[k, 0]):
            started = True
            if feeds and not np.isnan(encoder[k]):
                f.set_wheel_angle(encoder[k])
            if runner.process(int(stamps[k]), tuple(gyro[k]), tuple(accel[k])):
                tilt[k] = f.angle
                bias[k] = f.bias
                steps.append(k)
        if feeds and started and not np.isnan(res.command[k]):
            f.set_command(res.command[k])
    if smooth:
        from bb_kalman.model_kalman import rts_smooth
        if len(f.record) != len(steps):
            raise RuntimeError(f'{len(f.record)} recorded steps for {len(steps)} estimates')
        if steps:
            states, _ = rts_smooth(f.record)
            tilt[steps], bias[steps] = states[:, 2], states[:, 4]
    return tilt, bias


FINE_COUNTS_PER_REV = 100 * 562
"""The encoder of the bound's "true wheel angle" row: the true angle read as by an encoder 100
times finer than the report's (its tick^2/12 is then the filter's figure for it)."""
BOUND_NAMES = ('smoother (bound)', 'smoother, true wheel angle', 'smoother, ideal IMU',
               'accel. angle, noise-free')
"""The bound's rows (:func:`bounds`), beside the estimators in every table of the targets."""


def _record_run(cfg, robot=None):
    """``batch.run`` that also keeps the plant's true IMU signals of each sample: ``(result,
    specific_force (n, 3), angular_velocity (n, 3))`` in the body frame at the mount point."""
    from bb_bringup import batch
    force, rate = [], []
    with batch.BatchGraph(cfg, robot) as graph:
        for p in graph.periods():
            force.append(p.sample.imu_specific_force)
            rate.append(p.sample.imu_angular_velocity)
        res = graph.result
    return res, np.array(force, dtype=float)[:len(res.t)], np.array(rate, dtype=float)[:len(res.t)]


def bounds(res, force, rate, robot=None) -> dict:
    """What the sensors and the model allow on one run: ``{name: tilt per sample}``.

    - ``smoother (bound)``: the fixed-interval Rauch-Tung-Striebel smoother over the model filter
      replayed on the run's own sensor data (the same model, noise figures and gating); it uses
      every sample before and after each estimate, so no causal filter with that model and
      those figures does better on the same data;
    - ``smoother, true wheel angle``: the same with the true mean wheel angle in place of the
      counted one (read as a reading, not as a counter's edges; the encoder's figure then
      :data:`FINE_COUNTS_PER_REV`): the smoother without the encoder's quantisation, which
      leaves the IMU's noise and the model's error;
    - ``smoother, ideal IMU``: the same with a noise-free IMU (the true rate plus the true bias,
      the true specific force; recorded encoder): what the encoder's quantisation and the
      model's error leave (the filter still weighs the IMU by its datasheet figures);
    - ``accel. angle, noise-free``: ``atan2(-f_x, f_z)`` of the true specific force, the
      accelerometer's dynamic error alone (what a filter that takes the accelerometer for
      gravity has to filter out).
    """
    gyro = res.raw_gyro.copy()
    ok = ~np.isnan(gyro[:, 0])
    gyro[ok] = rate[ok]
    gyro[ok, 1] += res.gyro_bias_true[ok]
    accel = res.raw_accel.copy()
    accel[ok] = force[ok]
    true_wheel = 0.5 * (res.wheel_angle[:, 0] + res.wheel_angle[:, 1])
    true_wheel[np.isnan(res.encoder_angle)] = np.nan
    out = {
        'smoother (bound)': _replay('model', res, robot=robot, smooth=True)[0],
        'smoother, true wheel angle': _replay(
            'model', res, dict(encoder_counts_per_rev=FINE_COUNTS_PER_REV,
                               encoder_model='reading'), robot, smooth=True,
            encoder=true_wheel)[0],
        'smoother, ideal IMU': _replay('model', res, robot=robot, smooth=True, gyro=gyro,
                                       accel=accel)[0],
        'accel. angle, noise-free': np.where(ok, np.arctan2(-force[:, 0], force[:, 2]), np.nan),
    }
    return out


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


def estimates(res, loop=LOOP_ESTIMATOR, robot=None, filters=FILTERS) -> dict:
    """Every estimator over one batch result: ``{'tilt': {name: array}, 'bias': {...},
    'replay_equals_loop': bool}``; ``loop`` = ``(kind, params)`` of the estimator in the loop,
    ``filters`` those replayed (the loop's one is always)."""
    from bb_kalman.estimator import DEFAULT_INIT_SAMPLES
    tilt, bias = {}, {}
    for kind in dict.fromkeys(tuple(filters) + (loop[0],)):
        tilt[kind], bias[kind] = _replay(kind, res, robot=robot)
    tilt['accelerometer only'] = np.arctan2(-res.raw_accel[:, 0], res.raw_accel[:, 2])
    tilt['gyro integrated'] = _gyro_integrated(res.stamp_ns, res.raw_gyro, res.raw_accel,
                                               DEFAULT_INIT_SAMPLES)
    kind, params = loop
    replay = tilt[kind]
    if params:
        replay, _ = _replay(kind, res, params, robot)
        label = kind + ' ' + ', '.join(f'{k}={v:g}' for k, v in params.items()) + ' (loop)'
        tilt[label] = replay
    both = ~np.isnan(res.estimate) & ~np.isnan(replay)
    replay_ok = bool(both.any() and np.array_equal(res.estimate[both], replay[both]))
    return {'tilt': tilt, 'bias': bias, 'replay_equals_loop': replay_ok}


def _window(res, est, t_from: float):
    """Samples from ``t_from`` on where the loop's filter gives an estimate, before a fall."""
    m = ~np.isnan(res.estimate) & (res.t >= t_from)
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
    the whole run after the start-up; ``final_error``: Kalman minus true at the last sample;
    ``rms_model``, ``final_error_model``: the same for the model filter's bias.
    """
    m = _window(res, est, t_from)
    b = est['bias'].get('kalman')
    if b is None:
        return {}
    true = res.gyro_bias_true
    started = np.nonzero(~np.isnan(b))[0]
    if not m.any() or not len(started):
        return {}
    out = {'rms_kalman': float(np.sqrt(np.mean((b[m] - true[m]) ** 2))),
           'rms_startup': float(np.sqrt(np.mean((res.init_bias - true[m]) ** 2))),
           'drift': float(true[m][-1] - true[started[0]]),
           'final_error': float(b[m][-1] - true[m][-1]),
           'true_final': float(true[m][-1])}
    bm = est['bias'].get('model')
    if bm is not None and not np.isnan(bm[m]).any():
        out['rms_model'] = float(np.sqrt(np.mean((bm[m] - true[m]) ** 2)))
        out['final_error_model'] = float(bm[m][-1] - true[m][-1])
    return out


def max_bias_error(res, est, name: str = 'model') -> float:
    """Largest |bias estimate - simulated bias| of ``name`` from its first estimate on [rad/s]."""
    b = est['bias'].get(name)
    if b is None:
        return math.nan
    m = ~np.isnan(b)
    fallen = np.nonzero(np.abs(res.tilt) > 0.785)[0]
    if len(fallen):
        m[fallen[0]:] = False
    return float(np.max(np.abs(b[m] - res.gyro_bias_true[m]))) if m.any() else math.nan


def rig_config(duration: float = RIG_DURATION, seed: int = SEED):
    from bb_bringup import batch
    return batch.BatchConfig(duration=duration, rig=('square', RIG_AMPLITUDE, RIG_PERIOD),
                             rig_hold=True, seed=seed, imu_seed=seed)


def balance_config(duration: float = BALANCE_DURATION, seed: int = SEED,
                   walk: float = REPORT_DRIFT_WALK, estimator: str = LOOP_ESTIMATOR[0]):
    """The balancing-upright scenario (``estimator`` in the loop; default the report's filter)."""
    from bb_bringup import batch
    params = LOOP_ESTIMATOR[1] if estimator == LOOP_ESTIMATOR[0] else {}
    return batch.BatchConfig(duration=duration, initial_tilt=BALANCE_TILT, seed=seed,
                             imu_seed=seed, imu=dict(gyro_bias_random_walk=walk),
                             estimator=estimator, estimator_params=dict(params))


def default_config(estimator: str, seed: int = SEED, duration: float = DEFAULT_DURATION,
                   controller: str = 'lqr', pushes=()):
    """The default scenario: ``controller`` on ``estimator`` from 0.15 rad, the IMU defaults."""
    from bb_bringup import batch
    return batch.BatchConfig(duration=duration, initial_tilt=DEFAULT_TILT, seed=seed,
                             imu_seed=seed, estimator=estimator, controller=controller,
                             pushes=list(pushes))


def run_scenario(cfg, steady_from: float | None = None, robot=None, filters=FILTERS,
                 with_bounds: bool = False) -> dict:
    """One batch run: errors after the release (and from ``steady_from``), bias tracking.

    ``loop``: the loop estimator's own errors (``'after release'`` / ``'steady'`` entries of
    ``cfg.estimator``); ``max_bias_error_model``: :func:`max_bias_error` of the model filter.
    ``with_bounds``: the rows of :func:`bounds` too (same run, same windows).
    """
    from bb_bringup import batch
    if with_bounds:
        res, force, rate = _record_run(cfg, robot)
    else:
        res = batch.run(cfg, robot)
    est = estimates(res, (cfg.estimator, cfg.estimator_params), robot, filters)
    if with_bounds:
        est['tilt'].update(bounds(res, force, rate, robot))
    release = res.released_at if res.released_at is not None else cfg.release_time
    out = {'after release': errors(res, est, release), 'released_at': res.released_at,
           'replay_equals_loop': est['replay_equals_loop'], 'fell': res.fell,
           'fall_time': res.fall_time, 'duration': cfg.duration, 'seed': cfg.seed,
           'loop': cfg.estimator, 'max_bias_error_model': max_bias_error(res, est)}
    if steady_from is not None:
        out['steady'] = errors(res, est, steady_from)
        out['bias'] = bias_tracking(res, est, steady_from)
        m = (res.t >= steady_from) & ~np.isnan(res.tilt)
        out['steady_rms_tilt'] = float(np.sqrt(np.mean(res.tilt[m] ** 2))) if m.any() \
            else math.nan
    return out


def mean_rms(runs: list[dict], window: str) -> dict:
    """{estimator: mean over the runs of its RMS error} [rad] in ``window``."""
    names = runs[0][window].keys()
    return {n: float(np.mean([r[window][n][0] for r in runs])) for n in names}


def run_targets(seeds=TARGET_SEEDS, default_duration: float = DEFAULT_DURATION,
                balance_duration: float = BALANCE_DURATION, heights=IMU_HEIGHTS,
                height_duration: float = DEFAULT_DURATION, filters=FILTERS,
                progress=print) -> dict:
    """Issue 14's targets 2, 3a and 3b, each filter in the loop (its own runs, the same seeds).

    ``'3a'``: ``{scenario: {filter: [run_scenario, ...]}}`` for ``'default'`` and
    ``'upright'``; ``'3b'``: ``{(height, controller, filter): run_scenario}`` (seed 0, steady
    window from ``HEIGHT_STEADY_FROM``); ``'bias'``: ``{'default' | 'push': max |model bias -
    simulated bias|}`` with the model filter in the loop, seed 0.
    """
    from bb_description.robot_params import load_robot_params
    from bb_bringup.batch import Push
    steady_from = min(STEADY_FROM, 0.5 * default_duration)
    out = {'3a': {'default': {}, 'upright': {}}, '3b': {}, 'bias': {}, 'seeds': list(seeds),
           'steady_from': steady_from, 'height_steady_from':
               min(HEIGHT_STEADY_FROM, 0.5 * height_duration)}
    for f in filters:
        progress(f'  3a default: LQR on {f} from {DEFAULT_TILT} rad, {default_duration} s, '
                 f'seeds {list(seeds)} ...')
        out['3a']['default'][f] = [run_scenario(default_config(f, s, default_duration),
                                                steady_from, filters=(),
                                                with_bounds=f == 'model') for s in seeds]
        progress(f'  3a upright: LQR on {f}, {balance_duration} s, seeds {list(seeds)} ...')
        out['3a']['upright'][f] = [run_scenario(balance_config(balance_duration, s, estimator=f),
                                                min(STEADY_FROM, 0.5 * balance_duration),
                                                filters=(), with_bounds=f == 'model')
                                   for s in seeds]
    if 'model' in filters:
        out['bias']['default'] = out['3a']['default']['model'][0]['max_bias_error_model']
        t, j, h = PUSH
        r = run_scenario(default_config('model', seeds[0], default_duration,
                                        pushes=[Push(t, j, h)]), filters=())
        out['bias']['push'] = r['max_bias_error_model']
        out['bias']['push_fell'] = r['fell']
    base = load_robot_params()
    for h in heights:
        robot = base.replace(imu_height=h)
        progress(f'  3b IMU at {h} m: LQR and PID on {list(filters)} ...')
        for c in ('lqr', 'pid'):
            for f in filters:
                out['3b'][(h, c, f)] = run_scenario(
                    default_config(f, seeds[0], height_duration, controller=c),
                    out['height_steady_from'], robot, filters=())
    return out


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


def report_bounds(res: dict, fl) -> str:
    """Target 3a's bound (:func:`bounds`, on the model filter's own runs) beside the filters."""
    from bb_bringup.bench.common import fmt, table
    rows = []
    for scen, label in (('default', 'default (LQR from 0.15 rad)'), ('upright', 'upright')):
        for window, wl in (('after release', 'from the release'), ('steady', 'steady')):
            m = {n: float(np.mean([r[window][n][0] for r in res['3a'][scen][f]]))
                 for f in fl for n in ((f,) if f != 'model' else ('model',) + BOUND_NAMES)}
            b = m[BOUND_NAMES[0]]
            rows.append([f'{label}, {wl}', fmt(math.degrees(m['model']), 3)]
                        + [fmt(math.degrees(m[n]), 3) for n in BOUND_NAMES]
                        + [fmt(_ratio(b, m.get('complementary', math.nan)), 2),
                           fmt(_ratio(b, m.get('kalman', math.nan)), 2),
                           'reachable' if _ratio(b, m.get('complementary', math.nan))
                           <= TARGET_RATIO_COMPLEMENTARY and _ratio(b, m.get('kalman', math.nan))
                           <= TARGET_RATIO_KALMAN else 'OUT OF REACH',
                           ', '.join(fmt(math.degrees(r[window][BOUND_NAMES[0]][0]), 3)
                                     for r in res['3a'][scen]['model'])])
    return ('3a bound: RMS error deg on the model filter\'s own runs (same seeds, windows); '
            'ratios of the bound to the other filters\' errors in their runs\n'
            + table(rows, ['scenario, window', 'model filter'] + list(BOUND_NAMES)
                    + ['bound/compl.', 'bound/Kalman', 'target 3a', 'bound per seed']))


def report_targets(res: dict) -> str:
    """Issue 14's targets side by side (deg), each with its verdict."""
    from bb_bringup.bench.common import fmt, table
    lines = []
    fl = [f for f in FILTERS if f in res['3a']['default']]
    rows = []
    verdicts = []
    for scen, label in (('default', 'default (LQR from 0.15 rad)'), ('upright', 'upright')):
        for window, wl in (('after release', 'from the release'), ('steady', 'steady')):
            m = {f: float(np.mean([r[window][f][0] for r in res['3a'][scen][f]])) for f in fl}
            fell = {f: any(r['fell'] for r in res['3a'][scen][f]) for f in fl}
            row = [f'{label}, {wl}'] + [fmt(math.degrees(m[f]), 3) + (' FELL' if fell[f] else '')
                                        for f in fl]
            if 'model' in m:
                rc = _ratio(m['model'], m.get('complementary', math.nan))
                rk = _ratio(m['model'], m.get('kalman', math.nan))
                ok = rc <= TARGET_RATIO_COMPLEMENTARY and rk <= TARGET_RATIO_KALMAN \
                    and not fell['model']
                verdicts.append(ok)
                row += [fmt(rc, 2), fmt(rk, 2), 'met' if ok else 'MISSED']
                row.append(', '.join(fmt(math.degrees(r[window]['model'][0]), 3)
                                     for r in res['3a'][scen]['model']))
            rows.append(row)
    head = ['3a: RMS error deg, in the loop (mean of seeds)'] + fl
    if 'model' in fl:
        head += ['model/compl. (<= 0.6)', 'model/Kalman (<= 0.5)', 'verdict', 'model per seed']
    lines.append(table(rows, head))
    if 'model' in fl and BOUND_NAMES[0] in res['3a']['default']['model'][0]['after release']:
        lines.append(report_bounds(res, fl))
    rel = [r['released_at'] for runs in res['3a']['default'].values() for r in runs]
    lines.append(f'(seeds {res["seeds"]}; steady = from {res["steady_from"]:g} s; released at '
                 f'{min(rel):.3f}-{max(rel):.3f} s; every replay of the loop filter == its '
                 f'/tilt: ' + str(all(r['replay_equals_loop'] for sc in res['3a'].values()
                                      for runs in sc.values() for r in runs)) + ')')
    if res['3b']:
        heights = sorted({h for h, _, _ in res['3b']})
        rows = []
        for h in heights:
            row = [f'{h:g}']
            for c in ('lqr', 'pid'):
                for f in fl:
                    r = res['3b'][(h, c, f)]
                    row.append(f'falls {r["fall_time"]:.2f} s' if r['fell'] else
                               f'{math.degrees(r["steady_rms_tilt"]):.3f} / '
                               f'{math.degrees(r["after release"][f][0]):.2f}')
            rows.append(row)
        lines.append(f'3b: IMU height, from 0.15 rad, seed {res["seeds"][0]}: steady RMS tilt '
                     f'from {res["height_steady_from"]:g} s / RMS estimation error from the '
                     f'release [deg]; target: the model filter stays up, steady < '
                     f'{HEIGHT_TARGET_DEG} deg')
        lines.append(table(rows, ['IMU height m'] + [f'{c} {f}' for c in ('lqr', 'pid')
                                                      for f in fl]))
        if 'model' in fl:
            ok = all(not res['3b'][(h, c, 'model')]['fell'] and
                     math.degrees(res['3b'][(h, c, 'model')]['steady_rms_tilt'])
                     < HEIGHT_TARGET_DEG for h in heights for c in ('lqr', 'pid'))
            verdicts.append(ok)
            lines.append(f'{"MET   " if ok else "MISSED"} 3b')
    if res['bias']:
        b = res['bias']
        ok = max(b['default'], b['push']) < BIAS_TARGET
        verdicts.append(ok)
        lines.append(f'{"MET   " if ok else "MISSED"} target 2: model filter in the loop, largest '
                     f'|bias estimate - simulated bias| {b["default"]:.4f} rad/s (default), '
                     f'{b["push"]:.4f} rad/s ({PUSH[1]} N s push at {PUSH[0]} s, {PUSH[2]} m up'
                     + (', FELL' if b['push_fell'] else '') + f'); target < {BIAS_TARGET}')
    return '\n'.join(lines)


def run(rig_duration: float = RIG_DURATION, balance_duration: float = BALANCE_DURATION,
        seeds=BALANCE_SEEDS, sweep_walks=SWEEP_WALKS, sweep_seeds=SWEEP_SEEDS,
        targets: dict | None = None, progress=print) -> dict:
    """The evidence (replays over the report's filter's loop) and, unless ``targets`` is None, the
    targets of :func:`run_targets` (its keyword arguments)."""
    scenarios = {}
    progress(f'  rig square wave +-{RIG_AMPLITUDE} rad, period {RIG_PERIOD} s, '
             f'{rig_duration} s ...')
    scenarios['rig square'] = run_scenario(rig_config(rig_duration), filters=RIG_FILTERS)
    steady_from = min(STEADY_FROM, 0.5 * balance_duration)
    progress(f'  balancing (LQR on the Kalman filter) released upright, gyro bias walk '
             f'{REPORT_DRIFT_WALK:.3g} rad/s/sqrt(s), {balance_duration} s, seeds {list(seeds)} ...')
    scenarios['balancing'] = [run_scenario(balance_config(balance_duration, s), steady_from)
                              for s in seeds]
    sweep = []
    for walk in sweep_walks:
        progress(f'  drift sweep: walk {walk:.3g} rad/s/sqrt(s), seeds {list(sweep_seeds)} ...')
        runs = [run_scenario(balance_config(balance_duration, s, walk), steady_from)
                for s in sweep_seeds]
        sweep.append({'walk': walk, 'runs': runs})
    out = {'scenarios': scenarios, 'sweep': sweep, 'steady_from': steady_from}
    if targets is not None:
        out['targets'] = run_targets(progress=progress, **targets)
    return out


def report(res: dict) -> str:
    from bb_bringup.bench.common import table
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
    if all('rms_model' in r['bias'] for r in runs):
        lines.append('model filter bias [rad/s], steady window: RMS err '
                     + ', '.join(f'{r["bias"]["rms_model"]:.4f}' for r in runs)
                     + '; at the end ' + ', '.join(f'{r["bias"]["final_error_model"]:+.4f}'
                                                   for r in runs))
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
        rows = []
        for s in res['sweep']:
            m = mean_rms(s['runs'], 'steady')
            rows.append([f'{s["walk"]:.3g}', f'{math.degrees(m["model"]):.3f}',
                         f'{m["model"] / m["complementary"]:.2f}',
                         f'{m["model"] / m["kalman"]:.2f}'])
        lines.append(table(rows, ['walk rad/s/rt(s)', 'model', 'model/compl.', 'model/Kalman']))
    if res.get('targets'):
        lines.append('issue 14 targets (each filter in the loop)')
        lines.append(report_targets(res['targets']))
    return '\n'.join(lines)
