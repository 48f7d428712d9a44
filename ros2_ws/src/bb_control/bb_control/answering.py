"""The balance controller's answering rule: which sample each ``/wheel_pwm`` answers (no rclpy).

The node ``balance_controller`` and the batch path (``bb_bringup.batch``) both run this one
class around the core :class:`bb_control.controller.BalanceController`; the node only turns
messages into calls and the returned :class:`Answer` s into ``/wheel_pwm``. Stamps are integer
nanoseconds of sim time; ``wall`` arguments are monotonic wall-clock seconds (only the two
wall timeouts use them).

The rule (each sample stamp is answered at most once, so a lockstep graph is deterministic):

- an estimate of stamp t (``/imu/data``): noted as the newest estimate (even when t was
  answered already); ignored if t was answered. An older estimate still pending is answered
  first (with the newest joint state). If a joint state with stamp >= t is there, t is
  computed with the joint state of t (or the newest) and answered; else t is pending;
- a joint state of stamp t (``/joint_states``): a pending estimate with stamp <= t is computed
  and answered now. Else, if t is not answered yet, it is answered *without an estimate* when
  the newest estimate is older than ``input_timeout``, when the estimator said it skipped t,
  or when no estimate ever came and no estimator that reports skips is connected; with no
  estimate ever and such an estimator connected, t waits for the estimator's word (at most
  ``skip_timeout`` wall seconds);
- the estimator's word that it skipped t (``/tilt_estimator/skipped``): if the joint state of
  t is there and t not answered, t is answered without an estimate;
- answered without an estimate: with the newest estimate held while it is not older than
  ``input_timeout`` (a dropped sample), else [0, 0] (``no estimate`` / ``stale estimate``);
- wall time: a pending estimate older than ``pending_timeout`` is computed with the newest
  joint state; a joint state that waited ``skip_timeout`` for the estimator's word is answered
  without an estimate;
- sim time (the watchdog): [0, 0] when the newest estimate is older than ``input_timeout``
  and neither a joint state came nor a command was sent for ``input_timeout``: while joint
  states flow their answers are the cut, and no extra message can be taken by a lockstep sim
  as the answer to a later sample.

A stamp earlier than the newest one by more than :data:`RESET_JUMP_NS` (a sim restarted from
0, a replay) restarts the rule and the core, as :meth:`AnswerRule.restart` does.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Callable

RESET_JUMP_NS = 1_000_000_000      # a stamp this much older than the newest = sim reset
JOINT_HISTORY = 64                 # joint states kept by stamp
SKIP_HISTORY = 64                  # skipped stamps kept
ANSWERED_HISTORY = 256             # answered stamps kept
DEFAULT_PENDING_TIMEOUT = 0.02     # s, wall clock
DEFAULT_SKIP_TIMEOUT = 0.5         # s, wall clock


@dataclasses.dataclass(frozen=True)
class Answer:
    """One command to publish.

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
    pending_timeout, skip_timeout : float
        Wall seconds (see the rule).
    note : callable, optional
        ``note(kind, text)`` for what a node logs: kind ``'reset'`` (stamps jumped back) or
        ``'stale'`` (the watchdog's first cut).

    Every ``on_*`` method returns the answers to publish now, in order (a list, often empty).
    """

    def __init__(self, core, pending_timeout: float = DEFAULT_PENDING_TIMEOUT,
                 skip_timeout: float = DEFAULT_SKIP_TIMEOUT,
                 note: Callable[[str, str], None] | None = None):
        for name, value in (('pending_timeout', pending_timeout),
                            ('skip_timeout', skip_timeout)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0 s, got {value!r}')
        self.core = core
        self.pending_timeout = float(pending_timeout)
        self.skip_timeout = float(skip_timeout)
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
        self._skipped = collections.OrderedDict()      # stamp ns -> why
        self.newest_js_ns: int | None = None
        self.newest_est_ns: int | None = None
        self._newest_est: tuple | None = None          # (theta, theta_dot) of the newest
        self._pending: tuple | None = None             # (stamp ns, theta, theta_dot, wall)
        self._blind: tuple | None = None               # (stamp ns, wall): waits for the word
        self._last_sent_ns: int | None = None          # sim time of the last command sent
        self._watchdog_cut = False

    def answered(self, t_ns: int) -> bool:
        """Whether sample ``t_ns`` was answered (among the newest :data:`ANSWERED_HISTORY`)."""
        return t_ns in self._answered_set

    # ------------------------------------------------------------------ inputs
    def on_estimate(self, t_ns: int, theta: float, theta_dot: float,
                    wall: float = 0.0) -> list[Answer]:
        """The estimate ``(theta [rad], theta_dot [rad/s])`` of sample ``t_ns``."""
        self._check_jump(t_ns)
        # The estimate exists even when its stamp was already answered (by a zero while the
        # estimator lagged): noted for the staleness test, so that the next joint state waits
        # for its estimate again and a lockstep graph falls back in step.
        if self.newest_est_ns is None or t_ns > self.newest_est_ns:
            self.newest_est_ns = t_ns
            self._newest_est = (theta, theta_dot)
        if t_ns in self._answered_set:
            self.counters['duplicates'] += 1
            return []
        out = []
        if self._pending is not None:          # an older one still waits: answer it now
            out.append(self._answer_pending(use_newest=True))
        if self.newest_js_ns is not None and self.newest_js_ns >= t_ns:
            phi, phi_dot = self._joints.get(t_ns, self._joints[self.newest_js_ns])
            out.append(self._compute(t_ns, theta, theta_dot, phi, phi_dot))
        else:
            self._pending = (t_ns, theta, theta_dot, wall)
        return out

    def on_joint_states(self, t_ns: int, phi: float, phi_dot: float, wall: float = 0.0,
                        reports_skips: bool = False) -> list[Answer]:
        """The mean wheel angle [rad] and speed [rad/s] of sample ``t_ns``.

        ``reports_skips``: an estimator that says which samples it skips is connected.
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
        stale = (self.newest_est_ns is not None
                 and t_ns - self.newest_est_ns > self._timeout_ns())
        if stale or t_ns in self._skipped or (self.newest_est_ns is None and not reports_skips):
            return [self._answer_without_estimate(t_ns)]
        if self.newest_est_ns is None:
            self._blind = (t_ns, wall)     # waits for the estimator's word (or skip_timeout)
        # else: the estimate of this stamp, or the word that it was skipped, is on its way
        return []

    def on_skipped(self, t_ns: int, why: str = '') -> list[Answer]:
        """The estimator's word: it will publish no estimate of sample ``t_ns`` (``why``)."""
        self._check_jump(t_ns)
        self.counters['skipped'] += 1
        self._skipped[t_ns] = why
        while len(self._skipped) > SKIP_HISTORY:
            self._skipped.popitem(last=False)
        if t_ns in self._joints and t_ns not in self._answered_set:
            return [self._answer_without_estimate(t_ns)]
        return []

    def on_wall_time(self, wall: float) -> list[Answer]:
        """The wall timeouts as of ``wall`` [s] (a node calls it every few ms)."""
        out = []
        if self._blind is not None and wall - self._blind[1] > self.skip_timeout:
            t_ns = self._blind[0]
            self._blind = None
            if t_ns not in self._answered_set and self.newest_est_ns is None:
                # the estimator never heard this sample (the IMU's first one, or a link still
                # connecting): answered, counted
                self.counters['skip_timeouts'] += 1
                out.append(self._answer_without_estimate(t_ns))
        if self._pending is not None and wall - self._pending[3] > self.pending_timeout:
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
        newest = max(v for v in (self.newest_est_ns, self.newest_js_ns, -1) if v is not None)
        if newest >= 0 and t_ns < newest - RESET_JUMP_NS:
            self._note('reset', 'sample stamps jumped back in time: sim reset, restarting')
            self.counters['resets'] += 1
            self.restart()

    def _mark_answered(self, t_ns: int) -> None:
        if len(self._answered) == self._answered.maxlen:
            self._answered_set.discard(self._answered[0])
        self._answered.append(t_ns)
        self._answered_set.add(t_ns)

    def _compute(self, t_ns, theta, theta_dot, phi, phi_dot) -> Answer:
        res = self.core.step(theta, theta_dot, phi, phi_dot, t_ns * 1e-9)
        self._mark_answered(t_ns)
        self._watchdog_cut = False
        self.counters['answered'] += 1
        return Answer(t_ns, float(res.duty), res.cut_reason is not None, self.core.ready,
                      res.cut_reason)

    def _answer_pending(self, use_newest: bool) -> Answer:
        t_ns, theta, theta_dot, _ = self._pending
        self._pending = None
        if t_ns in self._joints:
            phi, phi_dot = self._joints[t_ns]
        elif self.newest_js_ns is not None and (use_newest or self.newest_js_ns >= t_ns):
            phi, phi_dot = self._joints[self.newest_js_ns]
        else:
            phi, phi_dot = math.nan, math.nan       # never any joint state: the core cuts
        return self._compute(t_ns, theta, theta_dot, phi, phi_dot)

    def _answer_without_estimate(self, t_ns: int) -> Answer:
        """Answer stamp t, for which no estimate will come: the newest estimate held while it
        is fresh (a dropped sample), else the motors cut."""
        if self._newest_est is not None and t_ns - self.newest_est_ns <= self._timeout_ns():
            phi, phi_dot = self._joints[t_ns]
            self.counters['held_estimate'] += 1
            return self._compute(t_ns, *self._newest_est, phi, phi_dot)
        reason = 'no estimate' if self.newest_est_ns is None else 'stale estimate'
        res = self.core.cut(reason)
        self._mark_answered(t_ns)
        self.counters['zero_' + reason.replace(' ', '_')] += 1
        return Answer(t_ns, 0.0, True, self.core.ready, res.cut_reason)
