"""The controller's answering rule (bb_control.answering.AnswerRule), without a graph."""

from __future__ import annotations

import math
import random

import pytest

from bb_control.answering import ANSWERED_HISTORY, RESET_JUMP_NS, AnswerRule
from bb_control.controller import BalanceController, SafetyLimits, StepResult
from bb_description.robot_params import load_robot_params

MS = 1_000_000
PERIOD = 5 * MS


class Core:
    """A stand-in controller core that records what it was asked (duty 0.5 when computed)."""

    def __init__(self, input_timeout=0.05):
        self.limits = SafetyLimits(input_timeout=input_timeout)
        self.steps, self.cuts, self.restarts = [], [], 0
        self.ready = False

    def step(self, theta, theta_dot, phi, phi_dot, t):
        self.steps.append((theta, theta_dot, phi, phi_dot, t))
        ok = all(math.isfinite(v) for v in (theta, theta_dot, phi, phi_dot))
        self.ready = ok
        return StepResult(0.5 if ok else 0.0, 0.0, None if ok else 'non-finite input', False)

    def cut(self, reason):
        self.cuts.append(reason)
        self.ready = False
        return StepResult(0.0, 0.0, reason, False)

    def restart(self):
        self.restarts += 1


def duties(answers):
    return [(a.t_ns, a.duty, a.cut) for a in answers]


NO = None      # the estimator's /imu/data of a sample it has no estimate for (REP-145)


def test_each_stamp_is_answered_once_with_the_joint_state_of_its_stamp():
    core = Core()
    rule = AnswerRule(core)
    # nothing heard from an estimator yet (none, or not started): answered [0, 0] at once
    assert duties(rule.on_joint_states(0, 0.0, 0.0)) == [(0, 0.0, True)]
    assert core.cuts == ['no estimate']
    assert rule.on_estimate(0, (0.01, 0.0)) == []            # stamp already answered ...
    assert rule.newest_est_ns == 0 and rule.counters['duplicates'] == 1   # ... but noted
    # the estimate before its joint state: pending, answered when the joint state comes
    assert rule.on_estimate(PERIOD, (0.02, 0.1)) == []
    assert duties(rule.on_joint_states(PERIOD, 2.0, 3.0)) == [(PERIOD, 0.5, False)]
    assert core.steps[-1] == (0.02, 0.1, 2.0, 3.0, PERIOD * 1e-9)
    # the joint state first, then the estimate: computed with the joint state of its stamp
    assert rule.on_joint_states(2 * PERIOD, 1.0, 0.0) == []
    assert duties(rule.on_estimate(2 * PERIOD, (0.03, 0.0))) == [(2 * PERIOD, 0.5, False)]
    assert core.steps[-1][2] == 1.0
    assert rule.on_estimate(2 * PERIOD, (0.03, 0.0)) == [] and rule.answered(2 * PERIOD)
    # the estimator falls silent: a joint state more than input_timeout after its newest
    # message is answered with a cut at once
    assert rule.on_joint_states(12 * PERIOD, 0.0, 0.0) == []    # exactly 50 ms: not yet
    assert duties(rule.on_joint_states(13 * PERIOD, 0.0, 0.0)) == [(13 * PERIOD, 0.0, True)]
    assert core.cuts[-1] == 'stale estimate'
    assert rule.counters['answered'] == 2          # computed (cuts are counted apart)


def test_an_estimate_waits_for_the_joint_state_of_its_stamp_or_the_newest_later():
    core = Core()
    rule = AnswerRule(core)
    rule.on_joint_states(0, 0.0, 0.0)
    rule.on_estimate(PERIOD, (0.1, 0.0))                   # pending: no joint state of 5 ms
    rule.on_estimate(3 * PERIOD, (0.3, 0.0))               # a newer one: the older answered
    assert core.steps[-1] == (0.1, 0.0, 0.0, 0.0, PERIOD * 1e-9)   # with the newest (0 ms)
    # a later joint state answers the pending one with itself (no joint state of its stamp)
    assert duties(rule.on_joint_states(4 * PERIOD, 7.0, 8.0)) == [(3 * PERIOD, 0.5, False)]
    assert core.steps[-1][2:4] == (7.0, 8.0)


