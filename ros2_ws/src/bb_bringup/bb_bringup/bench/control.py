"""Control quality on the batch path: settle time, recoverable tilt, push, steady state.

Every figure is measured for each controller (LQR, PID, with the Kalman filter in the loop)
on two drive trains: ``ideal`` motors, and the ``report`` drive train with a dead zone of
``REPORT_DEAD_ZONE`` (the report's sketch adds a PWM offset of 10/255 in each direction to get past
it) and a gear backlash of ``REPORT_BACKLASH`` (the report mentions "significant backlash" without a
figure: this one is an assumption, about 3 degrees).

Definitions (sim time; the body is held at the initial tilt until 0.3 s, then released):

- *recovered*: never beyond the controller's ``fall_angle`` and ``|theta| < RECOVER_BAND`` over
  the last second of a ``RECOVER_DURATION`` run;
- *settle time* from 0.15 rad: from the release until ``|theta|`` stays below ``SETTLE_BAND``;
- *largest recoverable initial tilt*: bisection (to ``TILT_TOL``) on the initial tilt of
  *recovered*, with the controller's default parameters (its ``rearm_angle`` = 0.175 rad keeps
  the motors off beyond that until the body comes back within it) and with
  ``rearm_angle`` raised to ``fall_angle - 0.01`` (the control law's own reach); beside it the
  bound of :mod:`bb_bringup.bench.capture` (full voltage, nonlinear model);
- *largest push survived*: balanced from 0 rad, an impulse at ``PUSH_TIME`` at ``PUSH_HEIGHT``
  above the axle; bisection (to ``PUSH_TOL``) on the impulse of *recovered* (run to
  ``PUSH_TIME + 3 s``);
- *steady*: from ``STEADY_TILT`` (exactly upright, a dead zone would keep the motors off
  and nothing would ever move the robot), RMS true tilt and RMS duty over ``STEADY_FROM`` ..
  ``STEADY_DURATION``.
"""

from __future__ import annotations

import math

import numpy as np

from bb_description.drive_train import REPORT_BACKLASH, REPORT_DEAD_ZONE   # the one source

DRIVES = {'ideal': dict(dead_zone=0.0, backlash=0.0),
          'report': dict(dead_zone=REPORT_DEAD_ZONE, backlash=REPORT_BACKLASH)}
CONTROLLERS = ('lqr', 'pid')
#: Estimators in the loop: the default (the report-tuned Kalman filter) and a complementary filter
#: with a slower accelerometer correction, with which the robot balances (docs/benchmarks.md).
ESTIMATORS = {'kalman': ('kalman', {}),
              'compl. 0.5 s': ('complementary', {'time_constant': 0.5}),
              'model': ('model', {})}
# issue 14, 3d: the default controller (LQR) on each estimator with the report's drive train, from
# 0.15 rad, 30 s: stays up with RMS tilt under 1.5 deg; beside it the controller-side measures
DRIVE_TILT = 0.15
DRIVE_DURATION = 30.0
DRIVE_TARGET_DEG = 1.5
#: estimator label -> (kind, whether it is told the drive train): the model filter takes the
#: robot's drive train (motor_dead_zone, gear_backlash) as the sim has it; 'model, rigid drive' is
#: the same filter with the ideal drive's figures (what modelling the drive buys)
DRIVE_ESTIMATORS = {'kalman': ('kalman', False), 'complementary': ('complementary', False),
                    'model': ('model', True), 'model, rigid drive': ('model', False)}
CONTROLLER_MEASURES = {
    'defaults': {},
    # the state's speed from the encoders instead of the observer: the observer predicts the
    # speed from the voltage it commands, which a dead zone and backlash do not deliver
    'speed_source encoder': {'speed_source': 'encoder'},
}
SETTLE_TILT = 0.15
SETTLE_BAND = 0.0175      # rad (1 degree)
SETTLE_DURATION = 6.0
RECOVER_BAND = 0.05       # rad
RECOVER_DURATION = 4.0
TILT_TOL = 0.005
PUSH_TIME = 1.5
PUSH_HEIGHT = 0.15        # m, the sim node's default push_height
PUSH_TOL = 0.005
PUSH_MAX = 2.0            # N s
STEADY_FROM = 2.0
STEADY_TILT = 0.05        # rad: from exactly upright nothing would ever move the robot
STEADY_DURATION = 10.0


def estimator_params(kind: str, params: dict, drive: str) -> dict:
    """The estimator's parameters on ``drive``: the model filter is told the robot's drive
    train (its ``motor_dead_zone`` and ``gear_backlash``, the sim's figures)."""
    p = dict(params)
    if kind == 'model':
        p.update(motor_dead_zone=DRIVES[drive]['dead_zone'],
                 gear_backlash=DRIVES[drive]['backlash'])
    return p


def _run(controller: str, drive: str, estimator: str = 'kalman', seed: int = 0, **kw):
    from bb_bringup import batch
    kind, params = ESTIMATORS[estimator]
    cfg = batch.BatchConfig(controller=controller, seed=seed, imu_seed=seed, estimator=kind,
                            estimator_params=estimator_params(kind, params, drive),
                            **DRIVES[drive], **kw)
    return batch.run(cfg)


