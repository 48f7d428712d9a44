"""Balance controller core: closed loop on the nonlinear model, bumpless switch, safety."""

import math

import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_description import linear_model as model
from bb_control.controller import BalanceController, SafetyLimits, lqr_gain

PERIOD = 0.005


@pytest.fixture(scope='module')
def robot():
    return load_robot_params()


def measurements(state, robot):
    """What the sensors give for the true state: theta, theta_dot, phi, phi_dot (relative)."""
    x, xd, th, thd = state
    r = robot.wheel_radius
    return th, thd, x / r - th, xd / r - thd


def closed_loop(ctrl, robot, theta0=0.15, t_end=4.0, switches=(), substeps=5):
    """Simulate ctrl on the nonlinear model (RK4, ZOH at PERIOD). Returns arrays t, theta, duty."""
    s = np.array([0.0, 0.0, theta0, 0.0])
    ts, ths, duties = [], [], []
    pending = dict(switches)
    for k in range(int(round(t_end / PERIOD))):
        t = k * PERIOD
        for ts_switch in list(pending):
            if t >= ts_switch:
                ctrl.set_mode(pending.pop(ts_switch), state=[s[0], s[1], s[2], s[3]])
        res = ctrl.step(*measurements(s, robot), t)
        for _ in range(substeps):
            s = model.rk4_step(s, res.duty * robot.supply_voltage, PERIOD / substeps, robot)
        ts.append(t)
        ths.append(s[2])
        duties.append(res.duty)
    return np.array(ts), np.array(ths), np.array(duties), s


def test_gains_come_from_the_model(robot):
    ctrl = BalanceController(robot)
    assert np.allclose(ctrl.K, lqr_gain(robot))
    heavier = BalanceController(robot.replace(body_mass=1.5, body_inertia=5.8e-3))
    assert not np.allclose(heavier.K, ctrl.K)


def test_lqr_balances_the_nonlinear_model_from_0_15_rad(robot):
    ctrl = BalanceController(robot, mode='lqr')
    t, th, duty, s = closed_loop(ctrl, robot, t_end=5.0)
    after = np.degrees(np.max(np.abs(th[t >= 1.5])))
    assert after < 2.0, f'LQR: max |tilt| after 1.5 s = {after:.3f} deg'
    assert np.max(np.abs(duty)) <= 1.0
    assert abs(s[0]) < 0.1, f'LQR: final travel {s[0]:.3f} m'


def test_pid_balances_the_nonlinear_model_from_0_15_rad(robot):
    ctrl = BalanceController(robot, mode='pid')
    t, th, duty, s = closed_loop(ctrl, robot, t_end=8.0)
    after = np.degrees(np.max(np.abs(th[t >= 3.0])))
    assert after < 3.0, f'PID: max |tilt| after 3 s = {after:.3f} deg'
    assert abs(s[0]) < 0.3 and abs(s[1]) < 0.05, f'PID: final state {s}'


def test_pid_without_outer_loop_runs_away(robot):
    """The reason the outer loop is on by default (docs/control.md)."""
    ctrl = BalanceController(robot, mode='pid', pid_gains=dict(k_x=0.0, k_v=0.0))
    t, th, duty, s = closed_loop(ctrl, robot, t_end=3.0)
    assert ctrl.fallen or np.max(np.abs(th)) > 0.5, f'max tilt {np.max(np.abs(th)):.3f} rad'


@pytest.mark.parametrize('first,second', [('lqr', 'pid'), ('pid', 'lqr')])
def test_switch_is_bumpless(robot, first, second):
    ctrl = BalanceController(robot, mode=first)
    # switch early, while the controller still works hard (tilt and duty large)
    t, th, duty, s = closed_loop(ctrl, robot, theta0=0.15, t_end=3.0,
                                 switches={0.05: second, 1.0: first, 1.5: second})
    assert ctrl.mode == second
    jumps = np.abs(np.diff(duty))
    for ts in (0.05, 1.0, 1.5):
        k = int(round(ts / PERIOD))
        jump = abs(duty[k] - duty[k - 1])
        assert jump < 0.05, f'{first}->{second}: duty jump {jump:.4f} at the switch at {ts} s'
    assert np.max(np.abs(th[t >= 2.5])) < math.radians(3)
    # and the blend itself never jumps either
    assert np.max(jumps[int(0.3 / PERIOD):]) < 0.05, np.max(jumps[int(0.3 / PERIOD):])


