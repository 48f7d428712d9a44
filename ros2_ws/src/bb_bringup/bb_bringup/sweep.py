"""Sweeps of batch runs: a grid or a Monte-Carlo of scenarios, on a process pool or a Dask cluster.

A *point* is a dict of axis values (:data:`AXES`); :func:`run_point` turns it into one
:class:`bb_bringup.batch.BatchConfig` (the graph's cores in one process, lockstep) and returns the
point with its outcome (:data:`METRICS`). :func:`grid` and :func:`monte_carlo` make the points;
:func:`run_sweep` runs them on

- a local :class:`concurrent.futures.ProcessPoolExecutor` (``workers`` processes, default: one
  per core), or
- an existing Dask distributed cluster (``address='tcp://host:8786'``): the tasks go to its
  scheduler through :class:`distributed.Client`; its workers need this workspace importable
  (``source scripts/env.sh``). Dask, not a scheduler written here: see docs/sweeps.md.

Rows come back in the points' order whatever the order of completion, so a sweep's table is the
same on one worker, two, or a cluster. :func:`write_table` writes CSV, :func:`plot` a figure.
"""

from __future__ import annotations

import concurrent.futures
import csv
import itertools
import math
import multiprocessing
import os
import time
from typing import Callable, Iterable, Sequence

import numpy as np

#: Axes of a point and their defaults (SI: rad, N s, m, duty; seed an int).
AXES = {
    'seed': 0,                # sim and IMU noise seed
    'initial_tilt': 0.1,      # rad, held there until the release
    'push': 0.0,              # N s, +x forward, at push_time, push_height above the axle
    'push_time': 1.5,         # s
    'push_height': 0.15,      # m
    'imu_height': math.nan,   # m above the axle (NaN: the robot's, config/robot.yaml)
    'dead_zone': 0.0,         # duty
    'backlash': 0.0,          # rad
    'controller': 'lqr',      # lqr | pid
    'estimator': 'kalman',    # kalman | complementary | model
    'lqr_r': math.nan,        # LQR input weight (NaN: the controller's default)
    'lqr_q_scale': 1.0,       # LQR state weights, times the default diagonal
    'pid_kp': math.nan,       # PID gains (NaN: the controller's defaults)
    'pid_kd': math.nan,
    'duration': 4.0,          # s of sim time
}
TEXT_AXES = ('controller', 'estimator')
#: What :func:`run_point` measures (sim time; the tilt is the true tilt).
METRICS = ('fell', 'fall_time', 'released_at', 'max_tilt_last_s', 'rms_tilt_deg',
           'rms_duty', 'max_abs_x', 'wall_s')


def _point(values: dict) -> dict:
    unknown = sorted(set(values) - set(AXES))
    if unknown:
        raise ValueError(f'unknown sweep axis {", ".join(unknown)}: one of {", ".join(AXES)}')
    p = dict(AXES)
    p.update(values)
    for k, v in p.items():
        if k in TEXT_AXES:
            p[k] = str(v)
        elif k == 'seed':
            p[k] = int(v)
        else:
            p[k] = float(v)
    return p


def grid(**axes: Sequence) -> list[dict]:
    """Every combination of the given axis values (others at :data:`AXES` defaults)."""
    names = list(axes)
    return [_point(dict(zip(names, combo)))
            for combo in itertools.product(*(list(axes[n]) for n in names))]


def monte_carlo(n: int, draw_seed: int = 0, **axes) -> list[dict]:
    """``n`` points drawn with ``numpy.random.default_rng(draw_seed)``.

    Each axis is a ``(low, high)`` pair (uniform; ``seed`` drawn as an integer in it) or a
    list of choices (uniform among them); a scalar is fixed.
    """
    rng = np.random.default_rng(draw_seed)
    points = []
    for _ in range(int(n)):
        values = {}
        for name, spec in axes.items():
            if isinstance(spec, tuple) and len(spec) == 2:
                lo, hi = spec
                values[name] = int(rng.integers(lo, hi + 1)) if name == 'seed' \
                    else float(rng.uniform(lo, hi))
            elif isinstance(spec, (list, np.ndarray)):
                values[name] = spec[int(rng.integers(len(spec)))]
            else:
                values[name] = spec
        points.append(_point(values))
    return points


def batch_config(point: dict):
    """``(BatchConfig, RobotParams)`` of one point."""
    from bb_control.controller import DEFAULT_LQR_Q_DIAG, DEFAULT_LQR_R, DEFAULT_PID
    from bb_description.robot_params import load_robot_params
    from bb_bringup.batch import BatchConfig, Push
    p = _point(point)
    robot = load_robot_params()
    if not math.isnan(p['imu_height']):
        robot = robot.replace(imu_height=p['imu_height'])
    cp = {}
    if p['controller'] == 'lqr':
        if not (math.isnan(p['lqr_r']) and p['lqr_q_scale'] == 1.0):
            cp['lqr_q_diag'] = tuple(p['lqr_q_scale'] * q for q in DEFAULT_LQR_Q_DIAG)
            cp['lqr_r'] = DEFAULT_LQR_R if math.isnan(p['lqr_r']) else p['lqr_r']
    elif not (math.isnan(p['pid_kp']) and math.isnan(p['pid_kd'])):
        gains = dict(DEFAULT_PID)
        for axis, key in (('pid_kp', 'kp'), ('pid_kd', 'kd')):
            if not math.isnan(p[axis]):
                gains[key] = p[axis]
        cp['pid_gains'] = gains
    pushes = [Push(p['push_time'], p['push'], p['push_height'])] if p['push'] else []
    cfg = BatchConfig(duration=p['duration'], initial_tilt=p['initial_tilt'], seed=p['seed'],
                      imu_seed=p['seed'], controller=p['controller'], estimator=p['estimator'],
                      dead_zone=p['dead_zone'], backlash=p['backlash'], pushes=pushes,
                      controller_params=cp, stop_when_fallen=True)
    return cfg, robot


