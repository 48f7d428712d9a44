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
    ModelKalman, ModelKalmanNoise, _model_matrices, discretise, mean_duty, mean_wheel_angle)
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


def _closed_loop(filt, n, bias=0.01, seed=3, h=None, theta0=0.05, impulse_at=None,
                 spike_at=None):
    """LQR on the filter's estimate, nonlinear plant (RK4), seeded sensor noise."""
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
    v = 0.0
    errs, biases = [], []
    for k in range(n):
        t_ns = k * 5_000_000
        if impulse_at is not None and k == impulse_at:
            state[3] += 1.5                          # a push: the tilt rate jumps
        fx, fz = specific_force(state, v, robot)
        if spike_at is not None and k == spike_at:
            fx += 12.0                               # an impact on the accelerometer
        gyro = (0.0, state[3] + bias + sg * rng.standard_normal(), 0.0)
        accel = (fx + sa * rng.standard_normal(), 0.0, fz + sa * rng.standard_normal())
        phi = math.floor((state[0] / robot.wheel_radius - state[2]) / tick) * tick
        filt.set_wheel_angle(mean_wheel_angle((phi, phi)))
        if runner.process(t_ns, gyro, accel):
            errs.append(filt.angle - state[2])
            biases.append(filt.bias)
            est = np.array([filt.s[0], filt.s[1], filt.angle, filt.s[3]])
            v = float(np.clip(-(K @ est)[0], -12, 12))
        else:
            v = 0.0
        duty = v / robot.supply_voltage
        filt.set_command(mean_duty((duty, duty)))
        if k >= 50:                                   # held still for the start-up
            state = rk4_step(state, v, DT, robot)
    return np.array(errs), np.array(biases)


def test_closed_loop_tracks_tilt_and_bias_on_the_nonlinear_plant():
    f = ModelKalman(ROBOT)
    errs, biases = _closed_loop(f, 2000)
    rms = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    assert rms < 0.1, f'tilt error {rms:.3f} deg RMS after 1 s'
    assert abs(biases[-1] - 0.01) < 2e-3, f'bias {biases[-1]:.5f} vs 0.01 rad/s'


@pytest.mark.parametrize('h', [0.02, 0.15, 0.2])
def test_imu_height_is_modelled(h):
    f = ModelKalman(ROBOT.replace(imu_height=h))
    errs, _ = _closed_loop(f, 1000, h=h)
    rms = math.degrees(np.sqrt(np.mean(errs[200:] ** 2)))
    # measured: 0.28, 0.23, 0.45 deg (the report's filter falls at 0.15 m and above on the sim)
    assert rms < 0.6, f'IMU at {h} m: tilt error {rms:.3f} deg RMS'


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