def recovered(res) -> bool:
    if res.fell:
        return False
    last = res.t >= res.t[-1] - 1.0
    return bool(np.max(np.abs(res.tilt[last])) < RECOVER_BAND)


def settle_time(res, release: float | None = None) -> float:
    """Time after the release (the run's own) until |tilt| stays below SETTLE_BAND (NaN if
    never / fell)."""
    if release is None:
        release = res.released_at if res.released_at is not None else 0.3
    if res.fell:
        return math.nan
    outside = np.nonzero(np.abs(res.tilt) >= SETTLE_BAND)[0]
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(res.t) - 1:
        return math.nan
    return float(res.t[last + 1] - release)


def bisect(ok, lo: float, hi: float, tol: float) -> float:
    """Largest x in [lo, hi] with ok(x), assuming ok is monotone (ok(lo) checked)."""
    if not ok(lo):
        return math.nan
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def drive_train(estimators=tuple(DRIVE_ESTIMATORS), measures=tuple(CONTROLLER_MEASURES),
                duration: float = DRIVE_DURATION, seed: int = 0, progress=print) -> dict:
    """3d: ``{(estimator, measure): {'fell', 'fall_time', 'rms_tilt', 'rms_tilt_10',
    'rms_duty', 'rms_error'}}``: LQR from ``DRIVE_TILT`` on the report's drive train; RMS of the
    true tilt from the release (``rms_tilt``) and from 10 s (``rms_tilt_10``) [rad], of the
    estimate's error from the release (``rms_error``) [rad]."""
    from bb_bringup import batch
    out = {}
    for est in estimators:
        for m in measures:
            progress(f"  3d: LQR on {est}, the report's drive train, {m}, {duration} s ...")
            kind, told = DRIVE_ESTIMATORS[est]
            res = batch.run(batch.BatchConfig(
                controller='lqr', estimator=kind, seed=seed, imu_seed=seed,
                initial_tilt=DRIVE_TILT, duration=duration, **DRIVES['report'],
                estimator_params=estimator_params(kind, {}, 'report' if told else 'ideal'),
                controller_params=dict(CONTROLLER_MEASURES[m])))
            rel = res.released_at if res.released_at is not None else 0.0
            a = res.t >= rel
            b = res.t >= min(10.0, 0.5 * duration)
            e = a & ~np.isnan(res.estimate)
            out[(est, m)] = dict(fell=res.fell, fall_time=res.fall_time,
                                 rms_tilt=float(np.sqrt(np.mean(res.tilt[a] ** 2))),
                                 rms_tilt_10=float(np.sqrt(np.mean(res.tilt[b] ** 2))),
                                 rms_duty=float(np.sqrt(np.mean(res.duty[a] ** 2))),
                                 rms_error=float(np.sqrt(np.mean(
                                     (res.estimate[e] - res.tilt[e]) ** 2))))
    return out


def report_drive_train(res: dict) -> str:
    from bb_bringup.bench.common import table
    rows = []
    for (est, m), r in res.items():
        ok = not r['fell'] and math.degrees(r['rms_tilt']) < DRIVE_TARGET_DEG
        rows.append([est, m, f'falls {r["fall_time"]:.2f} s' if r['fell'] else 'stays up',
                     f'{math.degrees(r["rms_tilt"]):.3f}', f'{math.degrees(r["rms_tilt_10"]):.3f}',
                     f'{r["rms_duty"]:.3f}', f'{math.degrees(r["rms_error"]):.3f}',
                     'met' if ok else 'MISSED'])
    return ('3d: LQR from 0.15 rad, 30 s, the report\'s drive train (dead zone 10/255, backlash '
            '0.05 rad); RMS true tilt from the release; target: stays up, < 1.5 deg\n'
            + table(rows, ['estimator', 'controller', 'outcome', 'RMS tilt deg',
                           'RMS tilt from 10 s deg', 'RMS duty', 'RMS est. error deg',
                           'verdict']))


def run(controllers=CONTROLLERS, drives=tuple(DRIVES), estimators=tuple(ESTIMATORS),
        seed: int = 0, quick: bool = False, drive_train_duration: float | None = DRIVE_DURATION,
        progress=print) -> dict:
    """All control figures; ``quick`` shortens every run (smoke test), figures then rough."""
    from bb_description.robot_params import load_robot_params
    from bb_bringup.bench.capture import largest_recoverable_tilt
    scale = 0.25 if quick else 1.0
    tol = 0.05 if quick else 1.0
    rec_dur = max(2.5, RECOVER_DURATION * scale)    # the release is at about 0.55 s
    robot = load_robot_params()
    bound = largest_recoverable_tilt(robot, tol=1e-3 if quick else 1e-4)
    out = {'bound_bang_bang': bound, 'results': {}}
    runs = [0]

    for est in estimators:
        for drive in drives:
            for c in controllers:
                progress(f'  {c} / {drive} drive / {est} ...')
                out['results'][(c, drive, est)] = _one(c, drive, est, seed, scale, tol, rec_dur,
                                                       bound, quick, runs)
    out['runs'] = runs[0]
    if drive_train_duration:
        out['drive_train'] = drive_train(duration=drive_train_duration, seed=seed,
                                         progress=progress)
    return out