def test_switch_without_blend_would_jump(robot):
    """The test above can fail: with no blend (LQR has no state) the switch jumps."""
    ctrl = BalanceController(robot, mode='pid', blend_time=0.0)
    t, th, duty, s = closed_loop(ctrl, robot, t_end=0.3, switches={0.05: 'lqr'})
    k = int(round(0.05 / PERIOD))
    assert abs(duty[k] - duty[k - 1]) > 0.05, (duty[k - 1], duty[k])


def test_fall_cuts_and_rearm_needs_upright(robot):
    ctrl = BalanceController(robot, mode='pid')
    r = ctrl.step(0.1, 0.0, 0.0, 0.0, 0.0)
    assert ctrl.armed and r.cut_reason is None and r.duty != 0
    ctrl.pid.integral = 0.1
    r = ctrl.step(0.8, 0.0, 0.0, 0.0, 0.005)
    assert r.duty == 0.0 and r.cut_reason == 'fallen' and ctrl.fallen and not ctrl.armed
    assert ctrl.pid.integral == 0.0, 'integrator reset at the fall'
    for th in (0.5, 0.2, 0.176):             # between rearm and fall: still off
        r = ctrl.step(th, 0.0, 0.0, 0.0, 0.01)
        assert r.duty == 0.0 and r.cut_reason == 'fallen', (th, r)
    r = ctrl.step(0.17, 0.0, 0.0, 0.0, 0.015)
    assert ctrl.armed and not ctrl.fallen and r.cut_reason is None and r.duty > 0
    st = ctrl.status()
    assert st['counters']['falls'] == 1 and st['counters']['rearms'] == 1
    assert st['last_cut_reason'] == 'fallen'


def test_not_armed_until_upright_at_start(robot):
    ctrl = BalanceController(robot)
    r = ctrl.step(0.3, 0.0, 0.0, 0.0, 0.0)
    assert r.duty == 0.0 and r.cut_reason == 'not armed'
    assert ctrl.step(0.1, 0.0, 0.0, 0.0, 0.005).duty != 0.0


def test_arm_time_keeps_the_motors_off_until_then(robot):
    ctrl = BalanceController(robot, limits=SafetyLimits(arm_time=0.3))
    for k in range(60):                          # 0 .. 0.295 s, upright and leaning
        r = ctrl.step(0.05, 0.1, 0.0, 0.0, 0.005 * k)
        assert r.duty == 0.0 and r.cut_reason == 'waiting for arm_time' and not ctrl.armed, k
    assert ctrl.observer.offsets == BalanceController(robot).observer.offsets, 'observer ran'
    r = ctrl.step(0.05, 0.1, 0.0, 0.0, 0.3)
    assert ctrl.armed and r.cut_reason is None and r.duty > 0.0
    # the same first answer as a controller that arms at its first sample
    fresh = BalanceController(robot)
    assert fresh.step(0.05, 0.1, 0.0, 0.0, 0.3).duty == r.duty
    ctrl.restart()                               # a sim reset: sim time starts again at 0
    assert ctrl.step(0.05, 0.1, 0.0, 0.0, 0.0).cut_reason == 'waiting for arm_time'
    # a fall before arm_time is still a fall
    ctrl = BalanceController(robot, limits=SafetyLimits(arm_time=0.3))
    assert ctrl.step(1.0, 0.0, 0.0, 0.0, 0.1).cut_reason == 'fallen'


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_input_cuts(robot, bad):
    ctrl = BalanceController(robot)
    ctrl.step(0.1, 0.0, 0.0, 0.0, 0.0)
    for i, args in enumerate([(bad, 0, 0, 0), (0, bad, 0, 0), (0, 0, bad, 0), (0, 0, 0, bad)]):
        r = ctrl.step(*args, 0.005 * (i + 1))
        assert r.duty == 0.0 and r.cut_reason == 'non-finite input', (args, r)
    assert ctrl.step(0.1, 0.0, 0.0, 0.0, 0.05).duty != 0.0


def test_stale_estimate(robot):
    ctrl = BalanceController(robot)
    assert ctrl.check_timeout(0.0) == 'no estimate'
    ctrl.step(0.1, 0.0, 0.0, 0.0, 1.0)
    assert ctrl.check_timeout(1.05) is None
    assert ctrl.check_timeout(1.0501) == 'stale estimate'
    r = ctrl.cut('stale estimate')
    assert r.duty == 0.0 and ctrl.status()['last_cut_reason'] == 'stale estimate'