def test_waits_says_when_a_wall_timeout_is_running():
    core = Core()
    rule = AnswerRule(core)
    assert not rule.waits()
    rule.on_joint_states(0, 0.0, 0.0, wall=1.0, estimator_connected=True)
    assert rule.waits()                      # the joint state waits for the first estimate
    rule.on_estimate(0, (0.1, 0.0))
    assert not rule.waits()                  # answered: the steady state, nothing waits
    rule.on_joint_states(PERIOD, 0.0, 0.0)
    rule.on_estimate(PERIOD, (0.1, 0.0))
    assert not rule.waits()
    rule.on_estimate(2 * PERIOD, (0.1, 0.0))
    assert rule.waits()                      # an estimate waits for its joint state ...
    rule.on_wall_time(1.0 + 10 * rule.pending_timeout)
    assert not rule.waits()                  # ... until its timeout answered it


def test_during_the_start_up_each_sample_waits_for_the_estimators_no_estimate():
    core = Core()
    rule = AnswerRule(core, estimate_timeout=0.5)
    # an estimator connected, not heard yet: the first sample waits (the IMU only starts its
    # clock on it, so no message of it comes), answered estimate_timeout (wall) later
    assert rule.on_joint_states(0, 0.0, 0.0, wall=9.0, estimator_connected=True) == []
    assert duties(rule.on_wall_time(9.51)) == [(0, 0.0, True)]
    assert rule.counters['estimate_timeouts'] == 1
    assert rule.on_estimate(PERIOD, NO) == []                  # heard: calibrating, pending
    assert duties(rule.on_joint_states(PERIOD, 0.0, 0.0, wall=10.0)) == [(PERIOD, 0.0, True)]
    # from now on a joint state waits for the estimator's message of its stamp
    assert rule.on_joint_states(2 * PERIOD, 0.0, 0.0, wall=10.0) == []
    assert duties(rule.on_estimate(2 * PERIOD, NO)) == [(2 * PERIOD, 0.0, True)]
    assert core.cuts == ['no estimate'] * 3 and rule.on_estimate(2 * PERIOD, NO) == []
    # the first estimate is then computed, not lost to a race with its joint state
    assert rule.on_joint_states(3 * PERIOD, 1.0, 0.0, wall=10.0) == []
    assert duties(rule.on_estimate(3 * PERIOD, (0.02, 0.0))) == [(3 * PERIOD, 0.5, False)]
    # once heard, a joint state waits for its message however long it takes (a lost one is
    # the lockstep sim's timeout, counted there): no wall clock decides an answer
    assert rule.on_joint_states(4 * PERIOD, 2.0, 0.0, wall=10.0) == []
    assert rule.on_wall_time(100.0) == [] and not rule.answered(4 * PERIOD)
    assert duties(rule.on_estimate(4 * PERIOD, (0.02, 0.0))) == [(4 * PERIOD, 0.5, False)]
    assert rule.counters['estimate_timeouts'] == 1
    # the first sample's wait ends without an answer once a newer sample was answered (no
    # step back in time)
    other = AnswerRule(Core(), estimate_timeout=0.5)
    other.on_joint_states(0, 0.0, 0.0, wall=9.0, estimator_connected=True)
    other.on_estimate(PERIOD, NO, wall=9.0)
    other.on_wall_time(9.03)                     # the pending message, newest joint state
    assert other.answered(PERIOD) and other.on_wall_time(10.0) == [] and not other.answered(0)


