"""Sweep speed-up: the same sweep of batch runs on 1 and then 2 local worker processes, one run.

The points: ``POINTS_QUICK`` / ``POINTS`` LQR runs of ``DURATION`` sim seconds from a grid of
initial tilts (bb_bringup.sweep). Each variant's wall time includes starting its process pool
(each worker imports scipy, python-control and PyBullet once, ~1-3 s); the speed-up is
``wall(1) / wall(2)``, the ideal is 2 on a 2-core machine that is otherwise idle.
"""

from __future__ import annotations

import time

POINTS = 16
POINTS_QUICK = 4
DURATION = 3.0
WORKERS = (1, 2)


def run(quick: bool = False, progress=print) -> dict:
    from bb_bringup import sweep
    n = POINTS_QUICK if quick else POINTS
    duration = 1.0 if quick else DURATION
    tilts = [round(-0.15 + 0.3 * i / max(1, n - 1), 4) for i in range(n)]
    points = sweep.grid(initial_tilt=tilts, duration=[duration])
    out = {'points': n, 'duration': duration, 'variants': []}
    outcomes = []
    for w in WORKERS:
        progress(f'sweep: {n} runs of {duration:g} s on {w} local worker(s) ...')
        t0 = time.perf_counter()
        rows = sweep.run_sweep(points, workers=w, progress=lambda *_: None)
        wall = time.perf_counter() - t0
        outcomes.append([(r['fell'], r['rms_tilt_deg']) for r in rows])
        sim = sum(r['fall_time'] if r['fell'] else r['duration'] for r in rows)
        out['variants'].append(dict(workers=w, wall_s=wall, sim_s=sim,
                                    run_wall_s=sum(r['wall_s'] for r in rows),
                                    realtime_factor=sim / wall))
    out['same_rows'] = all(o == outcomes[0] for o in outcomes)
    v = {x['workers']: x for x in out['variants']}
    out['speedup'] = v[1]['wall_s'] / v[2]['wall_s']
    return out


def report(res: dict) -> str:
    from bb_bringup.bench.common import table
    rows = [[str(v['workers']), f"{v['wall_s']:.1f}", f"{v['run_wall_s']:.1f}",
             f"{v['sim_s']:.1f}", f"{v['realtime_factor']:.1f}"] for v in res['variants']]
    s = table(rows, ['workers', 'wall s', 'sum of runs s', 'sim s', 'sim s / wall s'])
    return (s + f"\n{res['points']} runs of {res['duration']:g} s: speed-up 1 -> 2 workers "
            f"{res['speedup']:.2f} (ideal 2); same rows on both: {res['same_rows']}")
