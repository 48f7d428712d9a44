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


#: Real time at x1 (free-running: the sim steps on the wall clock and never waits for an answer),
#: as a user runs it. Whether it stays up depends on the CPU share the graph gets on this shared
#: 2-core machine, which a test cannot control (docs/hardware.md, "Real time at x1": 8 of 10 at
#: load 5-9 from other sessions, 10 of 10 when the graph's processes had the CPU first), so the
#: test is tried at most twice, as tests/test_live.py's x1 runs are. The run that never released
#: (no /joint_states at all) was the encoder node hanging on its first sample: fixed.
REAL_TIME_RATE = 1.0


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
