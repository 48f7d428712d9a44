"""Unit tests of the full-state model Kalman filter (bb_kalman.model_kalman): no ROS graph.

The plant here is the model's own physics written independently: the nonlinear equations of
``bb_description.linear_model`` (RK4) and the exact specific force of a point at the IMU's height, with
seeded white sensor noise, so that the filter is checked against a second formulation.
"""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from bb_description.linear_model import linearized_model, nonlinear_derivatives, rk4_step
from bb_kalman.estimator import EstimatorRunner
from bb_kalman.model_kalman import (
    PLAY_FRACTION_STEPS, DrivePlay, EdgeTracker, ModelKalman, ModelKalmanNoise, _model_matrices,
    discretise, mean_duty)
from bb_common.joint_states import wheel_means
from bb_description.urdf import WHEEL_JOINTS
from bb_description.robot_params import load_robot_params

DT = 0.005
ROBOT = load_robot_params()


def specific_force(state, voltage, robot=ROBOT):
    """Exact body-frame specific force (x, z) at the IMU from the nonlinear model."""
    d = nonlinear_derivatives(state, voltage, robot)
    xdd, thdd = d[1], d[3]
    th, thd = state[2], state[3]
    h, g = robot.imu_height, robot.gravity
    # acceleration of the point (x + h sin th, r + h cos th), minus gravity, in the body frame
    px = xdd + h * math.cos(th) * thdd - h * math.sin(th) * thd ** 2
    pz = -h * math.sin(th) * thdd - h * math.cos(th) * thd ** 2 + g
    return (px * math.cos(th) - pz * math.sin(th), px * math.sin(th) + pz * math.cos(th))


def test_discretisation_equals_model_zoh_and_a_numerical_integral():
    A, B, G = _model_matrices(ROBOT)
    Ad, Bd, Qd = discretise(A, B, G, 0.01, 1e-6, DT)
    ad, bd = linearized_model(ROBOT).discretize(DT)
    assert np.allclose(Ad[:4, :4], ad, atol=1e-12) and np.allclose(Bd[:4], bd[:, 0], atol=1e-12)
    assert Ad[4, 4] == pytest.approx(1.0) and Bd[4] == 0.0
    # Qd = int_0^dt e^(As) Qc e^(A's) ds by quadrature (an independent formulation)
    Qc = 0.01 * np.outer(G, G)
    Qc[4, 4] += 1e-6
    def f(t):
        e = scipy.linalg.expm(A * t)
        return (e @ Qc @ e.T).ravel()
    q, _ = scipy.integrate.quad_vec(f, 0.0, DT, epsabs=1e-16, epsrel=1e-10)
    assert np.allclose(Qd, q.reshape(5, 5), rtol=1e-7, atol=1e-16)


def test_noise_figures_follow_the_stated_densities():
    n = ModelKalmanNoise()
    # per-sample variance rho^2 fs / 2 + lsb^2 / 12, at 200 Hz
    assert n.gyro_variance(DT) == pytest.approx(
        math.radians(0.005) ** 2 * 100 + (math.radians(1) / 32.8) ** 2 / 12, rel=1e-12)
    assert n.accel_variance(DT) == pytest.approx(
        (400e-6 * 9.80665) ** 2 * 100 + (9.80665 / 16384) ** 2 / 12, rel=1e-12)
    tick = 2 * math.pi / 562
    assert n.encoder_variance() == pytest.approx(tick ** 2 / 12 + (tick / 4) ** 2, rel=1e-12)
    with pytest.raises(ValueError):
        ModelKalmanNoise(force_density=0.0)
    with pytest.raises(ValueError):
        ModelKalmanNoise(voltage_sigma=float('nan'))


