"""The balance controller's answering rule: which sample each ``/wheel_pwm`` answers (no rclpy).

The node ``balance_controller`` and the batch path (``bb_bringup.batch``) both run this one
class around the core :class:`bb_control.controller.BalanceController`; the node only turns
messages into calls and the returned :class:`Answer` s into ``/wheel_pwm``. Stamps are integer
nanoseconds of sim time; ``wall`` arguments are monotonic wall-clock seconds.

Two inputs per sample t: the estimator's ``/imu/data`` of t -- it publishes one for every raw
sample, an estimate ``(theta, theta_dot)`` or "no estimate" (REP-145 covariance -1: start-up,
a dropped sample, re-initialisation) -- and the ``/joint_states`` of t. The rule:

- sample t is answered once, when both messages of t are there (whichever came first; a
  joint state newer than t, already there, stands in for a missing one of t);
- answered with the estimate if the message has one, else *without an estimate*: the newest
  estimate held while it is not older than ``input_timeout`` (a dropped sample), else [0, 0]
  (``no estimate`` while there never was one, ``stale estimate`` after);
- a joint state is answered without an estimate at once when the estimator is silent: none
  connected and nothing heard from it yet, or its newest message older than ``input_timeout``
  (one that died);
- stamps that jump back by more than :data:`RESET_JUMP_NS` (a sim reset, a replay) restart the
  rule and the core (:meth:`AnswerRule.restart`).

Fallbacks for a message that never comes (each stamp is still answered at most once):

- wall ``pending_timeout``: an estimator message whose joint state does not come (a lost
  ``/joint_states``) is answered with the newest joint state; an older one still waiting when
  a newer estimator message arrives is answered first, the same way;
- wall ``estimate_timeout``: a joint state waiting for the estimator's *first* message is
  answered without an estimate: the very first sample (the IMU only starts its clock on it, so
  the estimator has no raw sample of it), an estimator connected that never publishes. In
  lockstep sim time stands still while the sim waits, so the ``input_timeout`` test alone
  would never fire; ``estimate_timeout`` is below the sim's lockstep timeout. Once the
  estimator was heard, a joint state waits for its message as long as it takes: a lost one
  leaves the sample to the sim's lockstep timeout (counted there), so a slow estimator on a
  loaded machine never changes a lockstep run's answers unseen;
- sim time (the watchdog, :meth:`AnswerRule.on_sim_time`): [0, 0] when the newest estimate is
  older than ``input_timeout`` and neither a joint state came nor a command was sent for
  ``input_timeout``: while joint states flow their answers are the cut, and no extra message
  can be taken by a lockstep sim as the answer to a later sample.

An estimator message of a stamp already answered (a lagging estimator) is not answered again,
but it counts as heard and its estimate as the newest, so the next joint state waits for its
own message and a lockstep graph falls back in step.
"""

from __future__ import annotations

import collections
import math
from typing import Callable, NamedTuple

RESET_JUMP_NS = 1_000_000_000      # a stamp this much older than the newest = sim reset
JOINT_HISTORY = 64                 # joint states kept by stamp
ANSWERED_HISTORY = 256             # answered stamps kept
DEFAULT_PENDING_TIMEOUT = 0.02     # s, wall clock
DEFAULT_ESTIMATE_TIMEOUT = 0.5     # s, wall clock (below the sim's lockstep_timeout, 1 s)


class Answer(NamedTuple):
    """One command to publish (immutable; a named tuple: made once per sample, cheaply).

    ``t_ns`` the sample stamp it answers (None: the watchdog's cut, which answers no sample);
    ``duty`` for both wheels, in [-1, 1]; ``cut`` whether the motors are off for a reason;
    ``ready`` and ``reason`` the core's readiness and cut reason right after it (what the
    node's ``~/ready`` says as of ``t_ns``).
    """

    t_ns: int | None
    duty: float
    cut: bool
    ready: bool
    reason: str | None


def _no_note(kind: str, text: str) -> None:
    pass