def test_duty_clamped_and_saturation_flag(robot):
    ctrl = BalanceController(robot)
    r = ctrl.step(0.17, 5.0, 0.0, 0.0, 0.0)
    assert r.duty == 1.0 and r.saturated and ctrl.status()['saturated']
    ctrl = BalanceController(robot)
    r = ctrl.step(-0.17, -5.0, 0.0, 0.0, 0.0)
    assert r.duty == -1.0 and r.saturated


@pytest.mark.parametrize('kw,match', [
    (dict(fall_angle=0.1, rearm_angle=0.2), 'smaller'),
    (dict(input_timeout=-1.0), 'input_timeout'),
    (dict(fall_angle=math.nan), 'fall_angle'),
    (dict(arm_time=-0.1), 'arm_time must be a finite number >= 0'),
    (dict(arm_time=math.inf), 'arm_time'),
])
def test_bad_limits(kw, match):
    with pytest.raises(ValueError, match=match):
        SafetyLimits(**kw)


def test_bad_mode(robot):
    with pytest.raises(ValueError, match='mode'):
        BalanceController(robot, mode='pd')
    ctrl = BalanceController(robot)
    with pytest.raises(ValueError, match='mode'):
        ctrl.set_mode('LQR')
    assert ctrl.mode == 'lqr'


def closed_loop_encoders(ctrl, robot, t_end=4.0, window=10, counts_per_rev=562):
    """As closed_loop, but the wheel angle quantised to encoder ticks and the speed differenced
    over ``window`` samples (as the encoder node does). Returns t, theta, duty."""
    import collections
    tick = 2 * math.pi / counts_per_rev
    hist = collections.deque(maxlen=window + 1)
    s = np.array([0.0, 0.0, 0.15, 0.0])
    ths, duties = [], []
    for k in range(int(round(t_end / PERIOD))):
        th, thd, phi, _ = measurements(s, robot)
        phi_q = round(phi / tick) * tick
        hist.append(phi_q)
        phi_dot = (hist[-1] - hist[0]) / (PERIOD * (len(hist) - 1)) if len(hist) > 1 else 0.0
        res = ctrl.step(th, thd, phi_q, phi_dot, k * PERIOD)
        for _ in range(5):
            s = model.rk4_step(s, res.duty * robot.supply_voltage, PERIOD / 5, robot)
        ths.append(s[2])
        duties.append(res.duty)
    return np.arange(len(ths)) * PERIOD, np.array(ths), np.array(duties)


def test_observer_speed_stops_the_chatter_that_encoder_speed_causes(robot):
    """The encoders' 50 ms differenced speed in the LQR's large speed gain makes the duty
    chatter between the limits; the observer's speed does not."""
    t, th, duty = closed_loop_encoders(BalanceController(robot, speed_source='encoder'), robot)
    chatter = float(np.std(duty[t >= 2.0]))
    assert chatter > 0.5, f'encoder speed: duty std {chatter:.3f} (expected chatter)'
    t, th, duty = closed_loop_encoders(BalanceController(robot, speed_source='observer'), robot)
    calm = float(np.std(duty[t >= 2.0]))
    assert calm < 0.05, f'observer speed: duty std {calm:.3f}'
    assert np.max(np.abs(th[t >= 1.5])) < math.radians(2), np.degrees(np.max(np.abs(th[t >= 1.5])))
    ctrl = BalanceController(robot, mode='pid')
    t, th, duty = closed_loop_encoders(ctrl, robot, t_end=5.0)
    assert np.max(np.abs(th[t >= 3.0])) < math.radians(3) and np.std(duty[t >= 2.0]) < 0.05


