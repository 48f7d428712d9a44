"""The PyBullet plant against the linear model (bb_description.linear_model) and against closed forms."""

import math

import numpy as np
import pytest

from bb_description.robot_params import load_robot_params

from bb_description.linear_model import linearized_model
from bb_sim.plant import Plant, check_rates, rig_tilt


@pytest.fixture
def params():
    return load_robot_params()


@pytest.fixture
def plant(params):
    with Plant(params) as p:
        yield p


def test_open_loop_growth_rate_is_the_models_unstable_pole(params, plant):
    model = linearized_model(params)
    pole = model.unstable_pole()
    plant.reset(initial_tilt=0.005)
    t, tilt = [], []
    while plant.t < 2.0:
        plant.step_sensor_period(0.0, 0.0)
        s = plant.sample()
        t.append(s.t)
        tilt.append(s.tilt)
        if s.tilt > 0.2:
            break
    t, tilt = np.array(t), np.array(tilt)
    # After ~3 time constants of the stable pole (1/6 s) the unstable mode dominates.
    window = (tilt > 0.02) & (tilt < 0.15)
    assert window.sum() > 20, f'only {window.sum()} samples in the fit window'
    slope, _ = np.polyfit(t[window], np.log(tilt[window]), 1)
    msg = (f'measured growth rate {slope:.3f} 1/s vs model unstable pole {pole:.3f} 1/s '
           f'({100 * (slope / pole - 1):+.1f} %)')
    print(msg)
    assert slope == pytest.approx(pole, rel=0.10), msg


def test_wheel_voltage_step_has_the_motor_time_constant(params):
    model = linearized_model(params)
    tau = model.motor_time_constant()
    with Plant(params, physics_rate=20000.0, sensor_rate=1000.0) as plant:
        plant.reset(initial_tilt=0.0, lift=0.05)   # wheels in the air
        plant.hold(True)
        duty = 0.5
        final = plant.motors[0].no_load_speed * duty
        t63 = None
        while plant.t < 10 * tau:
            plant.step_physics(duty, duty)
            s = plant.sample()
            if t63 is None and s.wheel_speed[0] >= (1 - math.exp(-1)) * final:
                t63 = s.t
        s = plant.sample()
    msg = (f'wheel time constant {1e3 * t63:.3f} ms vs model {1e3 * tau:.3f} ms; speed after '
           f'10 tau {s.wheel_speed[0]:.3f} rad/s vs no-load {final:.3f} rad/s')
    print(msg)
    assert t63 == pytest.approx(tau, rel=0.10), msg
    assert s.wheel_speed[0] == pytest.approx(final, rel=1e-3), msg
    assert s.wheel_speed[1] == pytest.approx(s.wheel_speed[0], rel=1e-6)


def test_held_tilted_robot_reads_gravity_in_body_frame(params, plant):
    tilt = 0.2
    plant.reset(initial_tilt=tilt)
    plant.hold(True)
    for _ in range(10):
        plant.step_sensor_period(0.0, 0.0)
    s = plant.sample()
    g = params.gravity
    assert s.tilt == pytest.approx(tilt, abs=1e-9) and s.tilt_rate == pytest.approx(0, abs=1e-9)
    f = s.imu_specific_force
    # resting on its wheels, the height jitters by the contact: 1e-4 m/s^2
    assert f == pytest.approx((-g * math.sin(tilt), 0.0, g * math.cos(tilt)), abs=1e-3), f
    assert math.atan2(-f[0], f[2]) == pytest.approx(tilt, abs=1e-4)
    assert s.t == pytest.approx(10 / 200)


def test_positive_duty_rolls_forward(params, plant):
    # duty 0.2: 0.105 N m per wheel needs 2.6 N of traction, within mu N = 5.2 N (no slip)
    plant.reset(initial_tilt=0.0)
    plant.step_physics(0.2, 0.2)
    assert min(plant.sample().wheel_torque) > 0
    for _ in range(10):
        plant.step_sensor_period(0.2, 0.2)
    s = plant.sample()
    assert s.x > 0 and s.x_dot > 0, (s.x, s.x_dot)
    assert min(s.wheel_speed) > 0, s
    # reaction on the body: it leans back while the wheels accelerate forward
    assert s.tilt < 0, s.tilt
    # ground travel from the encoders and the tilt (no slip)
    r = params.wheel_radius
    travel = r * (np.mean(s.wheel_angle) + s.tilt)
    assert travel == pytest.approx(s.x, abs=1e-5), (travel, s.x)
    assert r * (np.mean(s.wheel_speed) + s.tilt_rate) == pytest.approx(s.x_dot, abs=1e-4)


