"""Smoke test of scripts/bench.py: every benchmark runs on a tiny budget and gives figures.

No timed assertions (the machine is shared): only that each benchmark runs, measures what it
says (samples, answers, every core, every estimator) and that its figures are sane numbers.
"""

from __future__ import annotations

import math
import os
import sys

import pytest


from bb_bringup.bench import cli as bench


def _quiet(*_args, **_kwargs):
    pass


def test_margin_smoke():
    from bb_bringup.bench import margin
    res = margin.run(quick=True, progress=_quiet)
    assert res['periods'] == [0, 3]
    rows = {r['compensation']: r['cells'] for r in res['rows']}
    assert set(rows) == {False, True}
    # on time both balance; three periods late only the compensated controller does
    assert not rows[False][0][0]['fell'] and not rows[True][0][0]['fell']
    assert not rows[True][3][0]['fell']
    text = margin.report(res)
    assert '| lqr + kalman | off (baseline) |' in text and '3 (15 ms)' in text, text


@pytest.mark.timeout(240)
def test_latency_smoke(ros_domain):
    res = bench.run_latency(ros_domain, rates=(200.0,), seconds=1.0, warmup=0.2,
                            progress=_quiet)
    kinds = {r['kind']: r for r in res['runs']}
    assert set(kinds) == {'relay', 'graph', 'sim_node', 'composed', 'composed_dds'}
    for kind, r in kinds.items():
        assert r['samples'] == 200, f'{kind}: {r["samples"]} samples published, expected 200'
        answered = r['samples'] - r['missed']
        assert answered > 0, f'{kind}: no sample answered in time: {r}'
        assert 0.0 < r['p50'] <= r['p99'] <= r['max'], f'{kind}: percentiles {r}'
        processes = ({'container'} if kind.startswith('composed') else
                     {'imu', 'encoders', 'estimator', 'controller', 'sim'})
        assert set(r['cpu']) == processes, (kind, r['cpu'])
        assert all(v >= 0.0 for v in r['cpu'].values()), r['cpu']
    assert kinds['relay']['answered_exact'] > 0, 'the relays answers carry no stamp'
    text = bench.report_latency(res)
    assert 'graph / relay p50' in text and '200 Hz p99' in text, text
    assert 'with the real sim_node / with the stand-in sim' in text, text
    assert 'composed / composed over DDS' in text, text


@pytest.mark.timeout(240)
def test_simspeed_smoke(ros_domain):
    res = bench.run_simspeed(ros_domain, seconds=1.0, progress=_quiet)
    for name in ('graph', 'composed', 'composed_dds', 'batch', 'plant', 'bare', 'floor',
                 'floor_ipc'):
        rtf = res[name]['realtime_factor']
        assert math.isfinite(rtf) and rtf > 0.0, f'{name}: real-time factor {rtf}'
    assert res['graph']['sim_s'] > 0.4, res['graph']
    assert res['floor']['periods'] >= 100 and res['floor']['cpu_us_per_period'] > 0
    assert res['floor_ipc']['intra_process'] and not res['floor']['intra_process']
    text = bench.report_simspeed(res)
    assert 'lockstep' in text and 'bound of a composed graph' in text, text


def test_cost_smoke():
    res = bench.run_cost(quick=True, progress=_quiet)
    assert not res['missing'], f'cores not timed: {res["missing"]}'
    expected = ('kalman (scalar)', 'kalman (matrix)', 'complementary', 'model (full state)', 'pid',
                'lqr (duty = -K x)', 'mpu6050', 'encoder', 'motor (direct)')
    for name in expected:
        assert name in res['cores'], f'{name} missing from {sorted(res["cores"])}'
    assert any(k.startswith('plant physics step') for k in res['cores'])
    assert all(us > 0.0 and math.isfinite(us) for us in res['cores'].values()), res['cores']


