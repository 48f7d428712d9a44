#!/usr/bin/env python3
"""Regenerate the report's figures from simulated runs, beside the numbers it reports.

    scripts/report_figures.py                    # all figures into docs/figures/, table on stdout
    scripts/report_figures.py --quick -o /tmp/f  # reduced budget (what the smoke test runs)

Every figure comes from the project's own cores with fixed seeds (nothing is read from the
report at run time; its reported numbers are the ``REPORT_*`` constants below):

- Figure 3, gyro drift at rest: the PyBullet plant held still, its ideal IMU signals through the
  MPU-6050 model, the gyro rate integrated as the report's eq. 5 (no bias removed), and with the
  bias of the 50 start-up samples removed;
- Figure 5, accelerometer angle noise at rest: ``atan2(-ax, az)`` of the same held run; its
  variance over 900 samples (eq. 29) against the report's R = 0.0527 deg^2, and over many seeds;
- Figures 8 and 9, the two P0 cases of the Kalman filter on a sensor held tilted;
- Figures 10-13, high/low R and high/low Q_angle on a square wave of the sim's rig mode
  (``bb_bringup.batch`` with ``rig``), the raw IMU samples replayed through each tuning; a second
  rig run has the gyro at the +-250 deg/s the report's register write actually selected;
- Figure 16, Kalman vs complementary filter on the same rig samples;
- Figures 28 and 29, the LQR states and voltage from 0.15 rad: on the linear models
  (``bb_description.linear_model``) with the report's gain and with the project's, and in the PyBullet
  simulation on the batch path (the graph's cores in lockstep);
- Figure 30, PID (and LQR) with a motor dead zone and gear backlash, in the PyBullet simulation.

The script prints one table (figure, quantity, report, simulation) that
``docs/report_figures.md`` quotes. Matplotlib runs with the Agg backend.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time

import numpy as np

DEFAULT_OUTPUT_DIR = os.path.join('docs', 'figures')   # relative to the working directory
DEFAULT_SEED = 0
DPI = 100
SENSOR_RATE = 200.0           # Hz: the report's loop (5 ms)
DEG = math.pi / 180.0

# --- what the report says (its numbers, typed in here; nothing is read at run time) ----
REPORT_R_DEG2 = 0.0527          # section 3.4.6: variance of the resting accelerometer angle
REPORT_R_SAMPLES = 900          # ... from 900 samples
REPORT_P0_CASE1 = 10.0          # deg^2 (Figure 8): zero state on a tilted sensor
REPORT_P0_CASE2 = 0.05          # deg^2 (Figure 9): good initial state
REPORT_CASE1_CONVERGENCE = 0.2  # s: "takes about 0.2 seconds to converge"
REPORT_CASE1_P_SETTLE = 2.0     # s: "the elements in P take about 2 seconds to stabilise"
REPORT_K = (1.0000, 0.1129, -37.7177, -1.4959)   # eq. 59, V per (m, m/s, rad, rad/s)
REPORT_INITIAL_TILT = 0.15      # rad, the Simulink case of Figures 28-29
REPORT_PID_AMPLITUDE_DEG = 4.0  # Figure 30: oscillation of about +-4 deg (USB cable attached)

# --- choices of this script (stated in docs/report_figures.md) ---------------------------------
P0_TILT = 10.0 * DEG          # rad: the tilted sensor of the P0 cases (the report gives none)
RIG_AMPLITUDE = 30.0 * DEG    # rad: rig square wave, +-30 deg ...
RIG_PERIOD = 2.0              # s: ... every 2 s (edges take 0.1 s, up to 305 deg/s)
REPORT_GYRO_RANGE_DPS = 250     # what GYRO_CONFIG = 0x02 selects (docs/sensors.md)
TUNING_FACTOR = 100.0         # "high" = 100 x the sketch's value, "low" = 1/100
# Dead zone: the report's motor-characterisation sketch (Appendix 3) adds an offset of 10 PWM
# counts of 255 to every command to get the wheel turning: 10/255 = 0.039 duty (0.47 V).
DEAD_ZONE = 10.0 / 255.0
# Backlash of a worn spur gearbox at the wheel: 3 deg (total play), and a badly worn 6 deg.
BACKLASH = 3.0 * DEG
BACKLASH_WORN = 6.0 * DEG
SETTLE_TIME = 0.5             # s: a held robot settles onto its wheels (ideal az) by then
SETTLE_BAND = 1.0 * DEG       # rad: "back to upright" = |theta| stays within 1 deg
PID_INITIAL_TILT = 0.05       # rad: the robot released nearly upright, as when balancing by hand


@dataclasses.dataclass(frozen=True)
class Budget:
    """Durations [s] and repetition counts of one run of the script."""

    drift_duration: float = 60.0     # Figure 3
    drift_seeds: int = 16            # spread of the 30 s drift
    noise_seeds: int = 20            # spread of the 900-sample variance
    p0_duration: float = 3.0         # Figures 8-9
    rig_periods: int = 4             # Figures 10-16
    lqr_duration: float = 3.0        # Figures 28-29 (after the release)
    pid_duration: float = 12.0       # Figure 30


FULL = Budget()
QUICK = Budget(drift_duration=31.0, drift_seeds=4, noise_seeds=4, p0_duration=2.5,
               rig_periods=2, lqr_duration=2.0, pid_duration=4.0)

FIGURES = ('3', '5', '8-9', '10-13', '16', '28-29', '30')


@dataclasses.dataclass
class Row:
    """One line of the comparison table."""

    figure: str
    quantity: str
    seed: str
    sim: str


# ---------------------------------------------------------------------------------------------
# helpers


def _robot():
    from bb_description.robot_params import load_robot_params
    return load_robot_params()


def _held_imu(plant, tilt: float, duration: float, seed: int, imu_kwargs=None):
    """The plant held still at ``tilt``; its ideal IMU signals through a seeded MPU-6050.

    Returns ``(t, gyro_y, accel, spread, ideal)``: sample times [s] (the first reading at one
    period, as the IMU node's first sample only starts its clock), gyro rate about +y [rad/s],
    the (N, 3) specific force [m/s^2], the largest change of the ideal signals after the first
    ``SETTLE_TIME`` (the held robot settles onto its wheels first), and the last ideal
    signals ``(f_x, f_y, f_z, w_x, w_y, w_z)``.
    """
    from bb_imu.mpu6050 import Mpu6050, Mpu6050Config
    imu = Mpu6050(Mpu6050Config(seed=seed, **(imu_kwargs or {})))
    plant.reset(tilt)
    plant.hold(True)
    n = int(round(duration * plant.sensor_rate))
    dt = 1.0 / plant.sensor_rate
    t = np.empty(n)
    gyro = np.empty(n)
    accel = np.empty((n, 3))
    settled = int(round(SETTLE_TIME * plant.sensor_rate))
    first = None
    spread = 0.0
    for k in range(n):
        plant.step_sensor_period(0.0, 0.0)
        s = plant.sample()
        ideal = np.concatenate([s.imu_specific_force, s.imu_angular_velocity])
        if k >= settled:
            if first is None:
                first = ideal
            spread = max(spread, float(np.max(np.abs(ideal - first))))
        smp = imu.sample(s.imu_specific_force, s.imu_angular_velocity, dt)
        t[k] = s.t
        gyro[k] = smp.angular_velocity[1]
        accel[k] = smp.linear_acceleration
    plant.hold(False)
    return t, gyro, accel, spread, ideal


def _mpu_at_rest(ideal, n: int, seed: int):
    """n MPU-6050 readings of constant ideal signals ``ideal`` = (f[3], w[3]): (gyro_y, accel)."""
    from bb_imu.mpu6050 import Mpu6050, Mpu6050Config
    imu = Mpu6050(Mpu6050Config(seed=seed))
    f, w = ideal[:3], ideal[3:]
    dt = 1.0 / SENSOR_RATE
    gyro = np.empty(n)
    accel = np.empty((n, 3))
    for k in range(n):
        smp = imu.sample(f, w, dt)
        gyro[k] = smp.angular_velocity[1]
        accel[k] = smp.linear_acceleration
    return gyro, accel


def _pitch(accel) -> np.ndarray:
    return np.arctan2(-accel[:, 0], accel[:, 2])


def _settle_time(t, err, band: float) -> float:
    """First time after which ``|err|`` stays within ``band`` (NaNs ignored); inf if never."""
    bad = np.flatnonzero(~(np.abs(err) <= band) & ~np.isnan(err))
    if len(bad) == 0:
        return float(t[0])
    if bad[-1] == len(t) - 1:
        return math.inf
    return float(t[bad[-1] + 1])


def _fmt_time(value: float, digits: int = 3) -> str:
    return 'never' if not math.isfinite(value) else f'{value:.{digits}f} s'


def _save(fig, output_dir: str, name: str, files: list, rect=None) -> None:
    path = os.path.join(output_dir, name)
    fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=DPI)
    import matplotlib.pyplot as plt
    plt.close(fig)
    files.append(path)


# ---------------------------------------------------------------------------------------------
# Figures 3 and 5: the MPU-6050 model at rest


def figures_rest(plt, plant, budget: Budget, seed: int, output_dir: str, files, values) -> list:
    rows = []
    t, gyro, accel, spread, ideal = _held_imu(plant, 0.0, budget.drift_duration, seed)
    dt = 1.0 / SENSOR_RATE
    angle = np.cumsum(gyro) * dt                       # eq. 5 from 0, nothing removed
    n0 = 50                                            # the sketch's zero_calculation()
    bias0 = float(np.mean(gyro[:n0]))
    angle_corr = np.cumsum(gyro - bias0) * dt
    i30 = int(round(30.0 * SENSOR_RATE)) - 1
    drift30 = math.degrees(angle[i30])
    drift30_corr = math.degrees(angle_corr[i30])
    # the same 30 s over more seeds (the held plant's ideal signals are constant once settled:
    # reuse them)
    many = []
    many_corr = []
    for s in range(seed + 1, seed + budget.drift_seeds):
        g, _ = _mpu_at_rest(ideal, i30 + 1, s)
        many.append(math.degrees(np.sum(g) * dt))
        many_corr.append(math.degrees(np.sum(g - np.mean(g[:n0])) * dt))
    many = np.array([drift30] + many)
    many_corr = np.array([drift30_corr] + many_corr)
    values.update(drift30_deg=drift30, drift30_mean_deg=float(np.mean(many)),
                  drift30_std_deg=float(np.std(many, ddof=1)) if len(many) > 1 else 0.0,
                  drift30_corr_rms_deg=float(np.sqrt(np.mean(many_corr ** 2))),
                  rest_signal_spread=spread)
    tend = t[-1]
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    ax.plot(t, np.degrees(angle), label='gyro integrated (eq. 5), seed %d' % seed)
    ax.plot(t, np.degrees(angle_corr), label='same, start-up bias (50 samples) removed')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('angle [deg]')
    ax.set_title('Fig. 3 (sim): integrated gyro of the MPU-6050 model at rest')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', fontsize=8)
    _save(fig, output_dir, 'report_fig03_gyro_drift.png', files)
    rows.append(Row('3', f'gyro angle at rest after 30 s (eq. 5, seed {seed})',
                    'climbs steadily (no number given)', f'{drift30:.2f} deg'))
    rows.append(Row('3', f'same, {len(many)} seeds: mean +- std',
                    '-', f'{np.mean(many):.2f} +- {values["drift30_std_deg"]:.2f} deg'))
    rows.append(Row('3', f'after {tend:.0f} s (seed {seed})', '-',
                    f'{math.degrees(angle[-1]):.2f} deg'))
    rows.append(Row('3', 'after 30 s with the start-up bias removed, RMS over seeds',
                    '-', f'{values["drift30_corr_rms_deg"]:.2f} deg'))

    # Figure 5: the accelerometer angle of the same held run
    pitch = np.degrees(_pitch(accel[:REPORT_R_SAMPLES]))
    var = float(np.var(pitch, ddof=1))                    # eq. 29-30
    variances = [var]
    for s in range(seed + 1, seed + budget.noise_seeds):
        _, a = _mpu_at_rest(ideal, REPORT_R_SAMPLES, s)
        variances.append(float(np.var(np.degrees(_pitch(a)), ddof=1)))
    variances = np.array(variances)
    values.update(accel_var_deg2=var, accel_var_mean_deg2=float(np.mean(variances)),
                  accel_var_min_deg2=float(np.min(variances)),
                  accel_var_max_deg2=float(np.max(variances)))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8.0, 3.4),
                                   gridspec_kw=dict(width_ratios=(2.2, 1)))
    tt = t[:REPORT_R_SAMPLES]
    ax1.plot(tt, pitch, lw=0.7)
    ax1.set_xlabel('time [s]')
    ax1.set_ylabel('atan2(-ax, az) [deg]')
    ax1.set_title('Fig. 5 (sim): accelerometer angle at rest, 900 samples')
    ax1.grid(True, alpha=0.3)
    ax2.hist(pitch - np.mean(pitch), bins=30, density=True, alpha=0.6, label='simulated')
    xs = np.linspace(-1.0, 1.0, 200)
    sd = math.sqrt(REPORT_R_DEG2)
    ax2.plot(xs, np.exp(-0.5 * (xs / sd) ** 2) / (sd * math.sqrt(2 * math.pi)), 'k-',
             label='N(0, 0.0527 deg$^2$)')
    ax2.set_xlabel('deviation [deg]')
    ax2.set_title(f'variance {var:.4f} deg$^2$', fontsize=9)
    ax2.legend(fontsize=7)
    _save(fig, output_dir, 'report_fig05_accel_noise.png', files)
    rows.append(Row('5', f'variance of the resting accelerometer angle, 900 samples (seed {seed})',
                    f'{REPORT_R_DEG2} deg^2', f'{var:.4f} deg^2'))
    rows.append(Row('5', f'same, {len(variances)} seeds: mean (min to max)', '-',
                    f'{np.mean(variances):.4f} ({np.min(variances):.4f} to '
                    f'{np.max(variances):.4f}) deg^2'))
    return rows


# ---------------------------------------------------------------------------------------------
# Figures 8 and 9: the two P0 cases


def _p0_case(case: str, p0: float, gyro, accel, theta_acc, dt: float):
    """Kalman filter of one P0 case over the held samples: (angle, P00, P11, P01) per sample.

    Case '1' starts from the zero state (``p0`` in rad^2) on the tilted sensor, case '2' from
    the filter's own start-up; NaN where the filter gives no estimate yet.
    """
    from bb_kalman.tilt_kalman import TiltKalman
    kf = TiltKalman(p0=p0)
    n = len(gyro)
    est = np.full(n, np.nan)
    p00 = np.full(n, np.nan)
    p11 = np.full(n, np.nan)
    p01 = np.full(n, np.nan)
    if case == '1':
        kf.initialise(0.0, 0.0)                     # zero state on a tilted sensor
    for k in range(n):
        if case == '1':
            kf.step(gyro[k], theta_acc[k], dt)
            ok = True
        else:                                       # start-up: 50 still samples
            ok = kf.update(gyro[k], accel[k, 0], accel[k, 2], dt)
        if ok:
            est[k] = kf.angle
            p00[k] = kf.p00
            p11[k] = kf.p11
            p01[k] = kf.p01
    return est, p00, p11, p01


def _plot_p0_case(plt, case: str, t, theta_acc, result, output_dir: str, name: str,
                  files) -> None:
    """Figure 8 (case '1') or 9 (case '2'): the estimate and the covariances over time."""
    from bb_kalman.tilt_kalman import DEG2
    true_deg = math.degrees(P0_TILT)
    est, p00, p11, p01 = result
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True)
    tp, ep, p00p, p11p, p01p = t, est, p00, p11, p01
    if case == '1':       # the initial state, before the first sample
        tp = np.concatenate([[0.0], t])
        ep = np.concatenate([[0.0], est])
        p00p = np.concatenate([[REPORT_P0_CASE1 * DEG2], p00])
        p11p = np.concatenate([[REPORT_P0_CASE1 * DEG2], p11])
        p01p = np.concatenate([[np.nan], p01])
    ax1.plot(t, np.degrees(theta_acc), '.', ms=2, color='0.6', label='accelerometer angle')
    ax1.plot(tp, np.degrees(ep), 'C0-', label='Kalman filter')
    ax1.axhline(true_deg, color='k', lw=0.8, ls='--', label='true tilt')
    ax1.set_ylabel('angle [deg]')
    p0 = REPORT_P0_CASE1 if case == '1' else REPORT_P0_CASE2
    how = 'state [0, 0]' if case == '1' else 'state from 50 still samples'
    ax1.set_title(f'Fig. {8 if case == "1" else 9} (sim): case {case}, '
                  f'P0 = {p0:g} I deg$^2$, {how}')
    ax1.legend(fontsize=8, loc='lower right')
    ax1.grid(True, alpha=0.3)
    ax2.semilogy(tp, p00p / DEG2, label='P00 [deg$^2$]')
    ax2.semilogy(tp, p11p / DEG2, label='P11 [(deg/s)$^2$]')
    ax2.semilogy(tp, np.abs(p01p) / DEG2, label='|P01| [deg$^2$/s]')
    ax2.set_xlabel('time [s]')
    ax2.legend(fontsize=8)
    ax2.grid(True, alpha=0.3, which='both')
    ax1.set_xlim(0, t[-1])
    _save(fig, output_dir, name, files)


def figures_p0(plt, plant, budget: Budget, seed: int, output_dir: str, files, values) -> list:
    from bb_kalman.tilt_kalman import DEG2
    rows = []
    t, gyro, accel, _, _ = _held_imu(plant, P0_TILT, budget.p0_duration, seed)
    theta_acc = _pitch(accel)
    dt = 1.0 / SENSOR_RATE
    true_deg = math.degrees(P0_TILT)
    results = {case: _p0_case(case, p0 * DEG2, gyro, accel, theta_acc, dt)
               for case, p0 in (('1', REPORT_P0_CASE1), ('2', REPORT_P0_CASE2))}
    est1, p00_1, p11_1, _ = results['1']
    err1 = np.degrees(est1) - true_deg
    conv1 = _settle_time(t, err1, 0.05 * true_deg)        # from the initial state at t = 0
    first_err = float(err1[0])
    p_final = (p00_1[-1], p11_1[-1])
    settle_p = max(_settle_time(t, (p00_1 - p_final[0]) / p_final[0], 0.05),
                   _settle_time(t, (p11_1 - p_final[1]) / p_final[1], 0.05))
    est2, p00_2, p11_2, _ = results['2']
    valid2 = ~np.isnan(est2)
    err2 = np.degrees(est2[valid2]) - true_deg
    first2 = float(t[valid2][0])
    values.update(case1_convergence_s=conv1, case1_p_settle_s=settle_p,
                  case2_max_err_deg=float(np.max(np.abs(err2))),
                  case2_first_err_deg=float(err2[0]))
    for case, name in (('1', 'report_fig08_p0_case1.png'), ('2', 'report_fig09_p0_case2.png')):
        _plot_p0_case(plt, case, t, theta_acc, results[case], output_dir, name, files)
    rows.append(Row('8', f'case 1 (P0 = 10 I, state 0, sensor at {true_deg:.0f} deg): time to '
                    'reach and stay within 5 % of the tilt', f'about {REPORT_CASE1_CONVERGENCE} s',
                    _fmt_time(conv1)))
    rows.append(Row('8', 'case 1: error after the first sample', '-', f'{first_err:+.2f} deg'))
    rows.append(Row('8', 'case 1: P00 and P11 within 5 % of their final values',
                    f'about {REPORT_CASE1_P_SETTLE} s', _fmt_time(settle_p, 2)))
    rows.append(Row('9', 'case 2 (P0 = 0.05 I, state from the start-up): first estimate error '
                    f'(at {first2:.3f} s)', 'starts on the accelerometer angle',
                    f'{err2[0]:+.3f} deg'))
    rows.append(Row('9', 'case 2: largest error afterwards', '-',
                    f'{np.max(np.abs(err2)):.3f} deg'))
    rows.append(Row('9', 'case 2: P00 range over the run', 'changes not visible at 2 decimals',
                    f'{np.nanmin(p00_2) / DEG2:.4f} to {np.nanmax(p00_2) / DEG2:.4f} deg^2'))
    return rows


# ---------------------------------------------------------------------------------------------
# Figures 10-13 and 16: the rig


def _rig_run(budget: Budget, seed: int, imu=None):
    from bb_bringup.batch import BatchConfig, run
    release = 0.3
    cfg = BatchConfig(duration=release + budget.rig_periods * RIG_PERIOD,
                      rig=('square', RIG_AMPLITUDE, RIG_PERIOD), rig_hold=True,
                      release_time=release, seed=seed, imu_seed=seed, imu=dict(imu or {}))
    return run(cfg), release


def _replay(res, make_filter, gyro_range_dps: float = 1000.0):
    """The rig's raw IMU samples through a fresh filter behind its EstimatorRunner."""
    from bb_kalman.estimator import EstimatorRunner
    f = make_filter()
    runner = EstimatorRunner(f, gyro_range_dps=gyro_range_dps)
    out = np.full(len(res.t), np.nan)
    for k in range(len(res.t)):
        if np.isnan(res.raw_gyro[k, 0]):
            continue
        if runner.process(int(res.stamp_ns[k]), tuple(res.raw_gyro[k]), tuple(res.raw_accel[k])):
            out[k] = f.angle
    return out, runner


def _rig_metrics(res, release, est):
    """Errors of an estimate on the rig square wave (all angles in deg, times in s).

    ``rms``: RMS error against the truth after the rig started; ``late``: RMS error over the
    second half of each plateau (where a filter should have settled); ``jitter``: the
    sample-to-sample noise there, std(diff(error)) / sqrt(2); ``lag``: mean delay of the
    estimate's 90 % crossing of each edge behind the truth's; ``level``: mean |estimate| over
    the late plateaus / amplitude.
    """
    t = res.t
    truth = res.tilt
    T = RIG_PERIOD
    m = t >= release
    err = np.degrees(est - truth)
    rms = float(np.sqrt(np.nanmean(err[m] ** 2)))
    phase = ((t - release) % T) / T
    # the square is flat from 5 % to 45 % and from 55 % to 95 % of the period
    late = m & (((phase > 0.25) & (phase < 0.45)) | ((phase > 0.75) & (phase < 0.95)))
    late_rms = float(np.sqrt(np.nanmean(err[late] ** 2)))
    d = np.diff(err)
    both = late[1:] & late[:-1]
    jitter = float(np.nanstd(d[both]) / math.sqrt(2.0))
    level = float(np.nanmean(np.abs(est[late]))) / RIG_AMPLITUDE
    lags = []
    j = 1
    while True:
        e = release + j * T / 2                   # the middle of edge j
        i0 = np.searchsorted(t, e - 0.05 * T)     # the edge starts
        i1 = np.searchsorted(t, e + 0.45 * T)     # the next edge starts
        if i1 >= len(t):
            break
        start, target = truth[i0], truth[i1 - 1]

        def crossing(x):
            hit = np.flatnonzero((x[i0:i1] - start) / (target - start) >= 0.9)
            return t[i0 + hit[0]] if len(hit) else math.inf

        lags.append(crossing(est) - crossing(truth))
        j += 1
    lag = float(np.mean(lags)) if lags else math.nan
    return dict(rms=rms, late=late_rms, jitter=jitter, lag=lag, level=level)


METRIC_NAMES = 'RMS error / late-plateau RMS error / jitter / 90 % lag / plateau level'


def _fmt_rig(m) -> str:
    lag = 'never' if not math.isfinite(m['lag']) else f'{1000 * m["lag"]:.0f} ms'
    return (f'{m["rms"]:.2f} / {m["late"]:.2f} / {m["jitter"]:.3f} deg / {lag} / '
            f'{m["level"]:.3f}')


def _plot_rig_tuning(plt, number: str, name: str, labels: dict, t, shown, runs: dict, data,
                     output_dir: str, png: str, files) -> None:
    """Figures 10-13: one tuning against the sketch's, on both gyro ranges (``runs``: the rig
    results by range, '1000' then '250'; ``data``: estimates by (range, tuning))."""
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.6), sharex=True, sharey=True)
    for ax, (gyro_case, r) in zip(axes, runs.items()):
        ax.plot(t[shown], np.degrees(r.accel_angle[shown]), '.', ms=1.5, color='0.65',
                label='accelerometer angle')
        ax.plot(t[shown], np.degrees(r.tilt[shown]), 'k-', lw=0.8, label='true tilt')
        ax.plot(t[shown], np.degrees(data[(gyro_case, 'sketch')][shown]), 'C0-', lw=1.0,
                label=labels['sketch'])
        ax.plot(t[shown], np.degrees(data[(gyro_case, name)][shown]), 'C3-', lw=1.2,
                label=labels[name])
        ax.set_ylabel('angle [deg]')
        ax.set_ylim(-45, 45)
        ax.grid(True, alpha=0.3)
        what = ('gyro +-1000 deg/s (project default)' if gyro_case == '1000' else
                'gyro +-250 deg/s (the report\'s register value), clipped readings used')
        ax.set_title(what, fontsize=9)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc='lower center', ncol=4, fontsize=7)
    axes[1].set_xlabel('time since the rig started [s]')
    fig.suptitle(f'Fig. {number} (sim): effect of {name} on a rig square wave', fontsize=11)
    _save(fig, output_dir, png, files, rect=(0, 0.05, 1, 1))


