"""Sweeps of batch runs (bb_bringup.sweep, scripts/sweep.py): points, outcomes, engines, table.

The Dask test starts its own cluster on the loopback interface (scheduler and workers on
127.0.0.1, no dashboard) and closes it at the end; every engine must give the rows that the
same points give run in this process, in the points' order.
"""

from __future__ import annotations

import math
import os

import pytest

from bb_bringup import sweep

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__))))))

POINTS = sweep.grid(initial_tilt=[0.05, 0.5], duration=[1.0])


@pytest.fixture(autouse=True, scope='module')
def _no_process_left():
    """Spawned pools and Dask start multiprocessing's resource tracker, a child of this process
    that outlives them; stop it so that later tests find no child left behind."""
    yield
    from multiprocessing import resource_tracker
    resource_tracker._resource_tracker._stop()
    import psutil
    left = [p for p in psutil.Process().children(recursive=True)
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
    assert not left, f'processes left behind: {left}'


def _outcome(rows):
    """Rows without the wall time, NaN as None (NaN != NaN)."""
    return [{k: None if isinstance(v, float) and math.isnan(v) else v
             for k, v in r.items() if k != 'wall_s'} for r in rows]


@pytest.fixture(scope='module')
def in_process():
    return [sweep.run_point(p) for p in POINTS]


def test_grid_and_monte_carlo_points():
    g = sweep.grid(push=[0.0, 0.5], controller=['lqr', 'pid'])
    assert [(p['push'], p['controller']) for p in g] == \
        [(0.0, 'lqr'), (0.0, 'pid'), (0.5, 'lqr'), (0.5, 'pid')]
    assert all(p['initial_tilt'] == sweep.AXES['initial_tilt'] for p in g)
    draw = dict(initial_tilt=(-0.2, 0.2), seed=(0, 9), controller=['lqr', 'pid'])
    a = sweep.monte_carlo(5, 1, **draw)
    b = sweep.monte_carlo(5, 1, **draw)
    assert a == b
    assert all(-0.2 <= p['initial_tilt'] <= 0.2 and 0 <= p['seed'] <= 9 for p in a)
    with pytest.raises(ValueError, match='unknown sweep axis'):
        sweep.grid(tilt=[0.1])


def test_a_point_is_one_batch_run(in_process):
    up, down = in_process
    assert not up['fell'] and math.isnan(up['fall_time']) and up['released_at'] > 0
    # beyond rearm_angle the controller never arms: the robot falls
    assert down['fell'] and down['fall_time'] < 1.0, down
    cfg, robot = sweep.batch_config(dict(imu_height=0.12, push=0.3, dead_zone=0.04,
                                         controller='pid', pid_kp=50.0, lqr_q_scale=2.0))
    assert robot.imu_height == 0.12 and cfg.dead_zone == 0.04 and cfg.pushes[0].impulse == 0.3
    assert cfg.controller_params['pid_gains']['kp'] == 50.0
    cfg, _ = sweep.batch_config(dict(lqr_r=2.0))
    assert cfg.controller_params['lqr_r'] == 2.0


@pytest.mark.timeout(180)
def test_local_pool_gives_the_same_rows(in_process):
    rows = sweep.run_sweep(POINTS, workers=2, progress=lambda *_: None)
    assert _outcome(rows) == _outcome(in_process)


@pytest.mark.timeout(180)
def test_dask_cluster_gives_the_same_rows(in_process):
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', scheduler_port=0, dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith('tcp://127.0.0.1:')
        rows = sweep.run_sweep(POINTS, address=cluster.scheduler_address,
                               progress=lambda *_: None)
    assert _outcome(rows) == _outcome(in_process)


def test_script_writes_table_and_plot(tmp_path, in_process, monkeypatch):
    from bb_bringup import sweep_cli as script
    monkeypatch.setattr(sweep, 'run_sweep', lambda points, **_: in_process)
    out, png = str(tmp_path / 's.csv'), str(tmp_path / 's.png')
    axes = script.parse_axes(['initial_tilt=0.05,0.5', 'duration=1'], random=False)
    assert axes == {'initial_tilt': [0.05, 0.5], 'duration': [1.0]}
    script.run(grid_axes=axes, out=out, plot=png, progress=lambda *_: None)
    back = sweep.read_table(out)
    assert _outcome(back) == _outcome(in_process)
    assert os.path.getsize(png) > 1000
    assert script.parse_axes(['seed=0:9'], random=True) == {'seed': (0, 9)}
    with pytest.raises(SystemExit):
        script.parse_axes(['tilt=1'], random=False)