def test_rig_follows_the_profile_with_tangential_and_centripetal_acceleration(params, plant):
    amplitude, period = 0.3, 0.5
    plant.set_rig('sine', amplitude=amplitude, period=period)
    h, g = params.imu_height, params.gravity
    w = 2 * math.pi / period
    worst_f = 0.0
    for _ in range(100):
        plant.step_sensor_period(0.2, -0.2)
        s = plant.sample()
        theta = amplitude * math.sin(w * s.t)
        rate = amplitude * w * math.cos(w * s.t)
        assert s.tilt == pytest.approx(theta, abs=1e-9)
        assert s.tilt_rate == pytest.approx(rate, abs=1e-9)
        # the finite difference is the mean acceleration over the last step: at t - dt/2
        tm = s.t - plant.dt / 2
        th, rt = amplitude * math.sin(w * tm), amplitude * w * math.cos(w * tm)
        acc = -amplitude * w * w * math.sin(w * tm)
        expected = (h * acc - g * math.sin(th), 0.0, -h * rt * rt + g * math.cos(th))
        worst_f = max(worst_f, max(abs(a - b) for a, b in zip(s.imu_specific_force, expected)))
        assert s.x == pytest.approx(0.0, abs=1e-9)
    assert worst_f < 0.02, f'specific force off by up to {worst_f:.4f} m/s^2'
    for profile in ('square', 'steps'):
        plant.set_rig(profile, amplitude=0.1, period=1.0)
        for _ in range(60):
            plant.step_sensor_period(0.0, 0.0)
        s = plant.sample()
        assert s.tilt == pytest.approx(rig_tilt(profile, s.t - plant._rig[3], 0.1, 1.0)[0],
                                       abs=1e-9)


def test_rig_profiles():
    assert rig_tilt('square', 0.25, 0.1, 1.0) == (0.1, 0.0)
    assert rig_tilt('square', 0.75, 0.1, 1.0) == (-0.1, 0.0)
    assert rig_tilt('steps', 0.2, 0.1, 1.0) == (0.1, 0.0)
    assert rig_tilt('steps', 0.7, 0.1, 1.0) == (-0.1, 0.0)
    with pytest.raises(ValueError, match='profile'):
        rig_tilt('triangle', 0.0, 0.1, 1.0)


def test_push_changes_the_momentum_by_the_impulse(params, plant):
    plant.reset(initial_tilt=0.0, lift=1.0)  # in the air: no ground reaction during the push
    plant.step_physics(0.0, 0.0)
    before = plant.linear_momentum()
    impulse = 0.35
    plant.push(impulse, 0.15)
    plant.step_physics(0.0, 0.0)
    after = plant.linear_momentum()
    change = after[0] - before[0]
    msg = f'momentum change {change:.5f} N s for an impulse of {impulse} N s'
    assert change == pytest.approx(impulse, rel=1e-3), msg
    assert after[1] == pytest.approx(before[1], abs=1e-9)
    # above the centre of mass, a forward push makes the body pitch forward
    assert plant.sample().tilt_rate > 0


def test_push_on_the_ground_makes_the_robot_fall_the_right_way(params, plant):
    plant.reset(initial_tilt=0.0)
    plant.step_sensor_period(0.0, 0.0)
    plant.push(-0.3, 0.2)
    for _ in range(40):
        plant.step_sensor_period(0.0, 0.0)
    assert plant.sample().tilt < -0.05


def test_backlash_delays_the_wheel(params):
    with Plant(params, physics_rate=2000.0, sensor_rate=200.0, backlash=0.05) as plant:
        plant.reset(lift=0.05)
        plant.hold(True)
        plant.step_physics(0.5, 0.5)
        assert abs(plant.sample().wheel_speed[0]) < 1e-9
        for _ in range(40):
            plant.step_physics(0.5, 0.5)
        assert plant.sample().wheel_speed[0] > 1.0
        assert plant.motors[0].side == 1


@pytest.mark.parametrize('physics_rate,sensor_rate', [(1000.0, 300.0), (1000.0, 0.0),
                                                      (150.0, 200.0), (math.nan, 200.0)])
def test_bad_physics_rate_is_refused(params, physics_rate, sensor_rate):
    with pytest.raises(ValueError, match='rate'):
        Plant(params, physics_rate=physics_rate, sensor_rate=sensor_rate)


def test_rates():
    assert check_rates(1000.0, 200.0) == 5
    assert check_rates(1000.0, 1000.0) == 1


def _truth_lqr_run(params, seconds=6.0, **motor):
    """A discrete LQR on the true state (not the project's controller): tilt trace."""
    import scipy.linalg
    model = linearized_model(params)
    ad, bd = model.discretize(0.005)
    q, r = np.diag([10.0, 1.0, 100.0, 1.0]), np.array([[1.0]])
    p = scipy.linalg.solve_discrete_are(ad, bd, q, r)
    k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)[0]
    tilts = []
    with Plant(params, **motor) as plant:
        plant.reset(initial_tilt=0.05)
        while plant.t < seconds:
            s = plant.sample()
            volts = -float(k @ (s.x, s.x_dot, s.tilt, s.tilt_rate))
            duty = max(-1.0, min(1.0, volts / params.supply_voltage))
            plant.step_sensor_period(duty, duty)
            tilts.append(s.tilt)
            if abs(s.tilt) > 0.8:
                break
    return np.array(tilts)


def test_backlash_turns_balancing_into_a_limit_cycle(params):
    clean = _truth_lqr_run(params)
    worn = _truth_lqr_run(params, backlash=0.05)
    assert len(clean) == len(worn) == 1200, 'the robot fell'
    rms_clean = np.sqrt(np.mean(clean[-600:] ** 2))
    rms_worn = np.sqrt(np.mean(worn[-600:] ** 2))
    msg = (f'tilt rms over the last 3 s: {math.degrees(rms_clean):.4f} deg without backlash, '
           f'{math.degrees(rms_worn):.3f} deg with 0.05 rad (peak '
           f'{math.degrees(np.abs(worn[-600:]).max()):.3f} deg)')
    print(msg)
    assert rms_clean < 1e-4 and rms_worn > 1e-3, msg