def test_observer_tracks_the_true_speed(robot):
    from bb_control.observer import StateObserver
    lin = model.linearized_model(robot)
    obs = StateObserver(lin, PERIOD, robot.wheel_radius)
    s = np.array([0.0, 0.0, 0.0, 0.0])
    tick = 2 * math.pi / 562
    errors, speeds = [], []
    K = lqr_gain(robot)
    for k in range(400):
        u = 3.0 * math.sin(2 * math.pi * 1.5 * k * PERIOD) - float(K @ s)   # the true state
        phi = s[0] / robot.wheel_radius - s[2]
        x_meas = robot.wheel_radius * (round(phi / tick) * tick + s[2])
        est = obs.update(u_prev if k else 0.0, [x_meas, s[2], s[3]])
        errors.append(est[1] - s[1])
        speeds.append(s[1])
        u_prev = u
        for _ in range(5):
            s = model.rk4_step(s, u, PERIOD / 5, robot)
    rms = float(np.sqrt(np.mean(np.square(errors[100:]))))
    peak = float(np.max(np.abs(s)))
    assert rms < 0.005, f'speed error RMS {rms:.5f} m/s (speed RMS {np.std(speeds):.4f})'
    assert np.std(speeds) > 10 * rms, (rms, np.std(speeds))
    assert peak > 0.01, s   # the robot really moved
    with pytest.raises(ValueError, match='period'):
        StateObserver(lin, 0.0, robot.wheel_radius)
    with pytest.raises(ValueError, match='wheel_radius'):
        StateObserver(lin, PERIOD, -1.0)


def test_observer_removes_offsets_of_the_estimate(robot):
    """The tilt estimator's tilt and rate carry offsets after the release (docs/control.md);
    the observer recovers the true tilt from the model and the encoder angle."""
    from bb_control.observer import StateObserver
    lin = model.linearized_model(robot)
    obs = StateObserver(lin, PERIOD, robot.wheel_radius)
    K = lqr_gain(robot)
    s = np.array([0.0, 0.0, 0.05, 0.0])
    e_th, e_r = math.radians(3.0), 0.0
    tilt_err = []
    u = 0.0
    for k in range(600):
        if k == 100:
            e_r = 0.1                       # the estimator's rate offset appears ...
        e_th += e_r * PERIOD                # ... and its tilt integrates it
        if k == 200:
            e_r = 0.0
        est = obs.update(u, [s[0], s[2] + e_th, s[3] + e_r])
        tilt_err.append(est[2] - s[2])
        u = float(np.clip(-K @ est, -12.0, 12.0))
        for _ in range(5):
            s = model.rk4_step(s, u, PERIOD / 5, robot)
    err = np.degrees(np.abs(tilt_err))
    offset = math.degrees(e_th)
    assert offset > 3.5, offset
    assert np.max(err[-100:]) < 0.05, (
        f'observer tilt error {np.max(err[-100:]):.2f} deg with an estimator offset of '
        f'{offset:.2f} deg')


def _two_part_zoh(robot):
    """``step(s, v_old, v_new, a)``: the linear model over one period with ``v_old`` for the
    share ``a`` of it, then ``v_new`` (matrix exponentials of the continuous model: written
    apart from the observer's table)."""
    import scipy.linalg
    lin = model.linearized_model(robot)
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = lin.A, np.asarray(lin.B).reshape(4)

    def step(s, v_old, v_new, a):
        m0 = scipy.linalg.expm(aug * a * PERIOD)
        m1 = scipy.linalg.expm(aug * (1.0 - a) * PERIOD)
        s = m0[:4, :4] @ s + m0[:4, 4] * v_old
        return m1[:4, :4] @ s + m1[:4, 4] * v_new
    return lin, step


@pytest.mark.parametrize('dv, share, found', [
    (8.0, 1.0, 1.0), (8.0, 0.8, 0.8), (8.0, 0.6, 0.6), (4.0, 0.8, 0.8),
    (4.0, 0.2, 0.0),        # within the gate: taken as acting from the sample, as before
    (8.0, 0.0, 0.0)])
def test_observer_finds_the_share_of_the_period_a_command_acted_late(robot, dv, share, found):
    """A command that reaches the plant late in the period (the old voltage acting the share
    ``a``): the observer finds ``a`` from the rate when the miss is beyond its gate, and takes
    the old voltage as still acting when nothing arrived (a = 1)."""
    from bb_control.observer import StateObserver
    lin, step = _two_part_zoh(robot)
    obs = StateObserver(lin, PERIOD, robot.wheel_radius)
    s = np.zeros(4)
    for _ in range(30):                       # at rest, 0 V acting
        obs.estimate(0.0, s[0], s[2], s[3])
    s = step(s, 0.0, dv, share)
    est = obs.estimate(dv, s[0], s[2], s[3])
    assert obs.share == pytest.approx(found, abs=2e-3), obs.share
    assert obs.acting == (0.0 if found == 1.0 else dv)
    if found:                                 # the prediction was the plant's: no correction
        assert est == pytest.approx(list(s), abs=1e-6), (est, s)