def run_point(point: dict) -> dict:
    """One batch run; the point's axes and :data:`METRICS` as one row."""
    from bb_bringup.batch import run
    t0 = time.perf_counter()
    cfg, robot = batch_config(point)
    res = run(cfg, robot)
    released = res.released_at if res.released_at is not None else 0.0
    after = res.t >= released
    last = res.t >= res.t[-1] - 1.0
    tilt = res.tilt[after] if after.any() else res.tilt
    row = _point(point)
    row.update(fell=bool(res.fell), fall_time=math.nan if res.fall_time is None else res.fall_time,
               released_at=math.nan if res.released_at is None else res.released_at,
               max_tilt_last_s=float(np.max(np.abs(res.tilt[last]))),
               rms_tilt_deg=float(np.degrees(np.sqrt(np.mean(tilt ** 2)))),
               rms_duty=float(np.sqrt(np.mean(res.duty[after] ** 2))) if after.any() else 0.0,
               max_abs_x=float(np.max(np.abs(res.x))),
               wall_s=time.perf_counter() - t0)
    return row


def _progress_every(n: int) -> int:
    return max(1, n // 10)


def run_sweep(points: Sequence[dict], workers: int | None = None, address: str | None = None,
              progress: Callable[[str], None] = print) -> list[dict]:
    """Run every point; rows in the points' order (see the module docstring)."""
    points = [_point(p) for p in points]
    if not points:
        return []
    rows: list[dict | None] = [None] * len(points)
    every = _progress_every(len(points))
    t0 = time.perf_counter()

    def done(i, fut, count):
        rows[i] = fut.result()
        if count % every == 0 or count == len(points):
            progress(f'sweep: {count}/{len(points)} runs ({time.perf_counter() - t0:.1f} s)')

    if address:
        from distributed import Client, as_completed
        with Client(address, timeout='20s') as client:
            futures = client.map(run_point, points, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for count, fut in enumerate(as_completed(futures), 1):
                done(index[fut.key], fut, count)
    else:
        workers = workers or os.cpu_count() or 1
        ctx = multiprocessing.get_context('spawn')   # no forked PyBullet or threads
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            futures = {pool.submit(run_point, p): i for i, p in enumerate(points)}
            for count, fut in enumerate(concurrent.futures.as_completed(futures), 1):
                done(futures[fut], fut, count)
    return rows


def write_table(rows: Iterable[dict], path: str) -> None:
    """CSV: one row per run, the axes of :data:`AXES` then :data:`METRICS`."""
    rows = list(rows)
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.DictWriter(f, fieldnames=list(AXES) + list(METRICS))
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in w.fieldnames})


def read_table(path: str) -> list[dict]:
    """Rows of :func:`write_table` with their types back."""
    out = []
    with open(path, newline='', encoding='utf-8') as f:
        for r in csv.DictReader(f):
            row = _point({k: r[k] for k in AXES})
            row['fell'] = r['fell'] == 'True'
            row.update({k: float(r[k]) for k in METRICS if k != 'fell'})
            out.append(row)
    return out


def varying_axes(rows: Sequence[dict]) -> list[str]:
    """The axes that take more than one value in ``rows`` (in :data:`AXES` order)."""
    return [a for a in AXES if len({str(r[a]) for r in rows}) > 1]


def plot(rows: Sequence[dict], path: str, title: str = '') -> None:
    """One figure: up (o) or fell (x) over the first two varying axes (one: over the metric
    ``rms_tilt_deg``), colour = RMS tilt after the release [deg]."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    axes = varying_axes(rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    xname = axes[0] if axes else 'seed'
    yname = axes[1] if len(axes) > 1 else 'rms_tilt_deg'

    def val(r, name):
        v = r[name]
        return v if not isinstance(v, str) else sorted({q[name] for q in rows}).index(v)

    for fell, marker, label in ((False, 'o', 'up'), (True, 'x', 'fell')):
        sel = [r for r in rows if r['fell'] == fell]
        if sel:
            sc = ax.scatter([val(r, xname) for r in sel], [val(r, yname) for r in sel],
                            c=[r['rms_tilt_deg'] for r in sel], marker=marker, cmap='viridis',
                            label=label, vmin=0.0,
                            vmax=max(1e-9, max(r['rms_tilt_deg'] for r in rows)))
    fig.colorbar(sc, ax=ax, label='RMS tilt after release [deg]')
    ax.set_xlabel(xname)
    ax.set_ylabel(yname)
    ax.legend()
    ax.set_title(title or f'{len(rows)} batch runs, {sum(r["fell"] for r in rows)} fell')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