def test_accelerometer_prediction_matches_the_exact_specific_force():
    f = ModelKalman(ROBOT)
    f.initialise(0.0, 0.0)
    A, B = f._A, f._B
    for th, thd, xd, v in ((0.02, 0.1, 0.05, 1.0), (-0.01, -0.3, 0.0, -2.0), (0.0, 0.0, 0.1, 0.5)):
        s = np.array([0.0, xd, th, thd, 0.0])
        a = A[1] @ s + B[1] * v
        thdd = A[3] @ s + B[3] * v
        h, g = ROBOT.imu_height, ROBOT.gravity
        pred = (a * math.cos(th) + h * thdd - g * math.sin(th),
                a * math.sin(th) + g * math.cos(th) - h * thd ** 2)
        exact = specific_force(np.array([0.0, xd, th, thd]), v)
        # equal to the linearisation's order (the linear model's accelerations)
        assert abs(pred[0] - exact[0]) < 0.02 and abs(pred[1] - exact[1]) < 0.02, (pred, exact)


class ReportCounter:
    """The report's decoder, written from its rule (section 5.5): +1 where the wheel crosses an
    integer tick going forward, -1 where it crosses ``n + 1/2`` going back; starts at
    ``floor(u)``; the motion between two samples is taken as monotonic."""

    def __init__(self, u0: float):
        self.count, self.u = math.floor(u0), u0

    def update(self, u: float) -> int:
        if u > self.u:
            self.count += math.floor(u) - math.floor(self.u)
        else:
            self.count -= math.floor(self.u - 0.5) - math.floor(u - 0.5)
        self.u = u
        return self.count


class PlayPlant:
    """The drive train of the sim's gearmotor written independently: a dead zone on the duty,
    and the gear's play with a motor side of no inertia, stepped explicitly at 1 kHz as the sim
    steps its motors: engaged (side +-1) the wheel gets the motor's torque while it pushes on
    that side, free the gap moves at the motor's no-load speed minus the wheel's and the wheel
    gets no torque (the voltage that makes the linear motor's torque zero)."""

    def __init__(self, robot, dead_zone, backlash):
        km, ke, res, b = robot.motor_km, robot.motor_ke, robot.motor_resistance, \
            robot.motor_friction
        self.spv = km / res / (km * ke / res + b)         # no-load speed per volt
        self.robot, self.dz, self.half = robot, dead_zone, 0.5 * backlash
        self.gap, self.side = 0.0, 0
        self.v_eff = 0.0          # the voltage the linear motor would need for the torque now

    def step(self, state, duty, dt, substeps=5):
        v = 0.0 if abs(duty) < self.dz else float(np.clip(duty, -1, 1)) * \
            self.robot.supply_voltage
        h = dt / substeps
        for _ in range(substeps):
            w = state[1] / self.robot.wheel_radius - state[3]
            rate = v * self.spv - w
            if self.side != 0 and self.side * rate < 0.0:
                self.side = 0
            if self.side == 0:
                self.gap += rate * h
                if abs(self.gap) >= self.half:
                    self.gap = math.copysign(self.half, self.gap)
                    self.side = 1 if self.gap > 0 else -1
            self.v_eff = v if self.side != 0 else w / self.spv
            state = rk4_step(state, self.v_eff, h, self.robot)
        return state


