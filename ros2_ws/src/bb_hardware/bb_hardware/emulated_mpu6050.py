"""An emulated MPU-6050 behind smbus2's interface, fed with ideal motion (pure Python).

:class:`EmulatedMpu6050Bus` is a register file that answers ``read_byte_data``,
``write_byte_data``, ``read_i2c_block_data`` and ``close`` like ``smbus2.SMBus`` with one
MPU-6050 on it, so :class:`bb_hardware.mpu6050_driver.Mpu6050Driver` runs unchanged on it.

- At power-up the chip sleeps (PWR_MGMT_1 = 0x40) and WHO_AM_I reads 0x68. A transaction to
  another address fails with ``OSError`` (errno ENXIO, as Linux i2c-dev reports a NACK).
- :meth:`EmulatedMpu6050Bus.load` is the chip taking a sample: the ideal specific force and
  angular velocity in imu_link are turned into the chip frame (``axes``), and bb_imu's MPU-6050
  model (bias, drift, noise, quantisation, saturation: the simulated ``imu`` node's model, same
  seed, same sequences) gives the register counts for the full scales that GYRO_CONFIG and
  ACCEL_CONFIG now select. A sleeping chip takes no samples.
- Fault injection: ``fail_every = N`` makes every N-th transaction fail (intermittent),
  ``fail_after = N`` removes the device after N good burst reads (every transaction fails).
"""

from __future__ import annotations

import errno

import numpy as np

from bb_hardware.mpu6050_registers import (ACCEL_CONFIG, ACCEL_XOUT_H, AXES, DEFAULT_ADDRESS,
                                           GYRO_CONFIG, PWR_MGMT_1, WHO_AM_I, WHO_AM_I_VALUE,
                                           RawFrame, encode_burst, link_to_chip,
                                           range_from_registers, temperature_raw)
from bb_imu.mpu6050 import Mpu6050, Mpu6050Config

REGISTERS = 0x76
SLEEP = 0x40


class EmulatedMpu6050Bus:
    """One emulated MPU-6050 on an emulated I2C bus (see module docstring)."""

    def __init__(self, model_config: Mpu6050Config | None = None, address: int = DEFAULT_ADDRESS,
                 axes=AXES, temperature: float = 25.0, fail_every: int = 0,
                 fail_after: int = 0):
        self.address = int(address)
        self.axes = tuple(axes)
        self.temperature = float(temperature)
        self.fail_every = int(fail_every)
        self.fail_after = int(fail_after)
        self._model_config = model_config or Mpu6050Config()
        self.regs = bytearray(REGISTERS)
        self.regs[WHO_AM_I] = WHO_AM_I_VALUE
        self.regs[PWR_MGMT_1] = SLEEP
        self.model: Mpu6050 | None = None
        self._ranges = None
        self.transactions = 0
        self.burst_reads = 0
        self.samples = 0
        self.gone = False
        self.last_sample = None     # the model's ImuSample of the last load (tests)

    # -- the bus side (smbus2.SMBus subset) --------------------------------------------------
    def _transaction(self, address: int) -> None:
        self.transactions += 1
        if self.gone or address != self.address:
            raise OSError(errno.ENXIO, f'No such device or address (0x{address:02X})')
        if self.fail_every and self.transactions % self.fail_every == 0:
            raise OSError(errno.EREMOTEIO, 'Remote I/O error (injected)')

    def read_byte_data(self, address: int, register: int, force=None) -> int:
        self._transaction(address)
        return self.regs[register]

    def write_byte_data(self, address: int, register: int, value: int, force=None) -> None:
        self._transaction(address)
        if register == WHO_AM_I:
            return   # read-only
        self.regs[register] = int(value) & 0xFF

    def read_i2c_block_data(self, address: int, register: int, length: int,
                            force=None) -> list[int]:
        self._transaction(address)
        if self.fail_after and self.burst_reads >= self.fail_after:
            self.gone = True
            raise OSError(errno.ENXIO, 'No such device or address (device removed)')
        self.burst_reads += 1
        return list(self.regs[register:register + length])

    def close(self) -> None:
        pass

    # -- the chip side -----------------------------------------------------------------------
    @property
    def asleep(self) -> bool:
        return bool(self.regs[PWR_MGMT_1] & SLEEP)

    def ranges(self) -> tuple[int, int]:
        """(accel g, gyro deg/s) the configuration registers select now."""
        return range_from_registers(self.regs[GYRO_CONFIG], self.regs[ACCEL_CONFIG])

    def load(self, specific_force, angular_velocity, dt: float) -> bool:
        """Take one sample of the ideal motion (imu_link, SI) after ``dt`` s; False if asleep."""
        if self.asleep:
            return False
        ranges = self.ranges()
        if self.model is None or ranges != self._ranges:
            import dataclasses
            cfg = dataclasses.replace(self._model_config, accel_range_g=ranges[0],
                                      gyro_range_dps=ranges[1])
            self.model = Mpu6050(cfg)
            self._ranges = ranges
        f = link_to_chip(np.asarray(specific_force, dtype=float), self.axes)
        w = link_to_chip(np.asarray(angular_velocity, dtype=float), self.axes)
        sample = self.model.sample(f, w, dt)
        frame = RawFrame(sample.accel_raw, temperature_raw(self.temperature), sample.gyro_raw)
        self.regs[ACCEL_XOUT_H:ACCEL_XOUT_H + 14] = encode_burst(frame)
        self.last_sample = sample
        self.samples += 1
        return True

    def reset_model(self) -> None:
        """The sim was reset: the noise model starts again as at power-up (same sequences)."""
        if self.model is not None:
            self.model.reset()
