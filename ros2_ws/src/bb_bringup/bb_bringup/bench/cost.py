"""Cost per step of each pure core, microseconds (median over repetitions).

Each core is called the way its node calls it once per sample (or the plant once per physics
step), with realistic inputs prepared beforehand; a repetition times ``number`` calls with
``time.perf_counter_ns`` and the figure is the median over ``repeat`` repetitions of the mean
per call. The cost of calling an empty Python function the same way is printed beside (the
floor of any per-call figure here).
"""

from __future__ import annotations

import statistics
import time

# The report's figures: time per loop on an 8-bit Arduino Uno (16 MHz), section 3.5 table.
REPORT_US = {'kalman (scalar)': 1740.0, 'complementary': 1470.0}


def _time(fn, number: int, repeat: int) -> float:
    per_call = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        for _ in range(number):
            fn()
        per_call.append((time.perf_counter_ns() - t0) / number / 1000.0)
    return statistics.median(per_call)


def _cases(robot, rate: float, physics_rate: float):
    """{name: zero-argument callable doing one step}; missing cores are left out with a reason."""
    import numpy as np
    cases, missing = {}, {}
    rng = np.random.default_rng(0)
    gyro = rng.normal(0.0, 0.01, 1024)
    acc = rng.normal(0.0, 0.02, 1024)
    i = [0]

    def nxt():
        i[0] = (i[0] + 1) & 1023
        return i[0]

    inputs = (gyro, acc, i, nxt)   # cycled through by every case, one sample per call
    for add in (_estimator_cases, _controller_cases, _model_cases):
        add(robot, rate, physics_rate, rng, inputs, cases, missing)
    return cases, missing


def _estimator_cases(robot, rate: float, physics_rate: float, rng, inputs, cases: dict,
                     missing: dict) -> None:
    """The tilt filters, as the estimator node calls them."""
    import numpy as np
    gyro, acc, i, nxt = inputs
    dt = 1.0 / rate
    try:
        from bb_kalman.tilt_kalman import TiltKalman, TiltKalmanMatrix
        kf = TiltKalman(init_samples=1)
        kf.initialise(0.0, 0.0)
        cases['kalman (scalar)'] = lambda: kf.step(gyro[nxt()], acc[i[0]], dt)
        km = TiltKalmanMatrix()
        km.initialise(0.0, 0.0, 1e-3)
        cases['kalman (matrix)'] = lambda: km.step(gyro[nxt()], acc[i[0]], dt)
        runner_kf = TiltKalman(init_samples=1)
        runner_kf.update(0.0, 0.0, 9.81, 0.0)
        cases['kalman update() incl. atan2'] = lambda: runner_kf.update(
            gyro[nxt()], -9.81 * acc[i[0]], 9.81, dt)
    except ImportError as exc:
        missing['kalman'] = str(exc)
    try:
        from bb_kalman.complementary import ComplementaryTilt
        cf = ComplementaryTilt(init_samples=1)
        cf.initialise(0.0, 0.0)
        cases['complementary'] = lambda: cf.step(gyro[nxt()], acc[i[0]], dt)
    except (ImportError, TypeError) as exc:
        missing['complementary'] = str(exc)
    try:
        from bb_description.drive_train import REPORT_DRIVE
        from bb_kalman.model_kalman import ModelKalman
        tick = 2.0 * np.pi / 562
        for name, drive in (('model (full state)', {}),
                            ('model, report drive train', dict(
                                motor_dead_zone=REPORT_DRIVE.dead_zone,
                                gear_backlash=REPORT_DRIVE.backlash))):
            mk = ModelKalman(robot, **drive)
            mk.initialise(0.0, 0.0)
            # as the node calls it per sample: the command, the joint state (a wheel dithering
            # over a few ticks), the IMU sample
            duty = np.clip(rng.normal(0.0, 0.1, 1024), -1.0, 1.0)
            wheel = np.round(3.0 * np.sin(np.arange(1024) * 0.05)) * tick

            def step(mk=mk, duty=duty, wheel=wheel):
                k = nxt()
                mk.set_command(duty[k])
                mk.set_wheel_angle(wheel[k])
                mk.step_sample(gyro[k], -9.81 * acc[k], 9.81, dt)
            cases[name] = step
    except ImportError as exc:
        missing['model'] = str(exc)