def _figure_16(plt, res, release: float, t, shown, kf, m_kf, output_dir: str, files,
               values) -> list:
    """Figure 16: the complementary filter against the Kalman filter ``kf`` (sketch tuning,
    metrics ``m_kf``) on the same rig samples ``res``; its table rows."""
    from bb_kalman.complementary import ComplementaryTilt
    rows = []
    cf, _ = _replay(res, ComplementaryTilt)
    m_cf = _rig_metrics(res, release, cf)
    diff = np.degrees(kf - cf)[res.t >= release]
    rms_diff = float(np.sqrt(np.nanmean(diff ** 2)))
    values.update(cf_rms=m_cf['rms'], kf_rms=m_kf['rms'], kf_cf_rms_diff=rms_diff)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True,
                                   gridspec_kw=dict(height_ratios=(2, 1)))
    ax1.plot(t[shown], np.degrees(res.accel_angle[shown]), '.', ms=1.5, color='0.65',
             label='accelerometer angle')
    ax1.plot(t[shown], np.degrees(res.tilt[shown]), 'k-', lw=0.8, label='true tilt')
    ax1.plot(t[shown], np.degrees(kf[shown]), 'C0-', lw=1.0, label='Kalman (sketch tuning)')
    ax1.plot(t[shown], np.degrees(cf[shown]), 'C2--', lw=1.0,
             label='complementary (tau = 0.0844 s)')
    ax1.set_ylabel('angle [deg]')
    ax1.legend(fontsize=7, loc='upper right', ncol=2)
    ax1.grid(True, alpha=0.3)
    ax1.set_title('Fig. 16 (sim): Kalman vs complementary filter on the rig (no DMP)')
    ax2.plot(t[shown], np.degrees(kf - res.tilt)[shown], 'C0-', lw=0.8, label='Kalman - truth')
    ax2.plot(t[shown], np.degrees(cf - res.tilt)[shown], 'C2-', lw=0.8,
             label='complementary - truth')
    ax2.set_ylabel('error [deg]')
    ax2.set_xlabel('time since the rig started [s]')
    ax2.set_ylim(-3, 3)
    ax2.legend(fontsize=7)
    ax2.grid(True, alpha=0.3)
    _save(fig, output_dir, 'report_fig16_kalman_vs_complementary.png', files)
    rows.append(Row('16', 'Kalman (sketch tuning): ' + METRIC_NAMES, 'KF and CF very similar',
                    _fmt_rig(m_kf)))
    rows.append(Row('16', 'complementary (tau = 0.0844 s): ' + METRIC_NAMES, '-',
                    _fmt_rig(m_cf)))
    rows.append(Row('16', 'RMS difference Kalman - complementary', '-', f'{rms_diff:.2f} deg'))
    return rows