def test_a_sample_without_an_estimate_after_the_start_up_holds_the_newest_while_fresh():
    core = Core(input_timeout=0.05)
    rule = AnswerRule(core)
    rule.on_joint_states(0, 0.0, 0.0)
    rule.on_estimate(0, (0.2, 0.4))                        # noted (0 answered by the cut)
    rule.on_joint_states(PERIOD, 1.0, 2.0)
    rule.on_estimate(PERIOD, NO)                           # e.g. a saturated sample
    assert core.steps[-1] == (0.2, 0.4, 1.0, 2.0, PERIOD * 1e-9)
    assert rule.counters['held_estimate'] == 1
    # the "no estimate" before its joint state: answered when the joint state comes
    rule.on_estimate(2 * PERIOD, NO)
    assert duties(rule.on_joint_states(2 * PERIOD, 3.0, 0.0)) == [(2 * PERIOD, 0.5, False)]
    assert core.steps[-1][2] == 3.0 and rule.counters['held_estimate'] == 2
    # 50 ms after the newest estimate (not stale yet): held once more
    rule.on_joint_states(10 * PERIOD, 0.0, 0.0)
    assert duties(rule.on_estimate(10 * PERIOD, NO)) == [(10 * PERIOD, 0.5, False)]
    # 55 ms: older than input_timeout, answered with a cut (still in step: the estimator
    # speaks, so the joint state waits for its message)
    assert rule.on_joint_states(11 * PERIOD, 0.0, 0.0) == []
    assert duties(rule.on_estimate(11 * PERIOD, NO)) == [(11 * PERIOD, 0.0, True)]
    assert core.cuts[-1] == 'stale estimate'


def test_a_lagging_estimator_is_heard_and_the_graph_falls_back_in_step():
    core = Core()
    rule = AnswerRule(core)
    rule.on_joint_states(0, 0.0, 0.0)
    rule.on_estimate(0, (0.1, 0.0))
    rule.on_joint_states(12 * PERIOD, 0.0, 0.0)     # 60 ms on: silent, answered at once
    assert rule.answered(12 * PERIOD)
    assert rule.on_estimate(12 * PERIOD, (0.2, 0.0)) == []  # late: not answered again ...
    assert rule.newest_est_ns == 12 * PERIOD               # ... but the newest estimate
    assert rule.on_joint_states(13 * PERIOD, 0.0, 0.0) == []    # waits for its own
    assert duties(rule.on_estimate(13 * PERIOD, (0.3, 0.0))) == [(13 * PERIOD, 0.5, False)]


def test_pending_timeout_computes_with_the_newest_joint_state_or_cuts_without_any():
    core = Core()
    rule = AnswerRule(core, pending_timeout=0.02)
    rule.on_estimate(0, (0.1, 0.0), wall=1.0)
    assert rule.on_wall_time(1.019) == []
    a = rule.on_wall_time(1.021)
    assert len(a) == 1 and a[0].cut and a[0].reason == 'non-finite input'   # NaN joints
    rule.on_joint_states(PERIOD, 3.0, 4.0, wall=2.0)      # waits for its estimator message
    rule.on_estimate(2 * PERIOD, (0.1, 0.0), wall=2.0)     # ... that never comes
    assert duties(rule.on_wall_time(2.03)) == [(2 * PERIOD, 0.5, False)]
    assert core.steps[-1][2:4] == (3.0, 4.0) and rule.counters['pending_timeouts'] == 2
    assert rule.on_wall_time(3.0) == [] and not rule.answered(PERIOD)   # older: dropped
    # a "no estimate" without its joint state: the same, without an estimate
    rule.on_estimate(3 * PERIOD, NO, wall=3.0)
    assert duties(rule.on_wall_time(3.5)) == [(3 * PERIOD, 0.5, False)]   # held, fresh


def test_the_watchdog_cuts_only_when_estimates_joint_states_and_commands_all_stopped():
    core = Core(input_timeout=0.05)
    notes = []
    rule = AnswerRule(core, note=lambda kind, text: notes.append(kind))
    assert rule.on_sim_time(10 ** 9) is None              # no estimate ever: not its job
    rule.on_joint_states(0, 0.0, 0.0)
    rule.on_estimate(0, (0.0, 0.0))
    rule.on_joint_states(PERIOD, 0.0, 0.0)
    rule.on_estimate(PERIOD, (0.0, 0.0))
    rule.sent(PERIOD)
    assert rule.on_sim_time(PERIOD + 50 * MS) is None     # within input_timeout
    rule.on_joint_states(20 * PERIOD, 0.0, 0.0)           # joint states flow: their cut
    assert rule.on_sim_time(20 * PERIOD + 50 * MS) is None
    rule.sent(40 * PERIOD)                                 # a command was sent recently
    assert rule.on_sim_time(40 * PERIOD + 50 * MS) is None
    a = rule.on_sim_time(40 * PERIOD + 51 * MS)
    assert a is not None and (a.t_ns, a.duty, a.cut) == (None, 0.0, True)
    assert rule.on_sim_time(40 * PERIOD + 60 * MS) is not None
    assert notes == ['stale'] and rule.counters['watchdog_cuts'] == 2