def _controller_cases(robot, rate: float, physics_rate: float, rng, inputs, cases: dict,
                      missing: dict) -> None:
    """The control laws and the controller core, as the controller node calls them."""
    gyro, acc, i, nxt = inputs
    dt = 1.0 / rate
    try:
        from bb_control.lqr import LqrController, design_discrete
        from bb_description.linear_model import linearized_model
        K = design_discrete(linearized_model(robot), dt).K
        lqr = LqrController(K, robot.supply_voltage)
        states = rng.normal(0.0, 0.05, (1024, 4))
        cases['lqr (duty = -K x)'] = lambda: lqr.duty(states[nxt()])
    except (ImportError, AttributeError, TypeError) as exc:
        missing['lqr'] = str(exc)
    try:
        from bb_control.pid import PidGains, TiltPid
        pid = TiltPid(PidGains(kp=60.0, ki=10.0, kd=2.0, i_limit=1.0, output_limit=12.0,
                               k_x=0.5, k_v=0.5))
        cases['pid'] = lambda: pid.update(acc[nxt()], gyro[i[0]], dt, 0.0, 0.0)
    except (ImportError, TypeError) as exc:
        missing['pid'] = str(exc)
    try:
        from bb_control.controller import BalanceController
        for mode in ('lqr', 'pid'):
            bc = BalanceController(robot, mode=mode, control_period=dt)
            bc.step(0.0, 0.0, 0.0, 0.0, 0.0)
            tk = [0.0]

            def ctl(bc=bc, tk=tk):
                tk[0] += dt
                k = nxt()
                return bc.step(acc[k], gyro[k], 0.0, 0.0, tk[0])
            cases[f'controller core step ({mode})'] = ctl
    except (ImportError, TypeError) as exc:
        missing['controller'] = str(exc)


def _model_cases(robot, rate: float, physics_rate: float, rng, inputs, cases: dict,
                 missing: dict) -> None:
    """The sim's and the sensor nodes' models: motor, MPU-6050, encoder, the plant."""
    import numpy as np
    gyro, acc, i, nxt = inputs
    dt = 1.0 / rate
    try:
        from bb_sim.motor import GearMotor
        mk = dict(km=robot.motor_km, ke=robot.motor_ke, resistance=robot.motor_resistance,
                  friction=robot.motor_friction, supply_voltage=robot.supply_voltage)
        m0 = GearMotor(**mk)
        m1 = GearMotor(**mk, dead_zone=0.1, pwm_bits=8, backlash=0.03)
        pdt = 1.0 / physics_rate
        cases['motor (direct)'] = lambda: m0.step(acc[nxt()], gyro[i[0]], pdt)
        cases['motor (dead zone, 8-bit, backlash)'] = lambda: m1.step(
            5 * acc[nxt()], 100 * gyro[i[0]], pdt)
    except ImportError as exc:
        missing['motor'] = str(exc)
    try:
        from bb_imu.mpu6050 import Mpu6050
        imu = Mpu6050()
        f = np.array([0.0, 0.0, 9.81])
        w = np.zeros(3)
        cases['mpu6050'] = lambda: imu.sample(f, w, dt)
    except ImportError as exc:
        missing['mpu6050'] = str(exc)
    try:
        from bb_imu.encoder import EncoderModel
        enc = EncoderModel()
        angles = np.cumsum(rng.normal(0.0, 0.01, (1024, 2)), axis=0)
        enc.update(angles[0])
        cases['encoder'] = lambda: enc.update(angles[nxt()], dt)
    except ImportError as exc:
        missing['encoder'] = str(exc)
    try:
        from bb_bringup.bench.plant_adapter import make_core_plant
        plant, step, per_period = make_core_plant(robot, rate, physics_rate)
        cases[f'plant physics step (PyBullet, {physics_rate:.0f} Hz)'] = step
        cases['plant sensor period (steps + sample)'] = per_period
    except ImportError as exc:
        missing['plant'] = str(exc)


def run(number: int = 2000, repeat: int = 7, rate: float = 200.0, physics_rate: float = 1000.0,
        progress=print) -> dict:
    """Time every core; returns ``{'cores': {name: us}, 'missing': {...}, 'empty_call': us}``."""
    from bb_description.robot_params import load_robot_params
    robot = load_robot_params()
    cases, missing = _cases(robot, rate, physics_rate)
    out = {}
    for name, fn in cases.items():
        n = number
        if 'plant' in name:
            n = max(1, number // 10)
        out[name] = _time(fn, n, repeat)
        progress(f'  {name:45s} {out[name]:9.2f} us')
    empty = _time(lambda: None, number, repeat)
    return {'cores': out, 'missing': missing, 'empty_call': empty, 'report_us': REPORT_US,
            'number': number, 'repeat': repeat}


def report(res: dict) -> str:
    from bb_bringup.bench.common import table
    rows = []
    for name, us in res['cores'].items():
        report = res['report_us'].get(name)
        rows.append([name, f'{us:.2f}', f'{report:.0f}' if report else '',
                     f'{report / us:.0f}x' if report else ''])
    s = table(rows, ['core (one call)', 'us here', 'report Uno us/loop', 'report / here'])
    s += f"\n(empty Python call: {res['empty_call']:.3f} us; median of {res['repeat']} x " \
         f"{res['number']} calls)"
    for k, why in res['missing'].items():
        s += f'\nnot measured: {k} ({why})'
    return s
