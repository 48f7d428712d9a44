"""Latency compensation: the command history, the prediction against the continuous model's
closed form, the core unchanged without latency, and closed loops on the nonlinear model with
the answers acting late."""

import math

import numpy as np
import pytest
import scipy.linalg

from bb_description import linear_model as model
from bb_description.robot_params import load_robot_params
from bb_control.controller import BalanceController
from bb_control.latency import CommandHistory, LatencyPredictor

PERIOD = 0.005


@pytest.fixture(scope='module')
def robot():
    return load_robot_params()


def test_history_gives_the_voltage_acting_at_a_time():
    h = CommandHistory(maxlen=4)
    assert h.in_effect(1.0) == 0.0                 # nothing sent yet: motors at rest
    h.add(1.0, 2.0)
    h.add(1.01, -3.0)
    assert h.in_effect(0.999) == 0.0
    assert h.in_effect(1.0) == 2.0
    assert h.in_effect(1.005) == 2.0
    assert h.in_effect(1.01) == -3.0
    assert h.in_effect(5.0) == -3.0
    h.add(0.5, 1.0)                                # the clock went back: history restarted
    assert h.in_effect(1.0) == 1.0 and h.in_effect(0.4) == 0.0


def test_periods_are_the_rounded_age_and_zero_when_fresh_or_stale():
    p = LatencyPredictor(np.eye(4), np.zeros(4), PERIOD)
    assert p.periods(1.0, None, 0.05) == 0
    assert p.periods(1.0, 1.0, 0.05) == 0           # lockstep: the clock is at the sample
    assert p.periods(1.0, 1.002, 0.05) == 0         # under half a period
    assert p.periods(1.0, 1.003, 0.05) == 1
    assert p.periods(1.0, 1.015, 0.05) == 3
    assert p.periods(1.0, 0.99, 0.05) == 0          # a stamp from the future
    assert p.periods(1.0, 1.2, 0.05) == 0           # stale: the controller cuts instead
    with pytest.raises(ValueError):
        LatencyPredictor(np.eye(4), np.zeros(4), 0.0)


def test_prediction_equals_the_continuous_model_under_the_voltages_sent(robot):
    """d periods of the ZOH model with the voltages in effect == the matrix exponential of the
    continuous model over each period (an independent formulation)."""
    lin = model.linearized_model(robot)
    pred = LatencyPredictor(*lin.discretize(PERIOD), PERIOD)
    A, B = np.asarray(lin.A, dtype=float), np.asarray(lin.B, dtype=float).reshape(4, 1)
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4:] = A, B
    E = scipy.linalg.expm(M * PERIOD)              # [x; u]' = [[A, B], [0, 0]] [x; u]
    h = CommandHistory()
    t0 = 2.0
    volts = [1.5, -2.0, 0.25, 3.0]
    for j, u in enumerate(volts):                  # sent at the start of each period
        h.add(t0 + j * PERIOD, u)
    x0 = np.array([0.01, -0.05, 0.08, 0.3])
    x = x0.copy()
    for u in volts:
        x = (E @ np.concatenate([x, [u]]))[:4]
    got = pred.predict(x0, t0, len(volts), h)
    assert np.allclose(got, x, rtol=1e-9, atol=1e-12)
    assert pred.predict(x0, t0, 0, h) == pytest.approx(list(x0))


def _closed_loop(robot, late: int, compensate: bool, mode='lqr', theta0=0.1, t_end=3.0):
    """The core on the nonlinear model (RK4), each answer acting `late` periods after its
    sample; the core's clock reads the time it steps. Returns the |theta| history."""
    ctrl = BalanceController(robot, mode=mode, latency_compensation=compensate)
    now = [0.0]
    ctrl.clock = lambda: now[0]
    s = np.array([0.0, 0.0, theta0, 0.0])
    r = robot.wheel_radius
    queue = [0.0] * late
    thetas = []
    for k in range(int(round(t_end / PERIOD))):
        t = k * PERIOD
        now[0] = t + late * PERIOD
        x, xd, th, thd = s
        res = ctrl.step(th, thd, x / r - th, xd / r - thd, t)
        queue.append(res.duty)
        duty = queue.pop(0)
        for _ in range(5):
            s = model.rk4_step(s, duty * robot.supply_voltage, PERIOD / 5, robot)
        thetas.append(abs(s[2]))
        if abs(s[2]) > 1.0:
            break
    return np.array(thetas)


@pytest.mark.parametrize('mode', ['lqr', 'pid'])
def test_late_answers_topple_the_robot_unless_compensated(robot, mode):
    # 20 ms: beyond either controller's margin on the ideal model (LQR oscillates with a
    # growing amplitude from 10 ms on, PID falls from 10 ms)
    late = 4
    off = _closed_loop(robot, late, compensate=False, mode=mode, t_end=4.0)
    on = _closed_loop(robot, late, compensate=True, mode=mode, t_end=4.0)
    assert off[-100:].max() > math.radians(3.0)     # still swinging after 3.5 s, or fallen
    assert on.max() < 0.11 and on[-100:].max() < math.radians(0.5)


def test_without_latency_the_core_is_unchanged(robot):
    """A clock at the sample's time (lockstep) or no clock at all: bit for bit the same duties
    as with the compensation off."""
    def duties(compensate, clock):
        ctrl = BalanceController(robot, latency_compensation=compensate)
        now = [0.0]
        if clock:
            ctrl.clock = lambda: now[0]
        s = np.array([0.0, 0.0, 0.12, 0.0])
        r = robot.wheel_radius
        out = []
        for k in range(400):
            t = k * PERIOD
            now[0] = t
            x, xd, th, thd = s
            res = ctrl.step(th, thd, x / r - th, xd / r - thd, t)
            out.append(res.duty)
            s = model.rk4_step(s, res.duty * robot.supply_voltage, PERIOD, robot)
        assert ctrl.counters['predicted'] == 0
        return out
    reference = duties(False, False)
    assert duties(True, False) == reference
    assert duties(True, True) == reference