def figures_rig(plt, budget: Budget, seed: int, output_dir: str, files, values) -> list:
    from bb_kalman.tilt_kalman import (
        DEFAULT_Q_ANGLE, DEFAULT_R, REPORT_Q_ANGLE_DEG, REPORT_R_DEG, TiltKalman)
    rows = []
    res, release = _rig_run(budget, seed)
    res250, _ = _rig_run(budget, seed, imu=dict(gyro_range_dps=REPORT_GYRO_RANGE_DPS))
    f = TUNING_FACTOR
    tunings = {
        'sketch': {},
        'high R': dict(r=DEFAULT_R * f),
        'low R': dict(r=DEFAULT_R / f),
        'high Q_angle': dict(q_angle=DEFAULT_Q_ANGLE * f),
        'low Q_angle': dict(q_angle=DEFAULT_Q_ANGLE / f),
    }
    labels = {
        'sketch': f'sketch tuning (R {REPORT_R_DEG}, Q_angle {REPORT_Q_ANGLE_DEG})',
        'high R': f'R = {REPORT_R_DEG * f:g} deg$^2$', 'low R': f'R = {REPORT_R_DEG / f:g} deg$^2$',
        'high Q_angle': f'Q_angle = {REPORT_Q_ANGLE_DEG * f:g} deg$^2$/s',
        'low Q_angle': f'Q_angle = {REPORT_Q_ANGLE_DEG / f:g} deg$^2$/s',
    }
    data = {}
    metrics = {}
    for gyro_case, r in (('1000', res), ('250', res250)):
        for name, kw in tunings.items():
            est, runner = _replay(r, lambda kw=kw: TiltKalman(**kw))
            data[(gyro_case, name)] = est
            metrics[(gyro_case, name)] = _rig_metrics(r, release, est)
        values[f'rig_dropped_{gyro_case}'] = (runner.counters['dropped_saturated'],
                                              runner.counters['received'])
    acc_m = _rig_metrics(res, release, res.accel_angle)
    values['rig'] = {f'{g}/{n}': m for (g, n), m in metrics.items()}
    t = res.t - release
    shown = t >= -0.05
    figs = (('10', 'high R', 'report_fig10_high_r.png'), ('11', 'low R', 'report_fig11_low_r.png'),
            ('12', 'high Q_angle', 'report_fig12_high_q_angle.png'),
            ('13', 'low Q_angle', 'report_fig13_low_q_angle.png'))
    for number, name, png in figs:
        _plot_rig_tuning(plt, number, name, labels, t, shown, {'1000': res, '250': res250},
                         data, output_dir, png, files)
    for number, name in (('10-13', 'sketch'), ('10', 'high R'), ('11', 'low R'),
                         ('12', 'high Q_angle'), ('13', 'low Q_angle')):
        report_says = {
            'sketch': 'converges fast, noise filtered (Fig. 15)',
            'high R': 'slow, smooth curves, smaller amplitude than the motion',
            'low R': 'close to the accelerometer, noisier',
            'high Q_angle': 'like low R (opposite of R)',
            'low Q_angle': 'like high R',
        }[name]
        m1 = metrics[('1000', name)]
        m2 = metrics[('250', name)]
        rows.append(Row(number, f'{labels[name].replace("$^2$", "^2")}: ' + METRIC_NAMES,
                        report_says, f'+-1000: {_fmt_rig(m1)}; +-250: {_fmt_rig(m2)}'))
    rows.append(Row('10-13', 'accelerometer angle alone: ' + METRIC_NAMES, '-', _fmt_rig(acc_m)))
    d, n = values['rig_dropped_1000']
    rows.append(Row('10-13', 'rig samples dropped as saturated (accelerometer at +-2 g in the '
                    'edges)', '-', f'{d} of {n}'))

    rows += _figure_16(plt, res, release, t, shown, data[('1000', 'sketch')],
                       metrics[('1000', 'sketch')], output_dir, files, values)
    return rows