def test_observer_does_not_take_commands_that_never_arrive(robot):
    """The plant at rest gets none of the commands (a stalled command path) after a kick of
    2 V: the former observer (gate off) and the LQR on it run away to the supply's bound
    within 10 periods; with the test the observer stays at rest and 0 V acting. (Steps below
    the gate, 0.55 V, are still taken as acting: the closed loop below is the practical case.)"""
    from bb_control.observer import StateObserver
    lin = model.linearized_model(robot)
    K = lqr_gain(robot)
    peaks = {}
    for gate in (math.inf, 0.1):
        obs = StateObserver(lin, PERIOD, robot.wheel_radius, command_gate=gate)
        obs.reset([0.0, 0.0, 0.0, 0.0])
        u, us = 0.0, []
        for k in range(60):
            est = obs.estimate(u, 0.0, 0.0, 0.0)       # the still robot's measurements
            u = float(np.clip(-K @ np.array(est) + (2.0 if k == 30 else 0.0), -12.0, 12.0))
            us.append(u)
        peaks[gate] = max(abs(v) for v in us[31:])       # after the kick
        if gate == 0.1:
            assert obs.acting == 0.0 and obs.counters['commands_not_acting'] >= 1
    assert peaks[math.inf] == 12.0, peaks
    assert peaks[0.1] < 0.1, peaks


def test_commands_that_stall_do_not_kick_the_robot(robot):
    """The nonlinear model whose command path stalls for 12 periods (60 ms, as measured live)
    every 0.5 s, then delivers the newest: the controller with the former observer winds
    itself up in each stall and kicks the robot; with the test it does not."""
    from bb_control.observer import StateObserver
    lin = model.linearized_model(robot)
    results = {}
    for gate in (math.inf, 0.1):
        ctrl = BalanceController(robot, mode='lqr')
        ctrl.observer = StateObserver(lin, PERIOD, robot.wheel_radius, command_gate=gate)
        s = np.array([0.0, 0.0, 0.05, 0.0])
        acting, ths, duties = 0.0, [], []
        for k in range(int(6.0 / PERIOD)):
            res = ctrl.step(*measurements(s, robot), k * PERIOD)
            if k < 200 or k % 100 >= 12:          # from 1 s on: stalled 12 periods in 100
                acting = res.duty
            for _ in range(5):
                s = model.rk4_step(s, acting * robot.supply_voltage, PERIOD / 5, robot)
            ths.append(s[2])
            duties.append(res.duty)
        th = np.degrees(np.abs(ths[200:]))
        results[gate] = (float(th.max()), float(np.max(np.abs(duties[200:]))))
    assert results[0.1][0] < 4.0, results           # measured 2.3 deg
    assert results[math.inf][0] > 45.0, results         # it falls


def test_an_old_voltage_is_not_taken_as_acting_for_ever(robot, monkeypatch):
    """3 V that the model does not know act for 50 ms (a skid, a bump): the rate misses the
    prediction beyond the gate for reasons other than the command, and an unbounded test keeps
    an old voltage as acting period after period while the observer's offsets run away, and the
    robot falls; bounded to ``MAX_NOT_ACTING`` periods it stays up."""
    from bb_control import observer as observer_mod
    lin = model.linearized_model(robot)
    results = {}
    for limit in (10 ** 9, observer_mod.MAX_NOT_ACTING):
        monkeypatch.setattr(observer_mod, 'MAX_NOT_ACTING', limit)
        ctrl = BalanceController(robot, mode='lqr')
        ctrl.observer = observer_mod.StateObserver(lin, PERIOD, robot.wheel_radius)
        s = np.array([0.0, 0.0, 0.05, 0.0])
        ths, run, longest = [], 0, 0
        for k in range(int(4.0 / PERIOD)):
            before = ctrl.observer.counters['commands_not_acting']
            res = ctrl.step(*measurements(s, robot), k * PERIOD)
            run = run + 1 if ctrl.observer.counters['commands_not_acting'] > before else 0
            longest = max(longest, run)
            v = res.duty * robot.supply_voltage + (3.0 if 200 <= k < 210 else 0.0)
            for _ in range(5):
                s = model.rk4_step(s, v, PERIOD / 5, robot)
            ths.append(abs(s[2]))
        results[limit] = (math.degrees(max(ths[200:])), longest,
                          ctrl.observer.counters['not_acting_limit'])
    unbounded, bounded = results[10 ** 9], results[observer_mod.MAX_NOT_ACTING]
    assert unbounded[0] > 45.0 and unbounded[1] > observer_mod.MAX_NOT_ACTING, results
    assert bounded[0] < 20.0, results                  # measured 11.1 deg
    assert bounded[1] <= observer_mod.MAX_NOT_ACTING and bounded[2] >= 1, results


