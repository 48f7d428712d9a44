"""Latency margin: how many sample periods late the answers can act before the robot falls,
with the controller's latency compensation off and on (batch path, ``bb_bringup.delayed``).

Each controller with each estimator from 0.15 rad, the answers ``periods`` sensor periods late
(5 ms each at 200 Hz), seeds 0-1: stayed up, and the RMS tilt from 3 s on. The baseline in the
same run is the compensation off: the controller as it was designed, for a loop without delay.
"""

from __future__ import annotations

import math

import numpy as np

PERIODS = (0, 1, 2, 3, 4, 6, 8)
SEEDS = (0, 1)
DURATION = 8.0
CONTROLLERS = ('lqr', 'pid')
ESTIMATORS = ('kalman', 'complementary', 'model')


def steady_from(duration: float) -> float:
    """Start of the steady window [s]: 3 s, or half a shorter run."""
    return min(3.0, duration / 2)


def _one(controller, estimator, periods, compensate, seed, duration) -> dict:
    from bb_bringup.batch import BatchConfig
    from bb_bringup.delayed import run_delayed
    r = run_delayed(BatchConfig(duration=duration, initial_tilt=0.15, seed=seed, imu_seed=seed,
                                estimator=estimator, controller=controller), periods, compensate)
    steady = r.t > steady_from(duration)
    rms = math.degrees(float(np.sqrt(np.mean(r.tilt[steady] ** 2)))) if steady.any() else None
    return {'fell': bool(r.fell), 'rms_deg': None if r.fell else rms}


def run(quick: bool = False, progress=print) -> dict:
    periods = (0, 3) if quick else PERIODS
    seeds = SEEDS[:1] if quick else SEEDS
    duration = 2.0 if quick else DURATION
    pairs = [('lqr', 'kalman')] if quick else [(c, e) for c in CONTROLLERS for e in ESTIMATORS]
    rows = []
    for controller, estimator in pairs:
        for compensate in (False, True):
            cells = {}
            for d in periods:
                cells[d] = [_one(controller, estimator, d, compensate, s, duration) for s in seeds]
            rows.append({'controller': controller, 'estimator': estimator,
                         'compensation': compensate, 'cells': cells})
            progress(f'margin: {controller} + {estimator}, compensation '
                     f'{"on" if compensate else "off"}: ' + ', '.join(
                         f'{d}: {sum(not c["fell"] for c in v)}/{len(v)} up'
                         for d, v in cells.items()))
    return {'periods': list(periods), 'seeds': list(seeds), 'duration': duration, 'rows': rows}


def _cell(results) -> str:
    up = [c for c in results if not c['fell']]
    if not up:
        return 'fell'
    rms = max(c['rms_deg'] for c in up)
    text = f'{rms:.2f}'
    return text if len(up) == len(results) else f'{len(up)}/{len(results)} up, {text}'


def report(r: dict) -> str:
    head = ' | '.join(f'{d} ({d * 5} ms)' for d in r['periods'])
    lines = [f'Answers acting N periods late (200 Hz), from 0.15 rad, {r["duration"]:g} s, seeds '
             f'{r["seeds"]}: worst RMS tilt [deg] from {steady_from(r["duration"]):g} s on, or fell',
             '',
             f'| controller + estimator | compensation | {head} |',
             '|---|---|' + '---|' * len(r['periods'])]
    for row in r['rows']:
        cells = ' | '.join(_cell(row['cells'][d]) for d in r['periods'])
        lines.append(f'| {row["controller"]} + {row["estimator"]} | '
                     f'{"on" if row["compensation"] else "off (baseline)"} | {cells} |')
    return '\n'.join(lines)
