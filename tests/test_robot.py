"""scripts/robot.py: the real robot's entry point (its pre-flight check, its options, its graph).

The pre-flight check runs against the emulated MPU-6050 and gpiozero's mock pins (the check
itself is unit-tested in bb_hardware/test/test_preflight.py), and against this machine, which
has neither an I2C bus nor GPIO: refused, no node started. A full run needs the robot; here the
nodes start on real devices that are absent, and the run must end with the failing node named
and every process gone.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup.launcher import balance
from bb_bringup.launcher import robot
from bb_hardware.emulated_mpu6050 import EmulatedMpu6050Bus
from bb_hardware.gpio import make_factory
from bb_hardware.mpu6050_driver import open_bus

ROBOT = os.path.join(os.path.dirname(HERE), 'scripts', 'robot.py')


class StillChip(EmulatedMpu6050Bus):
    """The emulated chip at rest (a sample before each burst read)."""

    def __init__(self, rock: float = 0.0, **kw):
        super().__init__(**kw)
        self.rock, self.k = rock, 0

    def read_i2c_block_data(self, address, register, length, force=None):
        import math
        self.k += 1
        rate = self.rock * math.sin(2 * math.pi * 2.0 * self.k * 0.005)
        self.load([0.0, 0.0, 9.80665], [0.0, rate, 0.0], 0.005)
        return super().read_i2c_block_data(address, register, length, force)


def devices(chip=None, factory=None):
    chip = chip or StillChip()
    return dict(bus_opener=lambda n: chip, pin_factory=factory or make_factory('mock'),
                preflight_sleep=lambda s: None)


def test_preflight_only_passes_on_a_still_robot():
    r = robot.run(preflight_only=True, quiet=True, **devices())
    assert r.exit_code == 0 and r.ended_by == 'preflight_only'
    assert [line.split()[:2] for line in r.preflight[1:]] == [
        ['ok', 'i2c'], ['ok', 'pins'], ['ok', 'still']]


def test_a_moving_robot_is_refused_before_any_node():
    r = robot.run(quiet=True, **devices(StillChip(rock=0.5)))
    assert r.exit_code == robot.EXIT_PREFLIGHT and r.ended_by == 'preflight'
    assert 'the robot is moving' in r.summary and 'no node was started' in r.summary


def test_a_busy_pin_is_refused():
    from gpiozero import PWMOutputDevice
    factory = make_factory('mock')
    holder = PWMOutputDevice(13, pin_factory=factory)
    try:
        r = robot.run(preflight_only=True, quiet=True, **devices(factory=factory))
    finally:
        holder.close()
    assert r.exit_code == robot.EXIT_PREFLIGHT
    assert 'GPIO 13 (right motor PWM enable)' in r.summary


def test_the_check_uses_the_parameters_the_nodes_will_get(tmp_path):
    """--param and --params-file reach the check: a bus and address that are not there."""
    params = tmp_path / 'robot.yaml'
    params.write_text('imu:\n  ros__parameters:\n    i2c_address: 105\n')
    r = robot.run(preflight_only=True, quiet=True, params_files=[str(params)], **devices())
    assert r.exit_code == robot.EXIT_PREFLIGHT and 'address 0x69' in r.summary
    r = robot.run(preflight_only=True, quiet=True, param_overrides=['imu:i2c_bus:=4'],
                  bus_opener=open_bus, pin_factory=make_factory('mock'),
                  preflight_sleep=lambda s: None)
    assert r.exit_code == robot.EXIT_PREFLIGHT and '/dev/i2c-4' in r.summary
    r = robot.run(preflight_only=True, quiet=True,
                  param_overrides=['motor_driver:left_pins:=[5, 27, 12]'], **devices())
    assert r.exit_code == robot.EXIT_PREFLIGHT and 'GPIO 5 (left encoder A)' in r.summary


def test_bad_options_are_refused():
    with pytest.raises(robot.UsageError, match='emulated'):
        robot.run(param_overrides=['imu:device:=emulated'], **devices())
    with pytest.raises(robot.UsageError, match='fall-angle'):
        robot.run(params={'balance_controller': {'fall_angle': 0.3}}, **devices())
    with pytest.raises(robot.UsageError, match='NODE'):
        robot.run(param_overrides=['sim:seed:=1'], **devices())
    assert robot.main(['--duration', '-1']) == robot.EXIT_USAGE


@pytest.mark.skipif(os.path.exists('/dev/i2c-1'), reason='this machine has an I2C bus 1')
def test_on_this_machine_the_command_line_check_refuses_and_names_the_bus():
    out = subprocess.run([sys.executable, ROBOT, '--preflight-only'], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == robot.EXIT_PREFLIGHT, out.stdout + out.stderr
    assert "REFUSED i2c   cannot open I2C bus 1 (/dev/i2c-1)" in out.stdout
    assert 'no node was started' in out.stderr


@pytest.mark.skipif(os.path.exists('/dev/i2c-1'), reason='this machine has an I2C bus 1')
def test_balance_routes_hardware_real_to_robot():
    out = subprocess.run([sys.executable, os.path.join(os.path.dirname(ROBOT), 'balance.py'),
                          '--hardware', 'real', '--duration', '3'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == robot.EXIT_PREFLIGHT, out.stdout + out.stderr
    assert 'pre-flight check' in out.stdout


def test_the_robot_graph_is_the_hardware_nodes_with_the_unchanged_estimator_and_controller(
        tmp_path):
    opts = robot.Options().validate()
    run = robot._RobotRun(opts, 0)
    specs = run.specs(str(tmp_path / 'p.yaml'))
    assert [s.name for s in specs] == ['motor_driver', 'imu', 'encoders', 'tilt_estimator',
                                       'balance_controller']
    exes = [os.path.basename(s.cmd[0]) for s in specs]
    assert exes == ['motor_driver_node', 'mpu6050_node', 'encoder_gpio_node', 'kalman_node',
                    'lqr_node']
    assert all('use_sim_time:=true' not in s.cmd for s in specs)   # the system clock
    assert all(balance.robot_yaml() in s.cmd for s in specs)


@pytest.mark.timeout(120)
def test_a_node_that_cannot_open_its_device_ends_the_run_naming_it(ros_domain, tmp_path):
    """Past the check (emulated chip, mock pins), the real nodes start on absent devices:
    the run ends with exit 3, the node and its device named, motors zeroed, nothing left."""
    r = robot.run(quiet=True, domain_id=ros_domain, log_dir=str(tmp_path / 'logs'),
                  record=str(tmp_path / 'run.mcap'), **devices())
    assert r.exit_code == robot.EXIT_NODE_FAILED, r.summary
    failed = {f['node']: f['log_tail'] for f in r.failures}
    assert set(failed) & {'imu', 'motor_driver', 'encoders'}, r.summary
    # each names its device (not, e.g., a parameter file rcl cannot parse)
    for node, device in (('imu', '/dev/i2c-1'), ('motor_driver', 'GPIO 17'),
                         ('encoders', 'GPIO 5')):
        if node in failed:
            assert device in failed[node], r.summary
    # the bag folder balance.py --record writes (same recorder), readable as rosbag2's
    assert r.recording == str(tmp_path / 'run')
    assert sorted(os.listdir(tmp_path / 'run')) == ['metadata.yaml', 'run.mcap']
    from rosbags.rosbag2 import Reader
    with Reader(tmp_path / 'run') as bag:
        topics = {c.topic for c in bag.connections}
    assert '/wheel_pwm' in topics, topics   # the launcher's own zero commands at the end


@pytest.mark.skipif(os.path.exists('/dev/i2c-1'), reason='this machine has an I2C bus 1')
def test_robot_py_needs_neither_pybullet_nor_bb_sim():
    """On the robot the simulator is not installed: robot.py must still run (the check
    refuses here for lack of the devices, not for an import)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.path.join(HERE, 'no_pybullet') + os.pathsep + env.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, ROBOT, '--preflight-only'], capture_output=True,
                         text=True, timeout=60, env=env)
    assert out.returncode == robot.EXIT_PREFLIGHT, out.stdout + out.stderr
    assert 'Traceback' not in out.stderr and 'ImportError' not in out.stderr, out.stderr
    assert 'no node was started' in out.stderr