def test_set_lqr_gain(robot):
    ctrl = BalanceController(robot)
    designed = ctrl.K
    seed = [1.0, 0.1129, -37.7177, -1.4959]
    ctrl.set_lqr_gain(seed)
    assert ctrl.K.tolist() == seed and ctrl.status()['lqr_gain_given']
    assert ctrl.lqr_gain_stable() == bool(np.all(np.abs(np.linalg.eigvals(
        model.linearized_model(robot).discretize(PERIOD)[0]
        - model.linearized_model(robot).discretize(PERIOD)[1] @ np.array([seed]))) < 1))
    ctrl.step(0.01, 0.0, 0.0, 0.0, 0.0)          # arms; speed_source observer
    r = ctrl.step(0.01, 0.0, 0.0, 0.0, PERIOD)
    x, x_dot, th, thd = ctrl._last_state
    assert r.voltage == pytest.approx(-float(np.dot(seed, [x - ctrl.x_ref, x_dot, th, thd])),
                                      rel=1e-9)
    for bad in ([1.0, 2.0, 3.0], [1.0, math.nan, 0.0, 0.0], 'abcd', 3.0, [True, 0, 0, 0]):
        with pytest.raises(ValueError, match='lqr gain'):
            ctrl.set_lqr_gain(bad)
        assert ctrl.K.tolist() == seed              # the running gain kept
    ctrl.set_lqr_weights([1.0, 1.0, 10.0, 1.0], 1.0)   # stored, the given gain still runs
    assert ctrl.K.tolist() == seed
    ctrl.set_lqr_gain([])
    assert not ctrl.lqr_gain_given
    assert not np.allclose(ctrl.K, designed)        # the new weights' design
    ctrl.set_lqr_weights([1.0, 1.0, 1.0, 1.0], 1.0)
    np.testing.assert_allclose(ctrl.K, designed)
    assert ctrl.lqr_gain_stable()


def test_ready_means_valid_inputs_and_not_fallen():
    c = BalanceController(load_robot_params(), mode='lqr')
    assert not c.ready                               # nothing received yet
    c.cut('no estimate')
    assert not c.ready
    c.step(0.3, 0.0, 0.0, 0.0, 1.0)                  # beyond rearm_angle: not armed, but ready
    assert c.ready and not c.armed
    c.step(0.0, 0.0, 0.0, 0.0, 1.005)
    assert c.ready and c.armed
    c.step(float('nan'), 0.0, 0.0, 0.0, 1.01)
    assert not c.ready
    c.step(0.0, 0.0, 0.0, 0.0, 1.015)
    c.cut('stale estimate')
    assert not c.ready
    c.step(1.0, 0.0, 0.0, 0.0, 1.02)                 # fallen
    assert not c.ready


def test_arm_delay_counts_from_when_it_last_became_ready():
    """As the sim's release: a controller that loses its input before it armed waits again."""
    c = BalanceController(load_robot_params(), mode='lqr',
                          limits=SafetyLimits(arm_delay=0.3))
    t = 1.0
    assert c.step(0.05, 0.0, 0.0, 0.0, t).cut_reason == 'waiting for arm_delay'
    assert c.ready and c.ready_since == 1.0
    c.cut('stale estimate')                      # the estimator restarted its start-up
    assert c.ready_since is None and not c.ready
    t = 1.2
    c.step(0.05, 0.0, 0.0, 0.0, t)
    assert c.ready_since == 1.2
    assert c.step(0.05, 0.0, 0.0, 0.0, 1.495).cut_reason == 'waiting for arm_delay'
    res = c.step(0.05, 0.0, 0.0, 0.0, 1.5)
    assert res.cut_reason is None and c.armed and res.duty != 0.0
    c.cut('stale estimate')                      # once armed, a cut does not restart the delay
    assert c.ready_since == 1.2
    assert c.step(0.05, 0.0, 0.0, 0.0, 1.505).cut_reason is None