# ---------------------------------------------------------------------------------------------
# Figures 28-29: LQR from 0.15 rad


def _linear_response(A, B, K, x0, duration: float, step: float = 1e-3):
    """States and voltage of ``x_dot = (A - B K) x`` from ``x0`` (no saturation, as Simulink)."""
    import scipy.linalg
    K = np.asarray(K, dtype=float).reshape(1, 4)
    phi = scipy.linalg.expm((A - B @ K) * step)
    n = int(round(duration / step)) + 1
    xs = np.empty((n, 4))
    xs[0] = x0
    for k in range(1, n):
        xs[k] = phi @ xs[k - 1]
        if not np.all(np.abs(xs[k]) < 1e6):
            xs[k:] = np.nan
            break
    u = -(xs @ K.T).reshape(-1)
    return np.arange(n) * step, xs, u


def _batch_balance(cfg, lqr_gain=None):
    """One closed-loop batch run; ``lqr_gain`` replaces the controller's LQR gain (V per SI)."""
    from bb_bringup.batch import BatchGraph
    with BatchGraph(cfg) as graph:
        if lqr_gain is not None:
            graph.controller.set_lqr_gain(lqr_gain)
        return graph.run(), graph.controller.K.copy()


def _loop_metrics(t, theta, u, x, t0: float = 0.0) -> dict:
    """Settling (|theta| within SETTLE_BAND for good), peaks of |V| and |x|, fall time."""
    m = t >= t0
    settle = _settle_time(t[m] - t0, theta[m], SETTLE_BAND)
    fell = np.flatnonzero(np.abs(theta[m]) > 0.785)
    return dict(settle=settle, peak_v=float(np.nanmax(np.abs(u[m]))),
                peak_x=float(np.nanmax(np.abs(x[m]))), final_x=float(x[m][-1]),
                fall=float(t[m][fell[0]] - t0) if len(fell) else None)


