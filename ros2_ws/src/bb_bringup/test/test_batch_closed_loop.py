"""Closed loop on the batch path (bb_bringup.batch: the graph's cores in lockstep, bit-identical to
the node graph): the issue's figures with every node's default parameters.

From 0.15 rad (held until the release at 0.3 s), 30 s sim time, the report's Kalman filter:
LQR within 2 deg of upright 1.5 s after the release and RMS tilt under 0.5 deg over the last
20 s; PID up and within 3 deg 3 s after the release; LQR -> PID -> LQR at 10 s and 20 s with
no duty jump above 0.05 at the switches; a duty that does not chatter between the limits.
About 2 s of CPU per run.
"""

import math

import numpy as np
import pytest

from bb_bringup import batch

RELEASE = 0.3
DURATION = 30.0
CHATTER_MAX = 0.02     # mean |duty step| over the last 20 s (encoder speed gave 0.65)


def figures(r):
    t = r.t
    tilt = np.degrees(np.abs(r.tilt))
    last = t >= t[-1] - 20.0
    duty = r.duty[last]
    return dict(
        fell=r.fell, fall_time=r.fall_time,
        max_after_1_5=float(np.max(tilt[t >= RELEASE + 1.5])),
        max_after_3=float(np.max(tilt[t >= RELEASE + 3.0])),
        rms_last_20=float(np.sqrt(np.mean(np.square(tilt[last])))),
        chatter=float(np.mean(np.abs(np.diff(duty)))), duty_std=float(np.std(duty)),
        duration=float(t[-1] + (t[1] - t[0])))


def fmt(f):
    return ', '.join(f'{k} {v:.3f}' if isinstance(v, float) else f'{k} {v}' for k, v in f.items())


@pytest.mark.parametrize('controller', ['lqr', 'pid'])
def test_balances_from_0_15_rad_with_the_kalman_filter(controller):
    r = batch.run(batch.BatchConfig(duration=DURATION, initial_tilt=0.15, controller=controller,
                                    estimator='kalman'))
    f = figures(r)
    assert not f['fell'] and f['duration'] >= DURATION - 1e-9, f'{controller}: {fmt(f)}'
    if controller == 'lqr':
        assert f['max_after_1_5'] < 2.0, f'lqr: not within 2 deg 1.5 s after release: {fmt(f)}'
        assert f['rms_last_20'] < 0.5, f'lqr: RMS tilt over the last 20 s: {fmt(f)}'
    else:
        assert f['max_after_3'] < 3.0, f'pid: not within 3 deg 3 s after release: {fmt(f)}'
    assert f['chatter'] < CHATTER_MAX, f'{controller}: duty chatters: {fmt(f)}'


def test_lqr_pid_lqr_switching_is_bumpless_and_keeps_it_up():
    switches = [(10.0, 'pid'), (20.0, 'lqr')]
    graph = batch.BatchGraph(batch.BatchConfig(duration=DURATION, initial_tilt=0.15,
                                               controller='lqr', estimator='kalman'))
    ctrl = graph.controller
    step = ctrl.step
    pending = list(switches)
    done = []

    def switching_step(theta, theta_dot, phi, phi_dot, t):
        # as the node's parameter callback does: set_mode between two samples
        while pending and t >= pending[0][0] - 1e-9:
            ctrl.set_mode(pending.pop(0)[1])
            done.append(t)
        return step(theta, theta_dot, phi, phi_dot, t)

    ctrl.step = switching_step
    try:
        r = graph.run()
    finally:
        graph.close()
    f = figures(r)
    assert len(done) == 2 and ctrl.mode == 'lqr', (done, ctrl.mode)
    assert not f['fell'], f'fell with switching: {fmt(f)}'
    for t_switch in done:
        k = int(np.argmin(np.abs(r.t - t_switch)))
        jump = abs(r.duty[k] - r.duty[k - 1])
        assert jump < 0.05, (f'duty jump {jump:.4f} at the switch at {t_switch:.3f} s '
                             f'(duty {r.duty[k - 2:k + 2]})')
        after = np.max(np.abs(np.diff(r.duty[k - 1:k + 40])))
        assert after < 0.05, f'duty step {after:.4f} within 0.2 s after the switch at {t_switch}'
    assert f['rms_last_20'] < 0.5 and f['chatter'] < CHATTER_MAX, fmt(f)
    assert math.isfinite(f['duty_std'])


def test_arming_at_the_release_removes_the_kick_of_the_hold():
    """Released upright: a controller armed during the hold (arm_delay 0) winds its observer up
    against the held robot and kicks it at the release (measured: 5.6 deg within 0.3 s, duty
    -0.44 at the release); by default (arm_delay = release_time = 0.3 s) it arms when the sim
    lets go and stays within 1 deg. The kick is measured with the former observer
    (``command_gate`` inf): with its test of which command acted the controller armed during
    the hold falls (1.39 s; the held body's still rate tells it the commands did not act, and
    at the release it trusts the wrong voltage; docs/estimation.md, "The graph's default")."""
    peaks, duty_at_release, released = {}, {}, {}
    for arm_delay in (0.0, 0.3):
        gate = {'command_gate': math.inf} if arm_delay == 0.0 else {}
        r = batch.run(batch.BatchConfig(duration=2.0, initial_tilt=0.0,
                                        controller_params=dict(arm_delay=arm_delay, **gate)))
        assert not r.fell and r.released_at is not None and r.released_at > RELEASE
        released[arm_delay] = r.released_at
        peaks[arm_delay] = float(np.degrees(np.max(np.abs(r.tilt))))
        duty_at_release[arm_delay] = float(r.duty[int(round(r.released_at / 0.005))])
    msg = f'peak |tilt| [deg] {peaks}, duty at the release {duty_at_release}, {released}'
    assert released[0.0] == released[0.3], msg       # the release does not wait for arming
    assert peaks[0.3] < 1.0, msg
    assert peaks[0.0] > 3.0 and abs(duty_at_release[0.0]) > 0.2, msg   # the kick, as measured
    assert abs(duty_at_release[0.3]) < 0.1, msg
