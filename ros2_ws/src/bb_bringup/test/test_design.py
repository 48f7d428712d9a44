"""scripts/design.py (bb_bringup.design): the report's figures, and what the report's gain does to the model."""

import io

import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_control import lqr
from bb_description.linear_model import linearized_model


@pytest.fixture(scope='module')
def design():
    from bb_bringup import design as mod
    return mod


def test_report_prints_model_and_gains(design):
    out = io.StringIO()
    res = design.run(out=out)
    text = out.getvalue()
    for word in ('A =', 'B =', 'open-loop poles', 'zeros of theta/V', 'zeros of x/V',
                 'K continuous', 'K discrete', 'closed-loop poles'):
        assert word in text, word
    m = linearized_model(load_robot_params())
    assert np.allclose(res['K_continuous'], lqr.design_continuous(m).K.ravel())
    assert np.all(res['poles_continuous'].real < 0)
    assert np.all(np.abs(res['poles_discrete']) < 1)


def test_report_matlab_model_gives_the_report_gain(design):
    res = design.run(model='report-matlab', out=io.StringIO())
    assert np.allclose(res['K_continuous'], design.REPORT_K, atol=1e-4), res['K_continuous']


def test_report_gain_on_the_derived_model(design):
    res = design.run(gain=design.REPORT_K, out=io.StringIO())
    ev = res['evaluation']
    assert not ev['stable_continuous'], ev['poles_continuous']
    assert not ev['stable_discrete'], ev['poles_discrete']
    assert 2.0 < np.max(ev['poles_continuous'].real) < 4.0, ev['poles_continuous']
    # the derived LQR gain, evaluated the same way, is stable and within the battery
    own = design.evaluate_gain(res['model'], res['K_discrete'])
    assert own['stable_discrete'] and own['peak_voltage'] < 12.0, own


def test_report_gain_in_the_sketch_units(design):
    robot = load_robot_params()
    K = design.report_sketch_effective_gain(design.REPORT_K, robot)
    assert K[3] == pytest.approx(-1.4959 * 57.29578 ** 2 * 21 / 21.25, rel=1e-4), K
    res = design.run(gain=design.REPORT_K, report_sketch_units=True, out=io.StringIO())
    assert np.max(np.abs(res['evaluation']['poles_discrete'])) > 100


def test_main_exit_status(design, capsys):
    assert design.main(['--gain', '1.0', '0.1129', '-37.7177', '-1.4959']) == 0
    assert 'UNSTABLE' in capsys.readouterr().out
    assert design.main(['--period', '-1']) == 2