def _lqr_closed_loop(cfg, robot, report_k, release: float) -> dict:
    """The PyBullet (batch) runs of Figures 28-29: {label: (t, states, voltage, result, K)},
    ``t`` from the release, states [x, x_dot, theta, theta_dot]."""
    sim = {}
    (sketch_label, _), (high_r_label, high_r) = _estimators()
    for name, gain, est in (('project LQR, ' + sketch_label, None, {}),
                            ('project LQR, ' + high_r_label, None, high_r),
                            ('report K, ' + high_r_label, report_k, high_r)):
        res, k_used = _batch_balance(dataclasses.replace(cfg, estimator_params=dict(est)), gain)
        t = res.t - release
        xd = np.gradient(res.x, res.t)
        xs = np.column_stack([res.x, xd, res.tilt, res.tilt_rate])
        sim[name] = (t, xs, res.duty * robot.supply_voltage, res, k_used)
    return sim


def _chatter_by_encoder(cfg, robot, high_r: dict, release: float) -> dict:
    """{encoder: (voltage chatter [V], fell)} of the high-R run with two other encoders."""
    chatter = {}
    for enc_name, enc in (('100000 counts/rev, 10-sample speed window (the default window)',
                           dict(counts_per_rev=100000, reverse_edge_offset=0.0)),
                          ('2248 counts/rev (full quadrature), 1-sample speed window',
                           dict(counts_per_rev=2248, reverse_edge_offset=0.0,
                                speed_window=1))):
        res, _ = _batch_balance(dataclasses.replace(cfg, estimator_params=dict(high_r),
                                                    encoder=enc))
        u = res.duty[res.t >= release] * robot.supply_voltage
        chatter[enc_name] = (float(np.std(np.diff(u)) / math.sqrt(2.0)), res.fell)
    return chatter


