"""The observer, the LQR and the controller step against the numpy forms they replaced.

Issue 17 cut their per-call cost (no per-call conversions, ``np.dot`` for the products, the
state as floats); the formulas as they were written before (git ec0c36d) are kept here as the
independent reference, and the same inputs must give the same numbers bit for bit.
"""

import math

import numpy as np
import pytest

from bb_control.controller import BalanceController
from bb_control.lqr import LqrController
from bb_control.observer import StateObserver
from bb_description.linear_model import linearized_model
from bb_description.robot_params import load_robot_params


def reference_observer_update(obs: StateObserver, xhat, initialized, u, y, steps, x_dot_init):
    """The former ``StateObserver.update``: ``(new xhat, the returned estimate)``."""
    x, theta, rate = (float(v) for v in np.asarray(y, dtype=float).reshape(3))
    meas = np.array([x - obs.wheel_radius * theta, theta, rate])
    if not initialized:
        xhat = np.array([x, float(x_dot_init), theta, rate, 0.0, 0.0])
        return xhat, xhat[:4].copy()
    prior = xhat
    for _ in range(max(1, int(steps))):
        prior = obs.Ad @ prior + obs.Bd[:, 0] * float(u)
    xhat = prior + obs.L @ (meas - obs.C @ prior)
    return xhat, xhat[:4].copy()


def test_observer_estimate_and_update_give_the_former_numbers():
    """With the test of which command acted off (``command_gate`` inf: the random rates here
    are far beyond it), the observer is the former one."""
    robot = load_robot_params()
    obs = StateObserver(linearized_model(robot), 0.005, robot.wheel_radius, command_gate=math.inf)
    twin = StateObserver(linearized_model(robot), 0.005, robot.wheel_radius,
                         command_gate=math.inf)
    rng = np.random.default_rng(5)
    xhat, initialized = None, False
    for k in range(2000):
        if k % 400 == 0:
            obs.reset()
            twin.reset()
            initialized = False
        u = float(rng.normal(0.0, 4.0))
        y = rng.normal(0.0, [0.2, 0.1, 0.5]).tolist()
        steps = 1 if k % 9 else int(rng.integers(1, 4))
        x_dot_init = float(rng.normal(0.0, 0.1))
        xhat, expected = reference_observer_update(obs, xhat, initialized, u, y, steps,
                                                   x_dot_init)
        initialized = True
        got = obs.estimate(u, *y, steps, x_dot_init)
        assert got == expected.tolist(), k
        assert np.array_equal(obs.xhat, xhat), k
        arr = twin.update(u, np.array(y), steps=steps, x_dot_init=x_dot_init)
        assert isinstance(arr, np.ndarray) and np.array_equal(arr, expected), k


def test_lqr_voltage_is_minus_k_x_as_before():
    rng = np.random.default_rng(6)
    K = rng.normal(0.0, 10.0, 4)
    lqr = LqrController(K, 12.0)
    for _ in range(5000):
        x = rng.normal(0.0, 1.0, 4)
        expected = float(-K @ x)
        assert lqr.voltage(x.tolist()) == expected
        assert lqr.voltage(x.reshape(4, 1)) == expected      # any shape of 4 values, as before
    lqr.K = np.array([1.0, 2.0, 3.0, 4.0])                  # a new gain takes effect
    assert lqr.voltage([1.0, 1.0, 1.0, 1.0]) == -10.0


@pytest.mark.parametrize('bad', [math.nan, math.inf, np.float32(0.1), '0.1', None])
def test_controller_step_refuses_what_it_refused(bad):
    bc = BalanceController(load_robot_params())
    for i in range(5):
        args = [0.01, 0.0, 0.0, 0.0, 0.0]
        args[i] = bad
        assert bc.step(*args).cut_reason == 'non-finite input'
    ok = bc.step(np.float64(0.01), 0, True, 0.0, 1)        # ints, bools, float64 are numbers
    assert ok.cut_reason != 'non-finite input'