def _closed_loop(filt, n, bias=0.01, seed=3, h=None, theta0=0.05, impulse_at=None,
                 spike_at=None, drive=None, encoder='before', lag=False, dither=0.0):
    """LQR on the filter's estimate, nonlinear plant (RK4), seeded sensor noise; ``drive``
    ``(dead_zone, backlash)``: the plant's drive train (:class:`PlayPlant`). ``lag``: each command reaches
    the motors a seeded random fraction of the step late (the old one acts until then), as
    live; ``dither`` [V]: seeded white noise added to every command (a controller whose
    inputs are noisy; the filter is told the command). ``encoder``: how
    each sample's encoder reading reaches the filter: ``before`` its sample, ``late`` (after
    it, :meth:`ModelKalman.late_wheel_angle`), or the previous sample's reading (a driver with
    its own clock, one period earlier) given with its age (``aged``) or as if it were of the
    sample (``unaged``)."""
    robot = ROBOT if h is None else ROBOT.replace(imu_height=h)
    rng = np.random.default_rng(seed)
    lin = linearized_model(robot)
    noise = ModelKalmanNoise()
    sg, sa = math.sqrt(noise.gyro_variance(DT)), math.sqrt(noise.accel_variance(DT))
    tick = noise.encoder_tick
    ad, bd = lin.discretize(DT)
    P = scipy.linalg.solve_discrete_are(ad, bd, np.eye(4), np.eye(1))
    K = np.linalg.solve(np.eye(1) + bd.T @ P @ bd, bd.T @ P @ ad)
    state = np.array([0.0, 0.0, theta0, 0.0])
    runner = EstimatorRunner(filt)
    counter = ReportCounter((state[0] / robot.wheel_radius - state[2]) / tick)
    plant = None if drive is None else PlayPlant(robot, *drive)
    v, phi = 0.0, None
    lag_rng = np.random.default_rng(seed + 100)
    errs, biases = [], []
    for k in range(n):
        t_ns = k * 5_000_000
        if impulse_at is not None and k == impulse_at:
            state[3] += 1.5                          # a push: the tilt rate jumps
        fx, fz = specific_force(state, v if plant is None else plant.v_eff, robot)
        if spike_at is not None and k == spike_at:
            fx += 12.0                               # an impact on the accelerometer
        gyro = (0.0, state[3] + bias + sg * rng.standard_normal(), 0.0)
        accel = (fx + sa * rng.standard_normal(), 0.0, fz + sa * rng.standard_normal())
        phi_prev = phi if k else None
        phi = counter.update((state[0] / robot.wheel_radius - state[2]) / tick) * tick
        if encoder == 'before':
            filt.set_wheel_angle(wheel_means(WHEEL_JOINTS, (phi, phi))[0])
        elif encoder in ('aged', 'unaged') and phi_prev is not None:
            filt.set_wheel_angle(phi_prev, DT if encoder == 'aged' else 0.0)
        v_old = v
        if runner.process(t_ns, gyro, accel):
            errs.append(filt.angle - state[2])       # what the node publishes for the sample
            biases.append(filt.bias)
            est = np.array([filt.s[0], filt.s[1], filt.angle, filt.s[3]])
            v = float(np.clip(-(K @ est)[0] + dither * lag_rng.standard_normal(), -12, 12))
        else:
            v = 0.0
        if encoder == 'late':
            filt.late_wheel_angle(phi)
        duty = v / robot.supply_voltage
        filt.set_command(mean_duty((duty, duty)))
        if k >= 50 and plant is not None:
            state = plant.step(state, duty, DT)
        elif k >= 50 and lag:                         # the old command for part of the step
            u = lag_rng.uniform()
            state = rk4_step(rk4_step(state, v_old, u * DT, robot), v, (1.0 - u) * DT, robot)
        elif k >= 50:                                 # held still for the start-up
            state = rk4_step(state, v, DT, robot)
    return np.array(errs), np.array(biases)


def test_closed_loop_tracks_tilt_and_bias_on_the_nonlinear_plant():
    f = ModelKalman(ROBOT)
    errs, biases = _closed_loop(f, 2000)
    rms = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    # measured: 0.011 deg (the encoder read by its edges); 0.027 with encoder_model 'reading'
    assert rms < 0.02, f'tilt error {rms:.3f} deg RMS after 1 s'
    assert abs(biases[-1] - 0.01) < 2e-3, f'bias {biases[-1]:.5f} vs 0.01 rad/s'


def test_an_encoder_reading_used_after_its_sample_or_with_its_age_keeps_the_estimate():
    """Real time: a reading that comes after its sample is used then (on that sample's state,
    the next estimate has it); a reading one period older than its sample (a driver with its
    own clock) is used with its age. Both keep the estimate near the in-step figure."""
    rms = {}
    for mode in ('before', 'late', 'aged', 'unaged'):
        f = ModelKalman(ROBOT)
        errs, biases = _closed_loop(f, 2000, encoder=mode)
        rms[mode] = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
        assert abs(biases[-1] - 0.01) < 2e-3, (mode, biases[-1])
        if mode == 'late':
            assert f.counters['encoder_late'] >= 1900 and f.counters['encoder_missing'] >= 1900
    assert rms['late'] < 0.02 and rms['aged'] < 0.02, rms     # 'before' < 0.02 (above)
    assert rms['aged'] < rms['unaged'], rms   # the age term is what makes the old reading fit


