"""The ``--hardware`` part of the launcher: which nodes replace the simulated sensors.

``emulated`` (hardware in the loop, docs/hardware.md): the three bb_hardware driver nodes run
with ``device: emulated``. Each builds its emulated device in its own process and bridges it to
the simulator's topics:

- ``imu`` (mpu6050_node): an emulated MPU-6050 register device behind the SMBus interface,
  loaded from ``/sim/imu`` through bb_imu's noise model; the driver reads it over the same code
  path as a real chip and publishes ``/imu/data_raw``;
- ``encoders`` (encoder_gpio_node): gpiozero mock pins whose A/B edges are made from the wheel
  angles of ``/sim/joint_states``; the decoder counts them and publishes ``/joint_states``;
- ``motor_driver`` (motor_driver_node): takes ``/wheel_pwm`` from the controller, sets mock
  direction and PWM pins, reads them back and publishes the duty they drive on
  ``/emulated/wheel_pwm``, which the simulator is remapped to listen to instead of /wheel_pwm.

The estimator and the controller are the very nodes of a simulated run.
"""

from __future__ import annotations

import os

MODES = ('emulated', 'real')
EMULATED_COMMAND_TOPIC = '/emulated/wheel_pwm'

#: node name -> (package, executable) of the hardware drivers
DRIVERS = {
    'imu': ('bb_hardware', 'mpu6050_node'),
    'encoders': ('bb_hardware', 'encoder_gpio_node'),
    'motor_driver': ('bb_hardware', 'motor_driver_node'),
}


def node_table(table: list, mode: str | None) -> list:
    """The launcher's (name, (package, executable)) table with the drivers in (sim last)."""
    if not mode:
        return table
    out = [(name, DRIVERS.get(name, exe)) for name, exe in table if name != 'sim']
    out.insert(len(out), ('motor_driver', DRIVERS['motor_driver']))
    return out + [entry for entry in table if entry[0] == 'sim']


def parameters(mode: str | None) -> dict:
    """{node: {parameter: value}} the drivers need in ``mode``."""
    if mode != 'emulated':
        return {}
    return {name: {'device': 'emulated'} for name in DRIVERS} | {
        'motor_driver': {'device': 'emulated', 'emulated_topic': EMULATED_COMMAND_TOPIC}}


def node_arguments(name: str, mode: str | None) -> list[str]:
    """Extra ROS arguments of node ``name``: the sim listens to the emulated motor pins."""
    if mode == 'emulated' and name == 'sim':
        return ['-r', f'/wheel_pwm:={EMULATED_COMMAND_TOPIC}']
    return []


def startup_nodes(nodes: tuple, mode: str | None) -> tuple:
    """The nodes the sim waits for in lockstep (the motor driver too, with hardware)."""
    return nodes + ('motor_driver',) if mode else nodes


# -- a real robot (scripts/robot.py) ---------------------------------------------------------
#: The hardware nodes' own parameter file (installed share/bb_hardware/config/hardware.yaml).
HARDWARE_CONFIG = ('bb_hardware', 'config/hardware.yaml')


def robot_node_table(estimator: tuple, controller: tuple) -> list:
    """The real robot's (name, (package, executable)): the motor driver first (its pins at
    zero before anything can command them), the sensors, the estimator, the controller."""
    return [('motor_driver', DRIVERS['motor_driver']), ('imu', DRIVERS['imu']),
            ('encoders', DRIVERS['encoders']), ('tilt_estimator', estimator),
            ('balance_controller', controller)]


def hardware_config_path() -> str:
    """The installed hardware.yaml."""
    from ament_index_python.packages import get_package_share_directory
    pkg, rel = HARDWARE_CONFIG
    return os.path.join(get_package_share_directory(pkg), rel)


def node_parameters(files: list[str], overrides: dict) -> dict:
    """{node: {parameter: value}} of the hardware nodes as they will start: hardware.yaml,
    then each of ``files`` (``/**`` sections too), then ``overrides``; what the pre-flight
    check must check."""
    import yaml
    out = {name: {} for name in DRIVERS}
    for path in [hardware_config_path(), *files]:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f) or {}
        for key, section in doc.items():
            node = str(key).lstrip('/')
            values = (section or {}).get('ros__parameters') or {}
            for name in (out if node in ('**', '*') else [node] if node in out else []):
                out[name].update(values)
    for node, values in (overrides or {}).items():
        if node in out:
            out[node].update(values)
    return out


def preflight_config(params: dict):
    """bb_hardware.preflight.PreflightConfig from :func:`node_parameters`' result."""
    from bb_hardware.mpu6050_registers import ChipConfig
    from bb_hardware.preflight import PreflightConfig
    imu, motors, enc = params['imu'], params['motor_driver'], params['encoders']
    chip = ChipConfig(**{k: v for k, v in (
        ('accel_range_g', imu.get('accel_range_g')), ('gyro_range_dps', imu.get('gyro_range_dps')),
        ('sample_rate', imu.get('sensor_rate')), ('dlpf', imu.get('dlpf')),
        ('profile', imu.get('register_profile')),
        ('axes', tuple(imu['axes']) if imu.get('axes') else None),
        ('address', imu.get('i2c_address'))) if v is not None})
    cfg = PreflightConfig(chip=chip)
    cfg.i2c_bus = int(imu.get('i2c_bus', cfg.i2c_bus))
    cfg.i2c_address = int(imu.get('i2c_address', cfg.i2c_address))
    cfg.motor_pins = {side: tuple(motors.get(f'{side}_pins', cfg.motor_pins[side]))
                      for side in ('left', 'right')}
    cfg.encoder_pins = {side: tuple(enc.get(f'{side}_pins', cfg.encoder_pins[side]))
                        for side in ('left', 'right')}
    cfg.pwm_frequency = float(motors.get('pwm_frequency', cfg.pwm_frequency))
    cfg.encoder_pull = str(enc.get('encoder_pull', cfg.encoder_pull))
    return cfg
