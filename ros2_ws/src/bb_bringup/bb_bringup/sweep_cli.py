#!/usr/bin/env python3
"""A grid or a Monte-Carlo of batch runs, on a local process pool or a Dask cluster.

    scripts/sweep.py --grid initial_tilt=0,0.1,0.2,0.3 push=0,0.3,0.6 --out out/sweep.csv
    scripts/sweep.py --random initial_tilt=-0.3:0.3 seed=0:1000 controller=lqr,pid \\
                     --samples 200 --workers 2 --plot out/sweep.png
    scripts/sweep.py --grid dead_zone=0,0.02,0.04 --address tcp://127.0.0.1:8786

Axes (defaults in bb_bringup.sweep.AXES): seed, initial_tilt [rad], push [N s], push_time [s],
push_height [m], imu_height [m], dead_zone [duty], backlash [rad], controller, estimator, lqr_r,
lqr_q_scale, pid_kp, pid_kd, duration [s]. ``--grid a=v1,v2`` takes every combination;
``--random a=lo:hi`` draws uniformly (``a=v1,v2``: among the values), ``--samples`` points from
``--seed``. One CSV row per run (the axes, then fell, fall_time, released_at, max_tilt_last_s,
rms_tilt_deg, rms_duty, max_abs_x, wall_s) and a plot. See docs/sweeps.md.
"""

from __future__ import annotations

import argparse
import os
import time

from bb_bringup import sweep

OUT = 'out/sweep.csv'
PLOT = 'out/sweep.png'
SAMPLES = 20


def _values(text: str, name: str):
    items = [v for v in text.split(',') if v != '']
    if name in sweep.TEXT_AXES:
        return items
    return [int(v) if name == 'seed' else float(v) for v in items]


def parse_axes(specs, random: bool) -> dict:
    """``['a=1,2', 'b=0:1']`` -> ``{'a': [1.0, 2.0], 'b': (0.0, 1.0)}`` (ranges only if random)."""
    axes = {}
    for spec in specs or ():
        name, sep, text = spec.partition('=')
        if not sep or name not in sweep.AXES:
            raise SystemExit(f'bad axis {spec!r}: NAME=V1,V2{",... or NAME=LO:HI" if random else ""}'
                             f' with NAME one of {", ".join(sweep.AXES)}')
        if random and ':' in text:
            lo, hi = text.split(':')
            axes[name] = (int(lo), int(hi)) if name == 'seed' else (float(lo), float(hi))
        else:
            axes[name] = _values(text, name)
    return axes


def run(grid_axes=None, random_axes=None, samples: int = SAMPLES, seed: int = 0,
        workers: int | None = None, address: str | None = None, out: str = OUT,
        plot: str | None = PLOT, progress=print) -> list[dict]:
    """Make the points, run them, write the table (and the plot); returns the rows."""
    if random_axes:
        points = sweep.monte_carlo(samples, seed, **random_axes)
        if grid_axes:
            points = [{**g, **{k: v for k, v in p.items() if k in random_axes}}
                      for g in sweep.grid(**grid_axes) for p in points]
    else:
        points = sweep.grid(**(grid_axes or {}))
    where = address or f'{workers or os.cpu_count()} local process(es)'
    progress(f'sweep: {len(points)} batch runs on {where}')
    t0 = time.perf_counter()
    rows = sweep.run_sweep(points, workers=workers, address=address, progress=progress)
    wall = time.perf_counter() - t0
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    sweep.write_table(rows, out)
    if plot:
        os.makedirs(os.path.dirname(os.path.abspath(plot)), exist_ok=True)
        sweep.plot(rows, plot)
    sim = sum(r['duration'] if not r['fell'] else r['fall_time'] for r in rows)
    progress(f'sweep: {len(rows)} runs, {sum(r["fell"] for r in rows)} fell, {wall:.1f} s wall, '
             f'{sim / wall:.1f} sim s per wall s; table {out}' + (f', plot {plot}' if plot else ''))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n\n', 1)[1])
    p.add_argument('--grid', nargs='+', metavar='AXIS=V1,V2', help='grid axes')
    p.add_argument('--random', nargs='+', metavar='AXIS=LO:HI', help='Monte-Carlo axes')
    p.add_argument('--samples', type=int, default=SAMPLES,
                   help=f'Monte-Carlo points (default {SAMPLES}; per grid point with --grid)')
    p.add_argument('--seed', type=int, default=0, help='seed of the Monte-Carlo draw')
    p.add_argument('--workers', type=int, default=None,
                   help='local worker processes (default: one per core)')
    p.add_argument('--address', default=None,
                   help='a running Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: local)')
    p.add_argument('--out', default=OUT, help=f'CSV table (default {OUT})')
    p.add_argument('--plot', default=PLOT, help=f'PNG figure (default {PLOT}; "" for none)')
    a = p.parse_args(argv)
    run(parse_axes(a.grid, False), parse_axes(a.random, True), a.samples, a.seed, a.workers,
        a.address, a.out, a.plot or None)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
