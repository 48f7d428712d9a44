"""Fault injection against the nodes (issue 13): the five real nodes, lockstep, one fault each.

The graph is the one ``scripts/reset_trials.py`` starts (sim, imu, encoders, kalman estimator,
LQR controller, plus the script's probe node); each test injects a fault from the probe and
checks that the robot stays up (or balances again) and that the fault was counted.
"""

from __future__ import annotations

import math
import os
import time

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup import reset_trials as rt

pytestmark = pytest.mark.timeout(300)


def test_reset_after_a_fall_balances_again_and_the_estimator_starts_again(ros_domain):
    result = rt.run(trials=3, lockstep=True, domain_id=ros_domain, quiet=True)
    figures = [(t.recovered, round(math.degrees(t.max_tilt), 2), t.note) for t in result.trials]
    assert result.recovered == 3, figures
    st, ctl = result.status, result.controller
    assert st['resets'] == 3 and st['falls'] == 3 and st['episode'] == 3, st
    # the controller restarted on each episode (not from a stamp: sim time ran on)
    assert ctl['counters']['episodes'] == 3 and ctl['episode'] == 3, ctl['counters']


def test_reset_while_balancing_and_auto_reset_after_a_fall(ros_domain):
    result = rt.run(trials=2, lockstep=True, domain_id=ros_domain, while_balancing=True,
                    quiet=True)
    assert result.recovered == 2, result.trials
    assert result.status['falls'] == 0, result.status
    auto = rt.run(trials=2, lockstep=True, domain_id=ros_domain, auto_reset=True, quiet=True)
    assert auto.recovered == 2, auto.trials
    assert auto.status['auto_resets'] == 2 and auto.status['falls'] == 2, auto.status


def _flood(probe, seconds: float, rate: float, messages) -> int:
    """Publish ``messages`` (cycled) at ``rate`` Hz for ``seconds`` wall s; how many went out."""
    start = time.perf_counter()
    n = 0
    while True:
        now = time.perf_counter()
        if now - start >= seconds:
            return n
        while n < (now - start) * rate:
            pub, msg = messages[n % len(messages)]
            pub.publish(msg)
            n += 1
        probe.executor.spin_once(timeout_sec=0.0)


def test_a_10_khz_flood_of_bad_and_foreign_commands_leaves_the_robot_up(ros_domain):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    with rt.running_graph(lockstep=True, domain_id=ros_domain) as (probe, graph):
        up, peak, note = rt.wait_standing(probe, graph, 0, settle=1.0)
        assert up, (peak, note)
        pub = probe.node.create_publisher(Float64MultiArray, '/wheel_pwm', qos)
        # the flood starts once the graph knows the second publisher: before that, an
        # unlabelled command is the only publisher's, not foreign (sim_node.command_source_error)
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1 and len(
            {(i.node_namespace, i.node_name) for i in
             probe.node.get_publishers_info_by_topic('/wheel_pwm')}) >= 2, 20.0)
        forged = Float64MultiArray(data=[1.0, 1.0])
        forged.layout.dim = [MultiArrayDimension(label='intruder', size=2, stride=2)]
        bad = [(pub, Float64MultiArray(data=[math.nan, math.nan])),
               (pub, Float64MultiArray(data=[5.0, 5.0])), (pub, forged),
               (pub, Float64MultiArray(data=[1.0, 1.0]))]
        sent = _flood(probe, 1.0, 10_000.0, bad)
        t_end = probe.status.get('sim_time', 0.0)
        probe.tilt.clear()
        probe.spin_until(lambda: probe.status.get('sim_time', 0.0) >= t_end + 2.0, 60.0)
        st = probe.status
        peak = max((abs(th) for _, th in probe.tilt), default=math.inf)
    assert sent >= 5000, f'only {sent} commands sent in 1 s'
    assert st['falls'] == 0 and peak < 0.15, (math.degrees(peak), st)
    # every one that arrived refused as foreign (two nodes publish, the controller labels its
    # own), none taken as a command or as a lockstep answer
    # (the sim counts what DDS delivered it: measured 1700-2600 of 10 000 under load)
    assert st['foreign_commands'] >= 500 and st['invalid_commands'] == 0, (sent, st)
    # (the sim's executor may fall a lockstep_timeout behind the flood: counted, not asserted)
    assert st['refused_commands'] == st['foreign_commands'], st


def test_malformed_joint_states_are_dropped_counted_and_the_robot_stays_up(ros_domain):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    with rt.running_graph(lockstep=True, domain_id=ros_domain) as (probe, graph):
        up, peak, note = rt.wait_standing(probe, graph, 0, settle=1.0)
        assert up, (peak, note)
        pub = probe.node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        wheels = ['left_wheel_joint', 'right_wheel_joint']
        bad = [JointState(name=wheels, position=[0.0], velocity=[0.0, 0.0]),
               JointState(name=['a', 'b'], position=[0.0, 0.0], velocity=[0.0, 0.0]),
               JointState(name=wheels, position=[math.nan, 0.0], velocity=[0.0, 0.0])]
        for i in range(300):
            pub.publish(bad[i % 3])
            probe.executor.spin_once(timeout_sec=0.002)
        t_end = probe.status.get('sim_time', 0.0)
        probe.tilt.clear()
        probe.spin_until(lambda: probe.status.get('sim_time', 0.0) >= t_end + 1.0
                         and probe.controller.get('counters', {}).get('malformed_joint_states', 0)
                         >= 200, 60.0)
        counters = probe.controller['counters']
        st = probe.status
        peak = max((abs(th) for _, th in probe.tilt), default=math.inf)
    assert st['falls'] == 0 and peak < 0.15, (math.degrees(peak), st)
    assert counters['malformed_joint_states'] >= 200, counters       # best effort: most arrive
    for reason in ('length_mismatch', 'unknown_names', 'nonfinite'):
        assert counters[f'malformed_joint_states_{reason}'] > 0, counters


def test_destructive_parameters_are_refused_with_the_reason(ros_domain):
    from bb_bringup import graph_testing as bbt
    with rt.running_graph(lockstep=True, domain_id=ros_domain) as (probe, graph):
        up, peak, note = rt.wait_standing(probe, graph, 0, settle=0.5)
        assert up, (peak, note)
        node, ex = probe.node, probe.executor
        big = [k * 1e6 for k in probe.controller['lqr_gain']]
        cases = [('/balance_controller', 'lqr_gain', big, 'does not stabilise'),
                 ('/sim', 'motor_dead_zone', 0.99, 'allow_unsafe'),
                 ('/tilt_estimator', 'max_gap', 1e-9, '0.01')]
        for target, name, value, why in cases:
            res = bbt.set_parameter(node, ex, target, name, value)
            assert not res.successful and why in res.reason, (name, res.reason)
        t0 = probe.status.get('sim_time', 0.0)
        probe.tilt.clear()
        probe.spin_until(lambda: probe.status.get('sim_time', 0.0) >= t0 + 1.0, 60.0)
        peak = max((abs(th) for _, th in probe.tilt), default=math.inf)
        assert probe.status['falls'] == 0 and peak < 0.15, math.degrees(peak)