def test_the_voltage_variance_of_an_unknown_command_moment():
    """E[min(u, 1)^2] dV^2 for u ~ U[0, command_delay / dt] joins voltage_sigma^2: closed forms,
    and a seeded Monte-Carlo of the old command's share of the step."""
    sigma2 = ModelKalmanNoise().voltage_sigma ** 2
    rng = np.random.default_rng(0)
    for delay, share in ((0.0, 0.0), (0.0025, 0.25 / 3.0), (0.005, 1.0 / 3.0),
                         (0.01, (2.0 - 2.0 / 3.0) / 2.0)):
        f = ModelKalman(ROBOT, command_delay=delay)
        f._v_last = 1.0
        assert f.voltage_variance(3.0, DT) == pytest.approx(sigma2 + 4.0 * share, rel=1e-12)
        assert f.voltage_variance(1.0, DT) == pytest.approx(sigma2, rel=1e-12)   # no change
        u = rng.uniform(0.0, delay / DT, 200_000) if delay else np.zeros(1)
        assert np.mean(np.minimum(u, 1.0) ** 2) == pytest.approx(share, rel=0.01, abs=1e-12)
    with pytest.raises(ValueError, match='command_delay'):
        ModelKalman(ROBOT, command_delay=-0.001)


def test_a_step_before_the_answer_to_the_last_sample_counts_and_widens_the_voltage():
    """Live the filter may step the next sample before the answer to the last one came: the
    step is counted (command_outstanding) and, with command_delay, a typical change of command
    (the running mean square of the changes, here 1.2 V each time) is added for part of it."""
    sigma2 = ModelKalmanNoise().voltage_sigma ** 2
    f = ModelKalman(ROBOT, command_delay=0.005)
    runner = EstimatorRunner(f)
    still = ((0.0, 0.01, 0.0), (0.0, 0.0, 9.80665))
    for k in range(60):                                  # start-up, then answered steps
        f.set_command(0.1 * (k % 2))                     # changes of 0.1 duty = 1.2 V
        runner.process(k * 5_000_000, *still)
    assert f.counters['command_outstanding'] == 0
    assert f._dv2 == pytest.approx(1.2 ** 2, rel=1e-6)
    V = f.voltage
    f._v_last = V
    assert f.voltage_variance(V, DT) == pytest.approx(sigma2 + 1.2 ** 2 / 3.0, rel=1e-6)
    runner.process(60 * 5_000_000, *still)               # no command came for this step
    assert f.counters['command_outstanding'] == 1
    lockstep = ModelKalman(ROBOT)                        # command_delay 0: the figure alone
    lockstep._dv2, lockstep._cmd_t, lockstep._t = 1.44, 0.0, 0.0
    assert lockstep.voltage_variance(0.0, DT) == pytest.approx(sigma2, rel=1e-12)


def test_commands_that_act_late_in_the_step_need_command_delay():
    """Live the motors get each command some time into the step: the stated figures alone
    trust the model's voltage too much; with command_delay the estimate stays good."""
    rms = {}
    for lag in (False, True):
        for delay in (0.0, 0.005):
            errs, _ = _closed_loop(ModelKalman(ROBOT, command_delay=delay), 2000, lag=lag,
                                   dither=1.0)
            rms[lag, delay] = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    assert rms[True, 0.005] < 0.5 * rms[True, 0.0], rms       # late commands: it matters
    assert rms[False, 0.005] < 1.5 * rms[False, 0.0], rms     # on time: it costs little


def test_a_late_reading_before_the_start_up_is_only_the_newest_angle():
    f = ModelKalman(ROBOT)
    assert f.late_wheel_angle(0.3) is False and f.counters['encoder_late'] == 0
    assert f._wheel is None and f._wheel_last == 0.3     # the start-up's position
    with pytest.raises(ValueError, match='age'):
        f.set_wheel_angle(0.0, -0.001)
    with pytest.raises(ValueError, match='age'):
        f.set_wheel_angle(0.0, math.nan)


