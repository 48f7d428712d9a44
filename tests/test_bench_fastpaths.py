"""Smoke test of ``scripts/bench.py sweep`` and ``gym``: they run on a tiny budget and give sane
figures (no timed assertion: the machine is shared)."""

from __future__ import annotations

import math

import pytest


from bb_bringup.bench import cli as bench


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


def _quiet(*_args, **_kwargs):
    pass


@pytest.mark.timeout(240)
def test_sweep_smoke():
    from bb_bringup.bench import sweep
    res = bench.run_sweep(quick=True, progress=_quiet)
    assert [v['workers'] for v in res['variants']] == [1, 2]
    assert res['same_rows'], 'one and two workers gave different rows'
    assert math.isfinite(res['speedup']) and res['speedup'] > 0.0
    assert 'speed-up 1 -> 2 workers' in sweep.report(res)


@pytest.mark.timeout(240)
def test_gym_smoke():
    from bb_bringup.bench import gymenv
    res = bench.run_gym(quick=True, progress=_quiet)
    for k in ('gym', 'batch'):
        assert res[k]['sim_s'] > 2.0 and res[k]['realtime_factor'] > 0.0, res
    assert 'x real time' in gymenv.report(res)