def _plot_lqr(plt, lin: dict, sim: dict, styles: dict, output_dir: str, files) -> None:
    """Figures 28 (states) and 29 (voltage): the linear responses ``lin`` beside the PyBullet
    runs ``sim`` (see :func:`_lqr_closed_loop`)."""
    # Figure 28: states
    names = ('x [m]', 'x_dot [m/s]', 'theta [rad]', 'theta_dot [rad/s]')
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8.0), sharex=True)
    for i, ax in enumerate(axes):
        for name, (t, xs, u) in lin.items():
            c, ls = styles[name]
            ax.plot(t, xs[:, i], color=c, ls=ls, lw=1.2, label='linear: ' + name)
        for name, (t, xs, u, res, _) in sim.items():
            c, ls = styles[name]
            ok = t >= 0
            ax.plot(t[ok], xs[ok, i], color=c, ls=ls, lw=0.8, label='PyBullet: ' + name)
        ax.set_ylabel(names[i])
        ax.grid(True, alpha=0.3)
    axes[2].set_ylim(-0.3, 0.8)
    axes[3].set_ylim(-6, 6)
    axes[0].set_ylim(-0.3, 0.3)
    axes[1].set_ylim(-1.5, 1.5)
    axes[0].legend(fontsize=6.5, loc='upper right')
    axes[-1].set_xlabel('time since release [s]')
    fig.suptitle('Fig. 28 (sim): states from theta = 0.15 rad', fontsize=11)
    _save(fig, output_dir, 'report_fig28_lqr_states.png', files)
    # Figure 29: voltage
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for name, (t, xs, u) in lin.items():
        c, ls = styles[name]
        ax.plot(t, u, color=c, ls=ls, lw=1.2, label='linear: ' + name)
    for name, (t, xs, u, res, _) in sim.items():
        c, ls = styles[name]
        ok = t >= 0
        ax.plot(t[ok], u[ok], color=c, ls=ls, lw=1.0, label='PyBullet: ' + name)
    ax.axhline(12, color='k', lw=0.6, ls='--')
    ax.axhline(-12, color='k', lw=0.6, ls='--')
    ax.set_ylim(-20, 20)
    ax.set_xlabel('time since release [s]')
    ax.set_ylabel('motor voltage [V]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6.5, loc='upper right')
    ax.set_title('Fig. 29 (sim): input voltage (PyBullet: duty x 12 V, clamped)')
    _save(fig, output_dir, 'report_fig29_lqr_voltage.png', files)


def _lqr_rows(lin: dict, sim: dict, chatter: dict, k_matlab, k_derived, cl_report_on_derived,
              dur: float, high_r_label: str, values: dict) -> list:
    """The table rows of Figures 28-29 (and their figures into ``values``)."""
    rows = []
    rows.append(Row('28', 'LQR gain (Q = I, R = 1) of the report\'s MATLAB script, as written',
                    '[1.0000 0.1129 -37.7177 -1.4959]',
                    '[' + ' '.join(f'{k:.4f}' for k in k_matlab) + ']'))
    rows.append(Row('28', 'LQR gain of the derived model (continuous)', '-',
                    '[' + ' '.join(f'{k:.4f}' for k in k_derived) + ']'))
    rows.append(Row('28', 'closed-loop poles of the report K on the derived model', '-',
                    ', '.join(f'{p.real:.2f}' + (f'{p.imag:+.2f}j' if abs(p.imag) > 1e-9 else '')
                              for p in sorted(cl_report_on_derived, key=lambda p: p.real))))
    for name, (t, xs, u) in lin.items():
        m = _loop_metrics(t, xs[:, 2], u, xs[:, 0])
        values['linear: ' + name] = m
        report_says = ('back to upright within a fraction of a second, abs(V) < 12 V'
                     if name.startswith('report K, report') else '-')
        rows.append(Row('28-29', f'linear, {name}: theta within 1 deg / peak abs(V) / x at '
                        f'{dur:g} s', report_says,
                        f'{_fmt_time(m["settle"])} / {m["peak_v"]:.1f} V / {m["final_x"]:+.3f} m'
                        if m['fall'] is None else
                        f'diverges (abs(theta) > 0.785 rad at {m["fall"]:.2f} s)'))
    for name, (t, xs, u, res, _) in sim.items():
        m = _loop_metrics(t, xs[:, 2], u, xs[:, 0])
        after = u[t >= 0]
        m['chatter_v'] = float(np.std(np.diff(after)) / math.sqrt(2.0))
        m['swing_deg'] = float(np.degrees(np.max(np.abs(xs[t >= 1.0, 2])))) if t[-1] > 1 \
            else math.nan
        values['pybullet: ' + name] = m
        rows.append(Row('28-29', f'PyBullet (batch), {name}: theta within 1 deg / peak abs(V) / '
                        f'x at {dur:g} s / voltage chatter / largest abs(theta) after 1 s', '-',
                        f'{_fmt_time(m["settle"])} / {m["peak_v"]:.1f} V / {m["final_x"]:+.3f} m'
                        f' / {m["chatter_v"]:.2f} V / {m["swing_deg"]:.1f} deg'
                        if m['fall'] is None and not res.fell else
                        f'falls ({_fmt_time(m["fall"] if m["fall"] is not None else math.nan, 2)}'
                        ' after release)'))
    for enc_name, (ch, fell) in chatter.items():
        rows.append(Row('28-29', f'PyBullet (batch), project LQR, {high_r_label}, encoder '
                        f'{enc_name}: voltage chatter', '-',
                        'falls' if fell else f'{ch:.2f} V'))
    return rows


def figures_lqr(plt, budget: Budget, seed: int, output_dir: str, files, values) -> list:
    from bb_control import lqr as lqr_mod
    from bb_description import linear_model as model_mod
    from bb_bringup.batch import BatchConfig
    robot = _robot()
    x0 = np.array([0.0, 0.0, REPORT_INITIAL_TILT, 0.0])
    derived = model_mod.linearized_model(robot)
    matlab = model_mod.report_matlab_model(robot)
    k_matlab = lqr_mod.design_continuous(matlab).K.reshape(4)
    k_derived = lqr_mod.design_continuous(derived).K.reshape(4)
    report_k = np.array(REPORT_K)
    dur = budget.lqr_duration
    lin = {
        'report K, report MATLAB model': _linear_response(matlab.A, matlab.B, report_k, x0, dur),
        'project K, derived model': _linear_response(derived.A, derived.B, k_derived, x0, dur),
        'report K, derived model': _linear_response(derived.A, derived.B, report_k, x0, dur),
    }
    cl_report_on_derived = np.linalg.eigvals(derived.A - derived.B @ report_k.reshape(1, 4))
    release = 0.3
    cfg = BatchConfig(duration=release + dur, initial_tilt=REPORT_INITIAL_TILT,
                      release_time=release, seed=seed, imu_seed=seed, controller='lqr',
                      stop_when_fallen=True)
    (sketch_label, _), (high_r_label, high_r) = _estimators()
    sim = _lqr_closed_loop(cfg, robot, report_k, release)
    # where the PyBullet voltage chatter comes from: the same run with other encoders
    chatter = _chatter_by_encoder(cfg, robot, high_r, release)
    values['chatter_by_encoder'] = chatter
    values['k_matlab_lqr'] = k_matlab.tolist()
    values['k_derived_lqr'] = k_derived.tolist()
    values['k_discrete'] = sim['project LQR, ' + sketch_label][4].tolist()
    styles = {'report K, report MATLAB model': ('C1', '-'), 'project K, derived model': ('C0', '-'),
              'report K, derived model': ('C3', ':'),
              'project LQR, ' + sketch_label: ('C2', '--'),
              'project LQR, ' + high_r_label: ('C2', '-'),
              'report K, ' + high_r_label: ('C4', '--')}
    _plot_lqr(plt, lin, sim, styles, output_dir, files)
    return _lqr_rows(lin, sim, chatter, k_matlab, k_derived, cl_report_on_derived, dur,
                     high_r_label, values)


# ---------------------------------------------------------------------------------------------
# Figure 30: PID with dead zone and backlash


def _estimators():
    """(label, estimator_params) of the two Kalman tunings of the closed-loop figures."""
    from bb_kalman.tilt_kalman import DEFAULT_R, REPORT_R_DEG
    return (('Kalman, sketch tuning (R = %g deg^2)' % REPORT_R_DEG, {}),
            ('Kalman, R = %g deg^2' % (REPORT_R_DEG * TUNING_FACTOR),
             dict(r=DEFAULT_R * TUNING_FACTOR)))


def figures_pid(plt, budget: Budget, seed: int, output_dir: str, files, values) -> list:
    from bb_bringup.batch import BatchConfig, run
    rows = []
    release = 0.3
    bl1, bl2 = math.degrees(BACKLASH), math.degrees(BACKLASH_WORN)
    cases = (
        ('PID, ideal motors', 'pid', 0.0, 0.0),
        (f'PID, dead zone {DEAD_ZONE:.3f}', 'pid', DEAD_ZONE, 0.0),
        (f'PID, backlash {bl1:.0f} deg', 'pid', 0.0, BACKLASH),
        (f'PID, dead zone + backlash {bl1:.0f} deg', 'pid', DEAD_ZONE, BACKLASH),
        (f'PID, dead zone + backlash {bl2:.0f} deg', 'pid', DEAD_ZONE, BACKLASH_WORN),
        (f'LQR, dead zone + backlash {bl1:.0f} deg', 'lqr', DEAD_ZONE, BACKLASH),
    )
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0))
    tail = max(2.0, budget.pid_duration / 2)
    why = None           # the run whose estimate the third panel shows
    for ax, (est_label, est_params) in zip(axes, _estimators()):
        for name, ctrl, dz, bl in cases:
            cfg = BatchConfig(duration=release + budget.pid_duration,
                              initial_tilt=PID_INITIAL_TILT, release_time=release, seed=seed,
                              imu_seed=seed, controller=ctrl, dead_zone=dz, backlash=bl,
                              estimator_params=dict(est_params), stop_when_fallen=True)
            res = run(cfg)
            t = res.t - release
            th = np.degrees(res.tilt)
            late = t >= t[-1] - tail
            est_err = np.degrees(res.estimate - res.tilt)[t >= 0]
            est_rms = float(np.sqrt(np.nanmean(est_err ** 2)))
            if res.fell:
                # while still nearly upright: from 0.2 s after the release to |theta| = 20 deg
                upright = (t >= 0.2) & (np.abs(th) < 20.0)
                bias_deg = float(np.nanmean(np.degrees(res.estimate - res.tilt)[upright])) \
                    if upright.any() else math.nan
                outcome = (f'falls {res.fall_time - release:.2f} s after release '
                           f'(estimate RMS error {est_rms:.1f} deg; estimate - truth from 0.2 s '
                           f'until abs(theta) = 20 deg: mean {bias_deg:+.1f} deg)')
                amp = math.nan
            else:
                amp = 0.5 * float(np.max(th[late]) - np.min(th[late]))
                rms = float(np.sqrt(np.mean(th[late] ** 2)))
                outcome = (f'stays up; last {tail:g} s: +-{amp:.2f} deg (RMS {rms:.2f} deg), '
                           f'estimate RMS error {est_rms:.2f} deg')
            values[f'pid: {est_label}: {name}'] = dict(
                fell=res.fell, amplitude_deg=amp, estimate_rms_deg=est_rms,
                fall_time=None if not res.fell else res.fall_time - release)
            ax.plot(t[t >= 0], th[t >= 0], lw=0.9, label=name)
            if why is None and ctrl == 'pid' and dz > 0 and bl == BACKLASH:
                why = (name, est_label, t, res)
            report_says = ('+-4 deg with the USB cable, falls without it'
                         if (dz > 0 and bl > 0 and ctrl == 'pid') else '-')
            rows.append(Row('30', f'{name}; {est_label}', report_says, outcome))
        ax.set_title(est_label.replace('^2', '$^2$'), fontsize=9)
        ax.axhline(4, color='k', lw=0.5, ls='--')
        ax.axhline(-4, color='k', lw=0.5, ls='--')
        ax.set_ylim(-20, 20)
        ax.set_ylabel('true tilt [deg]')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc='lower left', ncol=2)
    for ax in axes[:2]:
        ax.set_xlim(-0.2, budget.pid_duration + 0.2)
    axes[1].set_xlabel('time since release [s]')
    name, est_label, t, res = why
    ok = t >= 0
    ax = axes[2]
    ax.plot(t[ok], np.degrees(res.tilt[ok]), 'k-', lw=1.0, label='true tilt')
    ax.plot(t[ok], np.degrees(res.estimate[ok]), 'C0-', lw=1.0, label='estimate (/tilt)')
    ax.plot(t[ok], np.degrees(res.accel_angle[ok]), '.', ms=1.5, color='0.6',
            label='accelerometer angle')
    ax.set_ylim(-20, 20)
    ax.set_ylabel('angle [deg]')
    ax.set_title(f'why it falls: {name}; {est_label}'.replace('^2', '$^2$'), fontsize=9)
    ax.legend(fontsize=7, loc='lower left')
    ax.grid(True, alpha=0.3)
    axes[2].set_xlabel('time since release [s]')
    fig.suptitle('Fig. 30 (sim): dead zone and gear backlash, released at '
                 f'{math.degrees(PID_INITIAL_TILT):.1f} deg (dashed: +-4 deg)', fontsize=11)
    _save(fig, output_dir, 'report_fig30_pid_backlash.png', files)
    return rows