class AnswerRule:
    """The answering state of one controller (see the module docstring for the rule).

    Parameters
    ----------
    core : BalanceController
        Stepped with ``step(theta, theta_dot, phi, phi_dot, t)`` and cut with ``cut(reason)``;
        its ``limits.input_timeout`` [s] is read at every use (it may change at run time).
    pending_timeout, estimate_timeout : float
        Wall seconds (see the rule).
    note : callable, optional
        ``note(kind, text)`` for what a node logs: kind ``'reset'`` (stamps jumped back) or
        ``'stale'`` (the watchdog's first cut).

    Every ``on_*`` method returns the answers to publish now, in order (a list, often empty).
    """

    def __init__(self, core, pending_timeout: float = DEFAULT_PENDING_TIMEOUT,
                 estimate_timeout: float = DEFAULT_ESTIMATE_TIMEOUT,
                 note: Callable[[str, str], None] | None = None):
        for name, value in (('pending_timeout', pending_timeout),
                            ('estimate_timeout', estimate_timeout)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0 s, got {value!r}')
        self.core = core
        self.pending_timeout = float(pending_timeout)
        self.estimate_timeout = float(estimate_timeout)
        self._note = note or _no_note
        self.counters = collections.Counter()
        self._clear()

    def restart(self) -> None:
        """Back to the state at start: nothing answered, no input, the core restarted."""
        self._clear()
        self.core.restart()

    def _clear(self) -> None:
        self._answered = collections.deque(maxlen=ANSWERED_HISTORY)   # in order, for expiry
        self._answered_set: set[int] = set()
        self._joints = collections.OrderedDict()       # stamp ns -> (phi, phi_dot)
        self.newest_js_ns: int | None = None
        self.newest_heard_ns: int | None = None        # the estimator's newest message
        self.newest_est_ns: int | None = None          # ... and its newest estimate
        self._newest_est: tuple | None = None          # (theta, theta_dot) of the newest
        self._pending: tuple | None = None             # (stamp ns, estimate or None, wall)
        self._waiting: tuple | None = None             # (stamp ns, wall): a joint state
        self._last_sent_ns: int | None = None          # sim time of the last command sent
        self._watchdog_cut = False

    def answered(self, t_ns: int) -> bool:
        """Whether sample ``t_ns`` was answered (among the newest :data:`ANSWERED_HISTORY`)."""
        return t_ns in self._answered_set

    # ------------------------------------------------------------------ inputs
    def on_estimate(self, t_ns: int, estimate: tuple[float, float] | None,
                    wall: float = 0.0) -> list[Answer]:
        """The estimator's message of sample ``t_ns``: ``estimate = (theta [rad], theta_dot
        [rad/s])``, or None for "no estimate" (REP-145 covariance -1)."""
        self._check_jump(t_ns)
        if self.newest_heard_ns is None or t_ns > self.newest_heard_ns:
            self.newest_heard_ns = t_ns
        # Noted even when its stamp was already answered (the estimator lagged): the next
        # joint state then waits for its own message, and a lockstep graph falls back in step.
        if estimate is not None and (self.newest_est_ns is None or t_ns > self.newest_est_ns):
            self.newest_est_ns = t_ns
            self._newest_est = (float(estimate[0]), float(estimate[1]))
        if t_ns in self._answered_set:
            self.counters['duplicates'] += 1
            return []
        out = []
        if self._pending is not None:          # an older one still waits: answer it now
            out.append(self._answer_pending(use_newest=True))
        if self.newest_js_ns is not None and self.newest_js_ns >= t_ns:
            out.append(self._answer(t_ns, estimate,
                                    self._joints.get(t_ns, self._joints[self.newest_js_ns])))
        else:
            self._pending = (t_ns, estimate, wall)
        return out

    def on_joint_states(self, t_ns: int, phi: float, phi_dot: float, wall: float = 0.0,
                        estimator_connected: bool = False) -> list[Answer]:
        """The mean wheel angle [rad] and speed [rad/s] of sample ``t_ns``.

        ``estimator_connected``: an estimator publishes ``/imu/data`` (matched), so that a
        joint state waits for its message even before the first one was heard.
        """
        self._check_jump(t_ns)
        self._joints[t_ns] = (phi, phi_dot)
        while len(self._joints) > JOINT_HISTORY:
            self._joints.popitem(last=False)
        if self.newest_js_ns is None or t_ns > self.newest_js_ns:
            self.newest_js_ns = t_ns
        if self._pending is not None and self._pending[0] <= t_ns:
            return [self._answer_pending(use_newest=False)]
        if t_ns in self._answered_set:
            return []
        heard = self.newest_heard_ns
        if (heard is None and not estimator_connected) or \
                (heard is not None and t_ns - heard > self._timeout_ns()):
            return [self._answer(t_ns, None, (phi, phi_dot))]     # the estimator is silent
        if heard is None:
            self._waiting = (t_ns, wall)     # waits for the estimator's first message
        return []

    def waits(self) -> bool:
        """Whether an input waits on a wall timeout: only then has :meth:`on_wall_time`
        anything to do."""
        return self._pending is not None or self._waiting is not None

    def on_wall_time(self, wall: float) -> list[Answer]:
        """The wall timeouts as of ``wall`` [s] (a node calls it every few ms)."""
        out = []
        if self._waiting is not None and wall - self._waiting[1] > self.estimate_timeout:
            t_ns = self._waiting[0]
            self._waiting = None
            self.counters['estimate_timeouts'] += 1
            out.append(self._answer(t_ns, None, self._joints.get(t_ns, (math.nan, math.nan))))
        if self._pending is not None and wall - self._pending[2] > self.pending_timeout:
            self.counters['pending_timeouts'] += 1
            out.append(self._answer_pending(use_newest=True))
        return out

    def on_sim_time(self, now_ns: int) -> Answer | None:
        """The watchdog at sim time ``now_ns``: a cut to send, or None."""
        if self.newest_est_ns is None:
            return None        # before the first estimate the joint-state answers cover it
        timeout_ns = self._timeout_ns()
        if now_ns - self.newest_est_ns <= timeout_ns:
            return None
        if self.newest_js_ns is not None and now_ns - self.newest_js_ns <= timeout_ns:
            return None
        if self._last_sent_ns is not None and now_ns - self._last_sent_ns <= timeout_ns:
            return None
        if not self._watchdog_cut:
            self._note('stale', f'motors cut: stale estimate (newest estimate '
                                f'{(now_ns - self.newest_est_ns) * 1e-9:.3f} s old)')
        res = self.core.cut('stale estimate')
        self._watchdog_cut = True
        self.counters['watchdog_cuts'] += 1
        return Answer(None, 0.0, True, self.core.ready, res.cut_reason)

    def sent(self, now_ns: int) -> None:
        """A command was published at sim time ``now_ns`` (the node's clock), for the watchdog."""
        self._last_sent_ns = now_ns

    # ------------------------------------------------------------------ answers
    def _timeout_ns(self) -> float:
        return self.core.limits.input_timeout * 1e9 + 1      # 1 ns: float stamps

    def _check_jump(self, t_ns: int) -> None:
        newest, js = self.newest_heard_ns, self.newest_js_ns     # the newer of the two known
        if newest is None or (js is not None and js > newest):
            newest = js
        if newest is not None and newest >= 0 and t_ns < newest - RESET_JUMP_NS:
            self._note('reset', 'sample stamps jumped back in time: sim reset, restarting')
            self.counters['resets'] += 1
            self.restart()

    def _mark_answered(self, t_ns: int) -> None:
        if len(self._answered) == self._answered.maxlen:
            self._answered_set.discard(self._answered[0])
        self._answered.append(t_ns)
        self._answered_set.add(t_ns)
        if self._waiting is not None and self._waiting[0] <= t_ns:
            self._waiting = None         # answered, or older than an answered sample

    def _answer_pending(self, use_newest: bool) -> Answer:
        t_ns, estimate, _ = self._pending
        self._pending = None
        if t_ns in self._joints:
            joint = self._joints[t_ns]
        elif self.newest_js_ns is not None and (use_newest or self.newest_js_ns >= t_ns):
            joint = self._joints[self.newest_js_ns]
        else:
            joint = (math.nan, math.nan)            # never any joint state: the core cuts
        return self._answer(t_ns, estimate, joint)

    def _answer(self, t_ns: int, estimate: tuple | None, joint: tuple) -> Answer:
        """Answer sample ``t_ns`` with ``estimate``, or without one (None): the newest estimate
        held while it is fresh (a dropped sample), else the motors cut."""
        if estimate is None and self._newest_est is not None and \
                t_ns - self.newest_est_ns <= self._timeout_ns():
            estimate = self._newest_est
            self.counters['held_estimate'] += 1
        if estimate is None:
            reason = 'no estimate' if self.newest_est_ns is None else 'stale estimate'
            res = self.core.cut(reason)
            self._mark_answered(t_ns)
            self.counters['zero_' + reason.replace(' ', '_')] += 1
            return Answer(t_ns, 0.0, True, self.core.ready, res.cut_reason)
        res = self.core.step(estimate[0], estimate[1], joint[0], joint[1], t_ns * 1e-9)
        self._mark_answered(t_ns)
        self._watchdog_cut = False
        self.counters['answered'] += 1
        return Answer(t_ns, float(res.duty), res.cut_reason is not None, self.core.ready,
                      res.cut_reason)