def test_estimation_smoke():
    from bb_bringup.bench import estimation
    res = bench.run_estimation(quick=True, progress=_quiet)
    assert set(res['scenarios']) == {'rig square', 'balancing'}
    runs = [res['scenarios']['rig square']] + res['scenarios']['balancing']
    runs += [r for s in res['sweep'] for r in s['runs']]
    for r in runs:
        assert r['replay_equals_loop'], f'seed {r["seed"]}: the replay differs from the loop'
        for window in ('after release', 'steady'):
            if window not in r:
                continue
            expected = set(estimation.ESTIMATORS) - set(estimation.FILTERS) | set(
                estimation.RIG_FILTERS if r is runs[0] else estimation.FILTERS)
            assert expected <= set(r[window]), (window, sorted(r[window]))
            for est, (rms, mx, n) in r[window].items():
                assert n > 0 and 0.0 <= rms <= mx and math.isfinite(mx), (window, est, rms, mx, n)
    for r in res['scenarios']['balancing']:
        assert r['bias']['rms_kalman'] >= 0.0 and math.isfinite(r['bias']['drift']), r['bias']
    t = res['targets']
    for scen in ('default', 'upright'):
        assert set(t['3a'][scen]) == set(estimation.FILTERS), t['3a'][scen].keys()
        for f, runs in t['3a'][scen].items():
            assert all(r['replay_equals_loop'] and f in r['steady'] for r in runs), (scen, f)
    assert {(h, c, f) for h, c, f in t['3b']} == {
        (0.15, c, f) for c in ('lqr', 'pid') for f in estimation.FILTERS}, t['3b'].keys()
    assert 0.0 <= t['bias']['default'] < 1.0 and 0.0 <= t['bias']['push'] < 1.0, t['bias']
    text = estimation.report(res)
    assert 'gyro integrated' in text and 'drift sweep' in text and 'Kalman bias' in text, text
    assert '3a: RMS error' in text and '3b: IMU height' in text and 'target 2' in text, text


def test_control_smoke():
    from bb_bringup.bench import control
    res = bench.run_control(quick=True, progress=_quiet)
    # the full-voltage bound: between the small-angle and the lying-down extremes
    assert 0.1 < res['bound_bang_bang'] < math.pi / 2, res['bound_bang_bang']
    assert set(res['results']) == {('lqr', 'ideal', 'kalman'), ('lqr', 'report', 'kalman')}
    for key, r in res['results'].items():
        for name in ('settle_time', 'max_tilt_default', 'max_tilt_rearm_wide', 'max_push',
                     'steady_rms_tilt', 'steady_rms_duty'):
            assert name in r, (key, name)
        assert r['steady_rms_duty'] >= 0.0
    assert set(res['drive_train']) == {(e, m) for e in control.DRIVE_ESTIMATORS
                                       for m in control.CONTROLLER_MEASURES}, res['drive_train']
    for r in res['drive_train'].values():
        assert math.isfinite(r['rms_tilt']) and r['rms_duty'] >= 0.0, r
    text = control.report(res)
    assert 'bound' in text and '3d: LQR' in text, text


@pytest.mark.timeout(240)
def test_soak_smoke(ros_domain):
    from bb_bringup.bench import soak
    res = bench.run_soak(ros_domain, duration=5.0, period=1.0, progress=_quiet)
    assert res['exit_code'] in (0, 1), res['summary']   # ran (a fall is a figure, not an error)
    assert res['sim_time'] and res['sim_time'] > 0.3, res
    names = set(res['memory'])
    assert {'launcher', 'sim', 'imu', 'encoders', 'tilt_estimator',
            'balance_controller'} <= names, names
    for name, m in res['memory'].items():
        assert 0.0 < m['first_mb'] and m['samples'] >= 1, (name, m)
    # counted from the nodes' statuses (None when a short run heard none of a kind)
    assert 'lockstep_timeouts' in res and 'messages_dropped' in res, res
    text = soak.report(res)
    assert 'growth MB / 100 s' in text and 'lockstep timeouts' in text, text


@pytest.mark.timeout(300)
def test_discovery_smoke(ros_domain, tmp_path, capsys):
    """``scripts/bench.py discovery --tries 2``: every configuration, idle and busy."""
    import json
    out = tmp_path / 'discovery.json'
    assert bench.main(['discovery', '--tries', '2', '--domain', str(ros_domain),
                       '--json', str(out)]) == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert 'median ms' in text and 'within 0.5 s' in text, text
    runs = json.loads(out.read_text())['discovery']['runs']
    assert {(r['config'], r['load']) for r in runs} == {
        (c, lo) for c in ('baseline', 'profile', 'server') for lo in ('idle', 'busy')}, runs
    for r in runs:
        assert len(r['names']) == len(r['topics']) == 2, r
        for k in ('names', 'topics'):
            s = r[k + '_summary']
            assert s['n'] == 2 and 0.0 < s['p50'] <= s['max'], (r['config'], r['load'], k, s)
        assert (r['profile_file'] is not None) == (r['config'] != 'baseline'), r


def test_main_rejects_an_unknown_command(capsys):
    with pytest.raises(SystemExit):
        bench.main(['nonsense'])