@pytest.mark.parametrize('h', [0.02, 0.15, 0.2])
def test_imu_height_is_modelled(h):
    f = ModelKalman(ROBOT.replace(imu_height=h))
    errs, _ = _closed_loop(f, 1000, h=h)
    rms = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    # measured: 0.15, 0.16, 0.27 deg (0.31, 0.22, 0.43 with encoder_model 'reading'; the
    # report's filter fell at 0.15 m and above on the sim before the hold until ready)
    assert rms < 0.4, f'IMU at {h} m: tilt error {rms:.3f} deg RMS'


def test_an_accelerometer_spike_is_gated_and_a_push_does_not_move_the_bias():
    f = ModelKalman(ROBOT)
    errs, biases = _closed_loop(f, 800, spike_at=400)
    assert f.counters['accel_rejected'] >= 1
    assert np.max(np.abs(errs[345:360])) < math.radians(0.3), 'the spike reached the estimate'
    f = ModelKalman(ROBOT)
    errs, biases = _closed_loop(f, 1200, impulse_at=400)
    assert f.counters['gyro_impulses'] >= 1
    assert np.max(np.abs(biases[350:] - 0.01)) < 0.01, \
        f'bias moved by {np.max(np.abs(biases[350:] - 0.01)):.4f} rad/s after the push'
    assert math.degrees(np.sqrt(np.mean(errs[600:] ** 2))) < 0.1


def test_command_times_out_to_zero_volts_and_bad_inputs_are_refused():
    f = ModelKalman(ROBOT, command_timeout=0.02)
    f.initialise(0.0, 0.0)
    f.set_command(0.5)
    assert f.voltage == pytest.approx(0.5 * ROBOT.supply_voltage)
    f.set_command(3.0)                                   # clamped like the H-bridge
    assert f.voltage == pytest.approx(ROBOT.supply_voltage)
    for _ in range(5):
        f.step_sample(0.0, 0.0, ROBOT.gravity, DT)
    assert f.voltage == 0.0
    with pytest.raises(ValueError):
        f.set_command(float('nan'))
    with pytest.raises(ValueError):
        f.set_wheel_angle(float('inf'))
    assert mean_duty((0.2, 0.4)) == pytest.approx(0.3)


def test_run_time_noise_change_rebuilds_the_matrices():
    f = ModelKalman(ROBOT)
    _, _, q1 = f._matrices(DT)
    f.set_noise(force_density=0.03)
    _, _, q2 = f._matrices(DT)
    # the force's share of the rate's variance grows with the density squared (x100)
    assert 50 * q1[3, 3] < q2[3, 3] < 101 * q1[3, 3]


def _linear_kf_record(n, seed=5):
    """A textbook linear KF (constant velocity, position measured) and its record."""
    rng = np.random.default_rng(seed)
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    Q = np.diag([1e-4, 4e-3])
    H = np.array([[1.0, 0.0]])
    R = np.array([[0.05]])
    m0, P0 = np.array([0.2, -0.1]), np.diag([0.3, 0.2])
    s, P = m0.copy(), P0.copy()
    record = [[None, s.copy(), P.copy(), s.copy(), P.copy()]]
    ys = []
    for _ in range(n - 1):
        y = rng.normal(size=1)
        ys.append(y)
        sp, Pp = A @ s, A @ P @ A.T + Q
        K = Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + R)
        s, P = sp + K @ (y - H @ sp), (np.eye(2) - K @ H) @ Pp
        record.append([A, sp, Pp, s, P])
    return record, (A, Q, H, R, m0, P0, ys)