def _one(c, drive, est, seed, scale, tol, rec_dur, bound, quick, runs) -> dict:
    """Every figure of one (controller, drive train, estimator)."""
    from bb_control.controller import DEFAULT_FALL_ANGLE
    from bb_bringup.batch import Push

    def go(**kw):
        runs[0] += 1
        return _run(c, drive, est, seed, **kw)

    r = {}
    res = go(initial_tilt=SETTLE_TILT, duration=SETTLE_DURATION * scale)
    r['settle_time'] = settle_time(res)
    r['settle_fell'] = res.fell
    for label, params in (('default', {}),
                          ('rearm_wide', {'rearm_angle': DEFAULT_FALL_ANGLE - 0.01})):
        def ok(th, params=params):
            return recovered(go(initial_tilt=th, duration=rec_dur,
                                controller_params=dict(params), stop_when_fallen=True))
        r[f'max_tilt_{label}'] = bisect(ok, 0.0, min(bound * 1.2, 0.7),
                                        TILT_TOL / tol if quick else TILT_TOL)

    def survives(j):
        return recovered(go(duration=PUSH_TIME + max(1.5, 3.0 * scale),
                            pushes=[Push(PUSH_TIME, j, PUSH_HEIGHT)], stop_when_fallen=True))
    r['max_push'] = bisect(survives, 0.0, PUSH_MAX, PUSH_TOL * (10 if quick else 1))
    res = go(initial_tilt=STEADY_TILT, duration=max(STEADY_FROM + 1.0, STEADY_DURATION * scale))
    m = res.t >= min(STEADY_FROM, res.t[-1] - 1.0)
    r['steady_fell'] = res.fell
    r['steady_rms_tilt'] = float(np.sqrt(np.mean(res.tilt[m] ** 2)))
    r['steady_rms_duty'] = float(np.sqrt(np.mean(res.duty[m] ** 2)))
    return r


def report(res: dict) -> str:
    from bb_bringup.bench.common import fmt, table
    b = res['bound_bang_bang']
    lqr_best = max((r['max_tilt_rearm_wide'] for (c, _, _), r in res['results'].items()
                    if c == 'lqr' and not math.isnan(r['max_tilt_rearm_wide'])), default=math.nan)
    rows = []
    for (c, drive, est), r in res['results'].items():
        rows.append([c, drive, est,
                     fmt(r['settle_time'], 2) + (' (fell)' if r['settle_fell'] else ''),
                     fmt(r['max_tilt_default'], 3), fmt(r['max_tilt_rearm_wide'], 3),
                     fmt(100 * r['max_tilt_rearm_wide'] / b, 0) + ' %',
                     fmt(r['max_push'], 3),
                     fmt(math.degrees(r['steady_rms_tilt']), 3)
                     + (' (fell)' if r['steady_fell'] else ''),
                     fmt(r['steady_rms_duty'], 3)])
    s = table(rows, ['controller', 'drive', 'estimator', 'settle s (0.15 rad)',
                     'max tilt rad (default)',
                     'max tilt rad (rearm wide)', 'of bound', 'max push N s',
                     'steady RMS tilt deg', 'steady RMS duty'])
    s += (f'\nbound: full {12:.0f} V bang-bang on the nonlinear model recovers up to '
          f'{b:.4f} rad ({math.degrees(b):.2f} deg); target: LQR >= 90 % of it '
          f'({0.9 * b:.4f} rad). {res["runs"]} batch runs.')
    ok = not math.isnan(lqr_best) and lqr_best >= 0.9 * b
    s += (f'\n{"MET   " if ok else "MISSED"} LQR recovers from {fmt(lqr_best, 4)} rad at best '
          f'(rearm wide) = {fmt(100 * lqr_best / b, 0)} % of the bound, target 90 %')
    m = res['results'].get(('lqr', 'ideal', 'model'))
    c = res['results'].get(('lqr', 'ideal', 'compl. 0.5 s'))
    if m is not None:
        ok = m['max_tilt_rearm_wide'] >= 0.9 * b and (
            c is None or m['max_push'] >= c['max_push'])
        s += (f'\n{"MET   " if ok else "MISSED"} 3c: LQR on the model filter recovers from '
              f'{fmt(m["max_tilt_rearm_wide"], 4)} rad = '
              f'{fmt(100 * m["max_tilt_rearm_wide"] / b, 0)} % of the bound (target 90 %), '
              f'survives {fmt(m["max_push"], 3)} N s'
              + (f' (complementary 0.5 s: {fmt(c["max_push"], 3)} N s)' if c else ''))
    if res.get('drive_train'):
        s += '\n' + report_drive_train(res['drive_train'])
    return s
