"""balance_controller waits for the estimator's word on a sample before answering it blind.

The estimator publishes ``/tilt_estimator/skipped`` (std_msgs/Header, the sample's stamp) for
every sample it gives no estimate for. With such an estimator connected, the controller answers
a joint state without an estimate only once the estimator said it skipped that stamp: during
the estimator's start-up that keeps a lockstep graph in step with the slower IMU -> estimator
chain, and after it a dropped sample is answered with the newest estimate held.
"""

import os
import sys

import pytest
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Header

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bb_common import testing as bbt  # noqa: E402
from bb_description.robot_params import load_robot_params  # noqa: E402

from bb_control.controller import BalanceController  # noqa: E402
from test_control_node import PERIOD_NS, T0_NS, rig, stamp  # noqa: E402,F401

QUIET = 0.3   # s: how long "no answer yet" is checked for


def quiet_for(rig, seconds, n):
    """True if no new /wheel_pwm arrived for ``seconds`` (the answer must be held back)."""
    try:
        bbt.wait_for(lambda: len(rig.pwm) > n, seconds, rig.executor)
    except AssertionError:
        return True
    return False


def test_blind_answers_wait_for_the_estimators_word(rig):
    # No estimator that reports skips yet: joint states alone are answered [0, 0] at once.
    # Once one has said it skipped a sample, they wait for its word.
    t = rig.warm_up(T0_NS)
    skipped = rig.node.create_publisher(Header, '/tilt_estimator/skipped',
                                        qos_profile_sensor_data)
    rig.wait(lambda: rig.node.count_subscribers('/tilt_estimator/skipped') >= 1, 20.0,
             'controller not subscribed to /tilt_estimator/skipped')

    # Start-up: a joint state alone is not answered until the estimator skipped its stamp.
    for _ in range(20):
        n = len(rig.pwm)
        rig.send_clock(t)
        # the estimator's word on the previous (answered) sample: it reports skips
        skipped.publish(Header(stamp=stamp(t - PERIOD_NS), frame_id='initialising'))
        rig.send_js(t)
        if quiet_for(rig, QUIET, n):
            break
        t += PERIOD_NS                 # the controller had not matched the publisher yet
    else:
        pytest.fail(f'joint states kept being answered without waiting: {rig.pwm[-3:]}')
    skipped.publish(Header(stamp=stamp(t), frame_id='initialising'))
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no answer after the estimator skipped the sample')
    assert rig.pwm[-1] == [0.0, 0.0], rig.pwm[-1]
    assert len(rig.pwm) == n + 1
    t += PERIOD_NS

    # The first estimate is computed, not lost to a race with its joint state.
    robot = load_robot_params()
    ref = BalanceController(robot, mode='lqr')
    got = rig.sample(t, 0.05, -0.2, 0.01, 1.0)
    want = ref.step(0.05, -0.2, 0.01, 1.0, t * 1e-9).duty
    assert got == pytest.approx(want, abs=1e-9) and got != 0.0, (got, want)
    t += PERIOD_NS

    # After the start-up a dropped sample is answered with the newest estimate held.
    n = len(rig.pwm)
    rig.send_clock(t)
    rig.send_js(t, 0.02, 1.1)
    assert quiet_for(rig, QUIET, n), 'answered before the estimate or the skip arrived'
    skipped.publish(Header(stamp=stamp(t), frame_id='saturated'))
    rig.wait(lambda: len(rig.pwm) > n, 5.0, 'no answer after a skipped sample')
    want = ref.step(0.05, -0.2, 0.02, 1.1, t * 1e-9).duty
    assert rig.pwm[-1][0] == pytest.approx(want, abs=1e-9), (rig.pwm[-1], want)
