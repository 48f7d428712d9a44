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