def test_stamps_that_jump_back_restart_the_rule_and_the_core():
    core = Core()
    notes = []
    rule = AnswerRule(core, note=lambda kind, text: notes.append(kind))
    t = 3 * 10 ** 9
    rule.on_joint_states(t, 0.0, 0.0)
    rule.on_estimate(t, (0.0, 0.0))
    rule.on_estimate(t - RESET_JUMP_NS, (0.0, 0.0))        # 1 s back: not a reset
    assert core.restarts == 0
    rule.on_joint_states(t - RESET_JUMP_NS - 1, 0.0, 0.0)  # more: a sim reset
    assert core.restarts == 1 and notes == ['reset'] and rule.counters['resets'] == 1
    assert rule.newest_est_ns is None and rule.newest_heard_ns is None
    assert not rule.answered(t)
    rule.on_estimate(2 * t, NO)                            # a "no estimate" jumps forward ...
    rule.on_estimate(10, NO)                               # ... and back: a reset too
    assert core.restarts == 2


def test_answered_stamps_are_forgotten_only_beyond_the_history():
    rule = AnswerRule(Core())
    for k in range(ANSWERED_HISTORY + 1):
        rule.on_joint_states(k * PERIOD, 0.0, 0.0)        # all cut: no estimator heard
    assert not rule.answered(0) and rule.answered(PERIOD)
    assert rule.answered(ANSWERED_HISTORY * PERIOD)


@pytest.mark.parametrize('seed', range(5))
def test_random_orders_answer_each_sample_at_most_once_and_lockstep_exactly_once(seed):
    # an independent statement of the rule's promise: whatever the order of the two messages
    # of a sample (joint state, the estimator's estimate or "no estimate"), each stamp is
    # answered at most once; in the lockstep order (joint state first) every sample is
    # answered, its own answer first
    rng = random.Random(seed)
    rule = AnswerRule(Core(), note=None)
    seen = []
    for k in range(400):
        t = k * PERIOD
        est = (rng.uniform(-0.1, 0.1), 0.0) if k >= 50 and rng.random() > 0.05 else NO
        events = [('js', t), ('est', t)]
        lockstep = rng.random() < 0.5
        if not lockstep:
            rng.shuffle(events)
        got = []
        for kind, st in events:
            if kind == 'js':
                got += rule.on_joint_states(st, rng.uniform(-1, 1), 0.0)
            else:
                got += rule.on_estimate(st, est)
        seen += [a.t_ns for a in got]
        if lockstep:
            assert got and got[0].t_ns in (t, t - PERIOD), (k, got)
            assert t in [a.t_ns for a in got], (k, got)
    assert len(seen) == len(set(seen)), 'a stamp was answered twice'
    assert len(seen) >= 390


def test_with_the_real_core_the_duty_is_the_cores_for_the_samples_inputs():
    robot = load_robot_params()
    ctrl = BalanceController(robot, mode='lqr', limits=SafetyLimits(arm_delay=0.0))
    ref = BalanceController(robot, mode='lqr', limits=SafetyLimits(arm_delay=0.0))
    rule = AnswerRule(ctrl)
    rule.on_joint_states(0, 0.0, 0.0)
    rule.on_estimate(0, NO)                                # the estimator is heard
    for k in range(1, 40):
        t = k * PERIOD
        theta, phi = 0.02 * math.sin(k / 5.0), 0.1 * k
        assert rule.on_joint_states(t, phi, 1.0) == []
        (a,) = rule.on_estimate(t, (theta, 0.0))
        want = ref.step(theta, 0.0, phi, 1.0, t * 1e-9)
        assert a.duty == want.duty and a.ready == ref.ready and a.reason == want.cut_reason
    assert a.duty != 0.0


def test_timeouts_are_checked():
    with pytest.raises(ValueError, match='pending_timeout'):
        AnswerRule(Core(), pending_timeout=0.0)
    with pytest.raises(ValueError, match='estimate_timeout'):
        AnswerRule(Core(), estimate_timeout=math.nan)
