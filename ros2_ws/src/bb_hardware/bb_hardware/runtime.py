"""How the hardware nodes run: bb_common's node runner, plus a clear exit for a device error.

A :class:`~bb_hardware.mpu6050_driver.DeviceError` while the node is built (no bus, no device,
pins unavailable), or one a running node records in ``node.fatal`` before asking itself to
stop (:func:`stop_with`), ends the process with :data:`EXIT_DEVICE` and one line naming the
device. A SIGTERM/SIGINT stop is the runner's (status 0).
"""

from __future__ import annotations

import signal
import sys

from bb_common.node_runtime import run_node
from bb_hardware.mpu6050_driver import DeviceError

EXIT_DEVICE = 3


def stop_with(node, message: str) -> None:
    """From a callback: record why the node must end, and stop its spin as SIGTERM would."""
    node.get_logger().error(message)
    node.fatal = message
    signal.raise_signal(signal.SIGTERM)


def _device_status(node, status: int) -> int:
    """EXIT_DEVICE (the device named) if the node stopped itself for a device error."""
    fatal = getattr(node, 'fatal', None)
    if fatal:
        print(f'[ERROR] {fatal}', file=sys.stderr)
        return EXIT_DEVICE
    return status


def run_hardware_node(node_class, args=None) -> int:
    try:
        return run_node(node_class, args, finish=_device_status)
    except DeviceError as exc:
        print(f'[ERROR] {exc}', file=sys.stderr)
        return EXIT_DEVICE