def test_rts_smoother_equals_the_batch_least_squares_trajectory():
    """The smoother against an independent formulation: the minimiser of the whole
    trajectory's weighted least squares (prior, process and measurement terms)."""
    from bb_kalman.model_kalman import rts_smooth
    n = 25
    record, (A, Q, H, R, m0, P0, ys) = _linear_kf_record(n)
    states, covs = rts_smooth(record)
    # normal equations of sum |x0 - m0|^2_P0 + |x_k+1 - A x_k|^2_Q + |y_k - H x_k|^2_R
    N = 2 * n
    J = np.zeros((N, N))
    g = np.zeros(N)
    Pi, Qi, Ri = np.linalg.inv(P0), np.linalg.inv(Q), np.linalg.inv(R)
    J[:2, :2] += Pi
    g[:2] += Pi @ m0
    for k in range(n - 1):
        i, j = slice(2 * k, 2 * k + 2), slice(2 * k + 2, 2 * k + 4)
        J[i, i] += A.T @ Qi @ A
        J[i, j] -= A.T @ Qi
        J[j, i] -= Qi @ A
        J[j, j] += Qi + H.T @ Ri @ H
        g[j] += H.T @ Ri @ ys[k]
    x = np.linalg.solve(J, g).reshape(n, 2)
    cov = np.linalg.inv(J)
    np.testing.assert_allclose(states, x, atol=1e-10)
    np.testing.assert_allclose(covs[7], cov[14:16, 14:16], atol=1e-10)
    # a second segment is smoothed on its own: its predecessor keeps its filtered state
    two, _ = rts_smooth(record[:10] + record[:10])
    np.testing.assert_allclose(two[9], record[9][3])
    np.testing.assert_allclose(two[10:], two[:10])


def test_smoother_over_the_model_filter_beats_the_filter_on_the_nonlinear_plant():
    """The bound of docs/estimation.md: the model filter's recorded steps, smoothed, give a
    smaller tilt error than the filter itself (the smoother also uses future samples)."""
    from bb_kalman.model_kalman import rts_smooth
    f = ModelKalman(ROBOT)
    f.record = []
    errs, _ = _closed_loop(f, 2000)
    assert len(f.record) == len(errs)
    filt = np.array([r[3][2] for r in f.record])
    true = filt - errs
    smooth, _ = rts_smooth(f.record)
    e_f = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    e_s = math.degrees(np.sqrt(np.mean((smooth[200:, 2] - true[200:]) ** 2)))
    assert e_s < 0.8 * e_f, f'smoothed {e_s:.4f} deg vs filtered {e_f:.4f} deg RMS'


def test_a_held_body_is_not_the_falling_model_until_the_sensors_show_motion():
    """Held at 0.15 rad after the start-up (a hand; the sim's hold), the free model would fall:
    the filter keeps the start-up's 'held' until the gyro shows motion, and its tilt stays."""
    rng = np.random.default_rng(11)
    f = ModelKalman(ROBOT)
    runner = EstimatorRunner(f)
    noise = ModelKalmanNoise()
    sg, sa = math.sqrt(noise.gyro_variance(DT)), math.sqrt(noise.accel_variance(DT))
    th, g, bias = 0.15, ROBOT.gravity, 0.002
    errs = []
    for k in range(300):                       # 1.5 s held: start-up, then 1.25 s more
        f.set_wheel_angle(0.0)
        gyro = (0.0, bias + sg * rng.standard_normal(), 0.0)
        accel = (-g * math.sin(th) + sa * rng.standard_normal(), 0.0,
                 g * math.cos(th) + sa * rng.standard_normal())
        if runner.process(k * 5_000_000, gyro, accel):
            errs.append(f.angle - th)
            assert f.held, f'left the hold at sample {k} without motion'
    worst = math.degrees(np.max(np.abs(errs)))
    assert worst < 0.05, f'tilt moved {worst:.3f} deg while held'
    assert abs(f.bias - bias) < 5e-4, f.bias
    runner.process(300 * 5_000_000, (0.0, bias + 0.1, 0.0), (-g * math.sin(th), 0.0,
                                                             g * math.cos(th)))
    assert not f.held                          # released: the body moves


