"""Dangerous-but-valid gains are named (bb_control.controller.gain_problem)."""

from bb_description.robot_params import load_robot_params

from bb_control.controller import BalanceController, gain_problem

REPORT_K = [1.0, 0.1129, -37.7177, -1.4959]


def test_the_designed_gain_is_safe_the_report_gain_and_a_huge_one_are_not():
    robot = load_robot_params()
    ctrl = BalanceController(robot, mode='lqr')
    assert gain_problem(robot, ctrl.K) is None and ctrl.lqr_gain_stable()
    assert gain_problem(robot, 3 * ctrl.K) is None             # stiffer but stable
    assert 'does not stabilise the model' in gain_problem(robot, REPORT_K)
    assert 'does not stabilise' in gain_problem(robot, 1e6 * ctrl.K)
    assert 'does not stabilise' in gain_problem(robot, [0.0, 0.0, 0.0, 0.0])   # no control
    ctrl.set_lqr_gain(REPORT_K)
    assert not ctrl.lqr_gain_stable()
