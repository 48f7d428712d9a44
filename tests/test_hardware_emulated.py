"""The hardware stack in the loop: ``scripts/balance.py --hardware emulated``.

The three bb_hardware driver nodes run on emulated devices (an MPU-6050 register device behind
the SMBus interface, gpiozero mock pins for the motors and the encoders) bridged to the sim; the
estimator and the controller are the usual nodes. The robot must balance as in a simulated run.
"""

from __future__ import annotations

import os

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup.launcher import balance

pytestmark = pytest.mark.timeout(240)


def test_balances_on_emulated_hardware_in_lockstep(ros_domain, tmp_path):
    r = balance.run(domain_id=ros_domain, hardware='emulated', lockstep=True, quiet=True,
                    duration=5.0, initial_tilt=0.15, record=str(tmp_path / 'run.mcap'),
                    plot=str(tmp_path / 'run.png'), log_dir=str(tmp_path / 'logs'))
    f = r.figures
    assert r.exit_code == 0 and f['stayed_up'], r.summary
    assert f['rms_tilt_tail_deg'] < 0.5, r.summary
    assert f['rms_estimation_error_deg'] < 5.0, r.summary
    assert os.path.getsize(tmp_path / 'run' / 'run.mcap') > 0 and os.path.isfile(tmp_path / 'run.png')
    logs = {name: open(tmp_path / 'logs' / f'{name}.log').read()
            for name in ('imu', 'encoders', 'motor_driver')}
    assert 'GYRO_CONFIG 0x10' in logs['imu'] and 'emulated' in logs['imu']
    assert 'emulated (mock pins)' in logs['encoders']
    assert 'emulated (mock pins)' in logs['motor_driver']


#: Real time (free-running: the sim steps on the wall clock and never waits for an answer) at
#: half speed, 10 ms of wall time per 5 ms sample: on this shared 2-core machine (load 7 to 12
#: while several suites run) the x1 graph missed 16-37 % of its samples and fell in 5 of 5
#: emulated and 3 of 5 simulated-sensor runs; at 0.5 it stayed up in 3 of 3 (docs/hardware.md).
REAL_TIME_RATE = 0.5


# Tried at most twice: in 1 CI run of many on an idle machine the controller was matched with the
# encoder node yet heard none of its /joint_states for the whole run (the launcher re-subscribed
# too), so the body was never released: the delivery fault of docs/launcher.md, not a fall.
@pytest.mark.flaky(reruns=1)
def test_balances_on_emulated_hardware_in_real_time(ros_domain, tmp_path):
    r = balance.run(domain_id=ros_domain, hardware='emulated', lockstep=False, quiet=True,
                    duration=5.0, initial_tilt=0.15, rate_factor=REAL_TIME_RATE,
                    log_dir=str(tmp_path / 'logs'))
    f = r.figures
    assert r.exit_code == 0 and f['stayed_up'] and f['released_at'] is not None, r.summary
    motors = f['status']['/motor_driver/status']
    assert motors['data.commands'] > 0 and motors['data.refused_commands'] == 0, motors
    sim = f['status']['/sim/status']
    assert sim['data.refused_commands'] == 0 and sim['data.loop.total.answered'] > 0, sim
    assert f['estimates'] > 0 and f['message_counts'].get('/emulated/wheel_pwm', 0) > 0


def test_real_hardware_is_refused_by_the_simulation_launcher():
    with pytest.raises(balance.UsageError, match='robot.py'):
        balance.run(hardware='real')
    with pytest.raises(balance.UsageError, match='hardware'):
        balance.run(hardware='nonsense')


def test_the_simulated_graph_is_unchanged_without_hardware(tmp_path):
    params = os.path.join(tmp_path, 'p.yaml')
    open(params, 'w').close()
    opts = balance.Options().validate()
    names = [s.name for s in balance.node_specs(opts, params)]
    assert names == ['imu', 'encoders', 'tilt_estimator', 'balance_controller', 'sim']
    opts = balance.Options(hardware='emulated').validate()
    specs = balance.node_specs(opts, params)
    assert [s.name for s in specs] == ['imu', 'encoders', 'tilt_estimator',
                                       'balance_controller', 'motor_driver', 'sim']
    assert '/wheel_pwm:=/emulated/wheel_pwm' in specs[-1].cmd