def test_edge_tracker_locates_every_edge_of_a_miscounting_decoder():
    """A wheel that dithers and creeps, read by the report's decoder (which miscounts at
    reversals): at every count change the tracker's edge is where the wheel is, to the travel
    of one sample, although the count itself drifts by ticks; between changes the wheel stays
    within :meth:`EdgeTracker.bounds`. The tracker reads the mean of two counters (the
    filter's input), here of two wheels that turn alike."""
    rng = np.random.default_rng(11)
    t = np.arange(40000) * 1e-3
    u = 0.3 + 3.0 * np.sin(0.7 * t) + 0.6 * np.sin(23.0 * t) \
        + np.cumsum(rng.standard_normal(len(t))) * 0.002          # ticks
    counter, second = ReportCounter(u[0]), ReportCounter(u[0])
    tracker = EdgeTracker()
    tracker.reset(counter.count)
    worst_edge = worst_count = 0.0
    changes = miscounts = 0
    for k in range(1, len(t)):
        c = 0.5 * (counter.update(u[k]) + second.update(u[k]))
        worst_count = max(worst_count, abs(c - u[k]))
        pred = u[k] + 0.1 * rng.standard_normal()       # the filter's angle (5 sigma: 0.5 tick)
        ev = tracker.edge(float(c), pred)
        step = abs(u[k] - u[k - 1])
        if ev is not None:
            changes += 1
            miscounts += ev[1]
            worst_edge = max(worst_edge, abs(ev[0] - u[k]) - step)
        lo, hi = tracker.bounds() or (-math.inf, math.inf)
        assert lo - 1e-9 <= u[k] <= hi + 1e-9, (k, u[k], lo, hi)
    assert changes > 300 and miscounts > 20, (changes, miscounts)
    assert worst_count > 2.0, f'the decoder did not drift ({worst_count:.2f} ticks)'
    assert worst_edge < 1e-9, f'an edge {worst_edge:.3f} ticks beyond the sample travel'


def test_edge_tracker_refuses_a_bad_reverse_edge():
    with pytest.raises(ValueError, match='reverse_edge'):
        EdgeTracker(1.0)
    with pytest.raises(ValueError, match='encoder_model'):
        ModelKalman(ROBOT, encoder_model='counts')


def test_reading_model_still_runs_closed_loop():
    """The earlier encoder model (the reading with a decorrelating error state) on the same
    plant and decoder: what the edges model replaced (docs/estimation.md)."""
    f = ModelKalman(ROBOT, encoder_model='reading')
    errs, biases = _closed_loop(f, 2000)
    rms = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    assert rms < 0.1, f'tilt error {rms:.3f} deg RMS after 1 s'     # measured 0.027
    assert f.counters['encoder_edges'] == 0



def test_edge_tracker_takes_a_half_count_as_the_edge_of_the_wheel_that_changed():
    """The mean of two counters moves by a half when one wheel crosses an edge a sample before
    the other: both changes are that one edge (an integer going forward, n + 1/2 going back)."""
    tr = EdgeTracker()
    tr.reset(3.0)
    assert tr.edge(3.5, 4.0) == (4.0, False)     # the first wheel crossed 4 going forward
    assert tr.edge(4.0, 4.0) == (4.0, False)     # the second one, a sample later
    assert tr.bounds() == (3.5, 5.0)
    assert tr.edge(3.5, 3.5) == (3.5, False)     # back over 3 1/2, one wheel, then the other
    assert tr.edge(3.0, 3.5) == (3.5, False)
    assert tr.edge(3.0, 3.4) is None
    # a reversal past the middle of the tick: the decoder lost a count, the edge is the same
    assert tr.edge(3.5, 4.0)[0] == 4.0 and tr.edge(4.0, 4.0)[0] == 4.0
    assert tr.edge(3.5, 4.5) == (4.5, True) and tr.k == -1.0
    tr.shift(1.0)                                # the filter's motion moved the frame
    assert tr.k == 0.0 and tr.last_edge == 3.5