# ---------------------------------------------------------------------------------------------


def format_table(rows) -> str:
    """The rows as a markdown table."""
    lines = ['| fig. | quantity | report | simulation |', '|---|---|---|---|']
    for r in rows:
        cells = (str(c).replace('|', '\\|') for c in (r.figure, r.quantity, r.seed, r.sim))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def run(output_dir: str = DEFAULT_OUTPUT_DIR, seed: int = DEFAULT_SEED, quick: bool = False,
        figures=FIGURES, verbose: bool = True) -> dict:
    """Regenerate the figures into ``output_dir``; return ``rows``, ``files`` and ``values``.

    Parameters
    ----------
    output_dir : str
        Directory of the PNGs (created).
    seed : int
        Seed of the sim and the IMU model (further seeds, for spreads, are seed + 1, ...).
    quick : bool
        Reduced budget (:data:`QUICK`): shorter runs and fewer seeds.
    figures : sequence of str
        Subset of :data:`FIGURES`.
    verbose : bool
        Print progress and the table.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from bb_sim.plant import Plant

    unknown = [f for f in figures if f not in FIGURES]
    if unknown:
        raise ValueError(f'unknown figures {unknown}; choose from {FIGURES}')
    os.makedirs(output_dir, exist_ok=True)
    budget = QUICK if quick else FULL
    rows: list[Row] = []
    files: list[str] = []
    values: dict = {}
    timings = {}
    plant = None
    try:
        for fig_id in FIGURES:
            if fig_id not in figures:
                continue
            start = time.monotonic()
            if verbose:
                print(f'figure {fig_id} ...', file=sys.stderr, flush=True)
            if fig_id in ('3', '5', '8-9') and plant is None:
                plant = Plant(_robot(), physics_rate=1000.0, sensor_rate=SENSOR_RATE, seed=seed)
            if fig_id == '3':
                rows += figures_rest(plt, plant, budget, seed, output_dir, files, values)
            elif fig_id == '5':
                if '3' not in figures:
                    rows += [r for r in figures_rest(plt, plant, budget, seed, output_dir,
                                                     files, values) if r.figure == '5']
            elif fig_id == '8-9':
                rows += figures_p0(plt, plant, budget, seed, output_dir, files, values)
            elif fig_id == '10-13':
                rows += figures_rig(plt, budget, seed, output_dir, files, values)
            elif fig_id == '16':
                if '10-13' not in figures:
                    rows += [r for r in figures_rig(plt, budget, seed, output_dir, files, values)
                             if r.figure == '16']
            elif fig_id == '28-29':
                rows += figures_lqr(plt, budget, seed, output_dir, files, values)
            elif fig_id == '30':
                rows += figures_pid(plt, budget, seed, output_dir, files, values)
            timings[fig_id] = time.monotonic() - start
    finally:
        if plant is not None:
            plant.close()
    table = format_table(rows)
    if verbose:
        print(table)
        print('\nwall time per figure: ' + ', '.join(f'{k}: {v:.1f} s' for k, v in
                                                   timings.items()))
    return dict(rows=rows, files=files, values=values, table=table, timings=timings)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('-o', '--output-dir', default=DEFAULT_OUTPUT_DIR,
                        help=f'directory of the PNGs (default: {DEFAULT_OUTPUT_DIR}, from the '
                             'working directory)')
    parser.add_argument('--seed', type=int, default=DEFAULT_SEED,
                        help=f'seed of the sim and IMU (default: {DEFAULT_SEED})')
    parser.add_argument('--quick', action='store_true', help='reduced budget (smoke test)')
    parser.add_argument('--figures', nargs='+', choices=FIGURES, default=list(FIGURES),
                        help='subset of the figures (default: all)')
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error('--seed must be >= 0')
    run(args.output_dir, seed=args.seed, quick=args.quick, figures=args.figures)
    return 0


if __name__ == '__main__':
    sys.exit(main())
