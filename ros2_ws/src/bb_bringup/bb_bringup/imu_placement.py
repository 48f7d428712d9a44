#!/usr/bin/env python3
"""How the IMU's mounting height changes estimation and balancing (batch path, lockstep).

The accelerometer measures specific force, not gravity alone: on a balancing robot the axle's
acceleration and the body's angular acceleration at the mounting height add to it, and the
accelerometer's pitch angle is then wrong by up to tens of degrees while the robot catches
itself. How wrong depends on where the IMU sits. This script runs the default scenario (0.15 rad,
every estimator and controller at its default tuning) with the IMU at several heights above the
axle and prints, for each, whether the robot stayed up, the RMS tilt over the last seconds and
the RMS estimation error.

    scripts/imu_placement.py [--heights 0.05 0.102 0.15] [--duration 6]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from bb_description.robot_params import load_robot_params

from bb_bringup.batch import BatchConfig, run as run_batch

HEIGHTS = (0.05, 0.08, 0.102, 0.12, 0.15)
DURATION = 6.0
INITIAL_TILT = 0.15
COMBOS = (('lqr', 'kalman'), ('pid', 'kalman'), ('lqr', 'complementary'), ('pid', 'complementary'))


def run(heights=HEIGHTS, duration=DURATION, initial_tilt=INITIAL_TILT, seed=0, echo=print):
    """Rows ``(height, controller, estimator, fell, fall_time, rms_tilt_deg, rms_err_deg)``."""
    base = load_robot_params()
    rows = []
    for h in heights:
        robot = base.replace(imu_height=h)
        for controller, estimator in COMBOS:
            cfg = BatchConfig(duration=duration, initial_tilt=initial_tilt, seed=seed,
                              controller=controller, estimator=estimator, stop_when_fallen=True)
            r = run_batch(cfg, robot=robot)
            last = r.t > duration / 2
            rms = (math.degrees(float(np.sqrt(np.mean(r.tilt[last] ** 2))))
                   if not r.fell else math.nan)
            err = math.degrees(float(np.sqrt(np.nanmean((r.estimate - r.tilt) ** 2))))
            row = (h, controller, estimator, r.fell, r.fall_time, rms, err)
            rows.append(row)
            echo(format_row(row))
    return rows


def format_row(row) -> str:
    h, controller, estimator, fell, fall_time, rms, err = row
    outcome = f'fell at {fall_time:.2f} s' if fell else 'stayed up'
    return (f'| {h:.3f} | {controller} | {estimator} | {outcome} | '
            f'{"-" if fell else f"{rms:.2f}"} | {err:.2f} |')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--heights', type=float, nargs='+', default=list(HEIGHTS),
                        help=f'IMU heights above the axle, m (default {HEIGHTS})')
    parser.add_argument('--duration', type=float, default=DURATION,
                        help=f'sim seconds per run (default {DURATION})')
    parser.add_argument('--initial-tilt', type=float, default=INITIAL_TILT,
                        help=f'rad (default {INITIAL_TILT})')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    print('| IMU height [m] | controller | estimator | outcome | RMS tilt, 2nd half [deg] '
          '| RMS estimation error [deg] |')
    print('|---|---|---|---|---|---|')
    run(args.heights, args.duration, args.initial_tilt, args.seed)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