def test_drive_play_engages_opens_and_closes_as_stated():
    p = DrivePlay(0.05)
    assert p.active and p.side == 0 and p.gap_std == pytest.approx(0.05 / math.sqrt(12))
    # free, the gap closes at w_free - w = 4 rad/s: 0.025 rad from the centre takes 6.25 ms
    assert p.step(4.0, 0.0, 0.0, DT) == 0.0 and p.gap == pytest.approx(0.02)
    assert p.fraction_std > 0.0                   # the centre is only the mean of the gap
    assert p.step(4.0, 0.0, 0.0, DT) == pytest.approx(0.75) and p.side == 1
    assert p.step(4.0, 0.0, 0.0, DT) == 1.0 and p.fraction_std == 0.0
    assert p.step(1.0, 0.5, 0.0, DT) == 1.0       # still pushing: engaged
    # the torque reverses (w_free - w = -4): the contact opens, 0.05 rad in 12.5 ms
    fractions = [p.step(-4.0, 0.0, 0.0, DT) for _ in range(3)]
    assert fractions == [0.0, 0.0, pytest.approx(0.5)] and p.side == -1
    assert p.fraction_std == 0.0                  # the gap was known from the opening on
    # without play the drive is always engaged
    q = DrivePlay(0.0)
    assert not q.active and q.step(-4.0, 3.0, 1.0, DT) == 1.0


def test_disengaged_model_is_the_model_without_motors():
    """``A0`` against an independent formulation: the linear model of a robot whose motors
    give no torque (torque constant -> 0, no friction)."""
    f = ModelKalman(ROBOT)
    lin0 = linearized_model(ROBOT.replace(motor_km=1e-12, motor_friction=0.0))
    assert np.allclose(f._A0[:4, :4], lin0.A, rtol=1e-9, atol=1e-6)   # the motor: ~1e-8
    # engaged the whole step: the model's own matrices; partly: between the two
    Ad1, Bd1, _ = f._matrices(DT, 1.0)
    Ad, Bd, _ = discretise(f._A, f._B, f._G, f.noise.force_density ** 2,
                           f.noise.bias_walk ** 2, DT)
    assert np.array_equal(Ad1, Ad) and np.array_equal(Bd1, Bd)
    _, Bd0, _ = f._matrices(DT, 0.0)
    _, Bdh, _ = f._matrices(DT, 0.5)
    # half the torque with half the damping: more than half the full step's input, less than it
    assert np.all(Bd0 == 0.0) and 0.5 * abs(Bd[3]) < abs(Bdh[3]) < abs(Bd[3])
    assert f._matrices(DT, 0.51)[1][3] == Bdh[3]   # fractions to 1 / PLAY_FRACTION_STEPS
    assert PLAY_FRACTION_STEPS == 20


def test_dead_zone_is_the_drive_train_rule_and_settable():
    f = ModelKalman(ROBOT, motor_dead_zone=0.1)
    f.initialise(0.0, 0.0)
    f.set_command(0.05)
    assert f.voltage == 0.0                       # below the dead zone: no voltage
    f.set_command(-0.2)
    assert f.voltage == pytest.approx(-0.2 * ROBOT.supply_voltage)
    f.set_drive(motor_dead_zone=0.0, gear_backlash=0.05)
    assert f.drive.dead_zone == 0.0 and f.play.active
    f.set_command(0.05)
    assert f.voltage == pytest.approx(0.05 * ROBOT.supply_voltage)
    with pytest.raises(ValueError):
        f.set_drive(gear_backlash=-0.01)
    with pytest.raises(ValueError):
        ModelKalman(ROBOT, motor_dead_zone=float('nan'))


def test_the_drive_play_model_follows_a_plant_with_play_and_a_dead_zone():
    """The report's drive train (dead zone 10/255, backlash 0.05 rad) on the nonlinear plant:
    the filter told the drive's figures keeps the tilt error small, the rigid-drive filter
    pushes the play into the tilt."""
    drive = (10.0 / 255.0, 0.05)
    told = ModelKalman(ROBOT, motor_dead_zone=drive[0], gear_backlash=drive[1])
    errs, biases = _closed_loop(told, 2000, drive=drive)
    rms_told = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    rigid = ModelKalman(ROBOT)
    errs, _ = _closed_loop(rigid, 2000, drive=drive)
    rms_rigid = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    # measured: 0.025 deg told, 4.8 deg rigid (seed 3, 10 s)
    assert rms_told < 0.2 * rms_rigid, (rms_told, rms_rigid)
    assert rms_told < 0.05, f'tilt error {rms_told:.3f} deg RMS after 1 s (rigid {rms_rigid:.3f})'
    assert abs(biases[-1] - 0.01) < 2e-3
