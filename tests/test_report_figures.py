"""Smoke test of scripts/report_figures.py: a reduced-budget run into a temporary directory.

Checks that every figure is written (a PNG, small enough for the docs) and that the key figures
it computes are sane: the IMU model reproduces the report's measured accelerometer variance and a
gyro drift of a few degrees in 30 s, the report's MATLAB model reproduces the report's LQR gain, the
P0 cases behave as the filter's closed form says, and the closed-loop runs produce finite
results. No timing assertions.
"""

import math
import os
import sys

import pytest


from bb_bringup import report_figures

PNGS = ('report_fig03_gyro_drift.png', 'report_fig05_accel_noise.png', 'report_fig08_p0_case1.png',
        'report_fig09_p0_case2.png', 'report_fig10_high_r.png', 'report_fig11_low_r.png',
        'report_fig12_high_q_angle.png', 'report_fig13_low_q_angle.png',
        'report_fig16_kalman_vs_complementary.png', 'report_fig28_lqr_states.png',
        'report_fig29_lqr_voltage.png', 'report_fig30_pid_backlash.png')


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp('report_figures')
    result = report_figures.run(str(out), quick=True, verbose=False)
    return out, result


def test_every_figure_is_a_small_png(quick):
    out, result = quick
    written = sorted(os.path.basename(f) for f in result['files'])
    assert written == sorted(PNGS), written
    for name in PNGS:
        path = out / name
        with open(path, 'rb') as f:
            head = f.read(8)
        size = path.stat().st_size
        assert head == b'\x89PNG\r\n\x1a\n', f'{name} is not a PNG'
        assert 5_000 < size < 200_000, f'{name}: {size} bytes'


def test_table_has_rows_for_every_figure(quick):
    _, result = quick
    figures = {r.figure for r in result['rows']}
    for fig in ('3', '5', '8', '9', '10', '11', '12', '13', '16', '28', '28-29', '30'):
        assert fig in figures, f'no row for figure {fig}: {sorted(figures)}'
    assert result['table'].startswith('| fig. | quantity | report | simulation |')
    assert result['table'].count('\n') == len(result['rows']) + 1


def test_rest_figures_match_the_imu_model(quick):
    v = quick[1]['values']
    # 900 samples: relative standard error of a variance sqrt(2/899) = 4.7 %
    assert abs(v['accel_var_deg2'] - 0.0527) < 0.3 * 0.0527, v['accel_var_deg2']
    assert abs(v['accel_var_mean_deg2'] - 0.0527) < 0.15 * 0.0527, v['accel_var_mean_deg2']
    # default pitch gyro bias 0.1 deg/s: about 3 deg in 30 s, spread by the bias random walk
    assert 1.5 < v['drift30_deg'] < 4.5, v['drift30_deg']
    assert v['drift30_corr_rms_deg'] < 0.5 * abs(v['drift30_mean_deg']), \
        (v['drift30_corr_rms_deg'], v['drift30_mean_deg'])
    # a body held still gives constant ideal IMU signals once it has settled on its wheels
    # (far below the accelerometer's 0.039 m/s^2 of noise)
    assert v['rest_signal_spread'] < 1e-4, v['rest_signal_spread']


def test_p0_cases(quick):
    v = quick[1]['values']
    # P0 = 10 deg^2 >> R = 0.05 deg^2: first gain ~ 0.995, so within a few samples
    assert v['case1_convergence_s'] < 0.05, v['case1_convergence_s']
    assert v['case2_first_err_deg'] == pytest.approx(0.0, abs=0.3), v['case2_first_err_deg']
    assert v['case2_max_err_deg'] < 0.5, v['case2_max_err_deg']


def test_lqr_figures(quick):
    v = quick[1]['values']
    assert v['k_matlab_lqr'] == pytest.approx(list(report_figures.REPORT_K), abs=1e-3), \
        v['k_matlab_lqr']
    report_case = v['linear: report K, report MATLAB model']
    assert report_case['fall'] is None and report_case['settle'] < 1.0, report_case
    assert report_case['peak_v'] < 12.0, report_case
    assert v['linear: project K, derived model']['fall'] is None, \
        v['linear: project K, derived model']
    # the report's gain leaves an unstable pole on the derived model: it diverges
    assert v['linear: report K, derived model']['fall'] is not None, \
        v['linear: report K, derived model']
    for key, m in v.items():
        if key.startswith('pybullet: '):
            assert m['fall'] is not None or math.isfinite(m['peak_v']), (key, m)


def test_rig_and_closed_loop_results_are_finite(quick):
    v = quick[1]['values']
    for key, m in v['rig'].items():
        assert math.isfinite(m['rms']) and m['rms'] < 30.0, (key, m)
        assert 0.5 < m['level'] < 1.5, (key, m)
    pid = [m for k, m in v.items() if k.startswith('pid: ')]
    assert len(pid) == 12, len(pid)
    for m in pid:
        assert m['fell'] or (math.isfinite(m['amplitude_deg']) and m['amplitude_deg'] < 45), m


def test_main_rejects_an_unknown_figure(capsys):
    with pytest.raises(SystemExit) as exc:
        report_figures.main(['--figures', '99'])
    assert exc.value.code == 2
    assert 'invalid choice' in capsys.readouterr().err
