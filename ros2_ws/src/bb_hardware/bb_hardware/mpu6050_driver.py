"""The MPU-6050 driver over an SMBus (pure Python: no rclpy).

:class:`Mpu6050Driver` talks to anything with smbus2's ``SMBus`` methods ``read_byte_data``,
``write_byte_data`` and ``read_i2c_block_data``: the real ``smbus2.SMBus`` on ``/dev/i2c-N``
(:func:`open_bus`), or :class:`bb_hardware.emulated_mpu6050.EmulatedMpu6050Bus`.

Errors. A missing bus or a device that does not answer (or answers with the wrong WHO_AM_I) at
start-up raises :class:`DeviceError`, whose message names the bus and the address (the
start-up transactions are retried as reads are). A failed
read (``OSError``: a NACK, a bus timeout) is counted and retried at once up to ``retries``
times; if every try fails, :meth:`Mpu6050Driver.read` returns ``None`` (no sample: never the
previous one again, never a made-up one). ``consecutive_failures`` tells the node when the
device has gone for good.
"""

from __future__ import annotations

import dataclasses

from bb_hardware.mpu6050_registers import (ACCEL_XOUT_H, BURST_LENGTH, WHO_AM_I,
                                           WHO_AM_I_VALUE, ChipConfig, Reading, convert,
                                           decode_burst)


class DeviceError(RuntimeError):
    """The device cannot be used (missing bus, no answer, wrong chip, gone for good)."""


def describe(bus_number, address: int) -> str:
    return f'I2C bus {bus_number} (/dev/i2c-{bus_number}), address 0x{address:02X}'


def open_bus(bus_number: int):
    """``smbus2.SMBus(bus_number)``, or :class:`DeviceError` naming the bus."""
    import smbus2
    try:
        return smbus2.SMBus(int(bus_number))
    except (OSError, ValueError) as exc:
        raise DeviceError(f'cannot open I2C bus {bus_number} (/dev/i2c-{bus_number}): {exc} '
                          f'(is I2C enabled, and may this user open it?)') from exc


@dataclasses.dataclass
class DriverCounters:
    reads: int = 0                 # burst reads that returned a sample
    i2c_errors: int = 0            # OSErrors of burst reads (every try counted)
    retries: int = 0               # tries after a failed one
    failed_reads: int = 0          # reads that returned no sample (every try failed)
    consecutive_failures: int = 0  # failed reads since the last good one
    saturated: int = 0             # samples with an axis at full scale


class Mpu6050Driver:
    """Probe, configure and read one MPU-6050 (see module docstring)."""

    def __init__(self, bus, config: ChipConfig, bus_number=None, retries: int = 2):
        if int(retries) < 0:
            raise ValueError(f'retries must be >= 0, got {retries!r}')
        self.bus = bus
        self.config = config
        self.bus_number = bus_number
        self.retries = int(retries)
        self.counters = DriverCounters()
        self.notes: list[str] = []      # what configure() wrote, and what failed on purpose

    @property
    def where(self) -> str:
        return describe(self.bus_number, self.config.address)

    def _retrying(self, call, *args):
        """``call(*args)``, retried up to ``retries`` times on OSError (each one counted)."""
        for attempt in range(self.retries + 1):
            if attempt:
                self.counters.retries += 1
            try:
                return call(*args)
            except OSError:
                self.counters.i2c_errors += 1
                if attempt == self.retries:
                    raise

    def probe(self) -> int:
        """Read WHO_AM_I; :class:`DeviceError` unless it is an MPU-6050's 0x68."""
        try:
            who = self._retrying(self.bus.read_byte_data, self.config.address, WHO_AM_I)
        except OSError as exc:
            raise DeviceError(f'no device answers on {self.where}: {exc}') from exc
        if who != WHO_AM_I_VALUE:
            raise DeviceError(f'the device on {self.where} is not an MPU-6050: WHO_AM_I '
                              f'(0x75) = 0x{who:02X}, expected 0x{WHO_AM_I_VALUE:02X}')
        return who

    def configure(self) -> list[str]:
        """Write the configuration (:meth:`ChipConfig.writes`); return what was done.

        The intended writes are read back and checked. The sketch's stray write to device 0x1A
        is made too, and its failure (no device there) noted, as the sketch ignored it.
        """
        notes = []
        for w in self.config.writes():
            to_chip = w.address == self.config.address
            try:
                if to_chip:
                    self._retrying(self.bus.write_byte_data, w.address, w.register, w.value)
                else:   # the sketch's stray write: once, as the sketch made it
                    self.bus.write_byte_data(w.address, w.register, w.value)
            except OSError as exc:
                if to_chip:
                    raise DeviceError(f'configuring {self.where}: writing 0x{w.value:02X} to '
                                      f'register 0x{w.register:02X} failed: {exc}') from exc
                notes.append(f'{w.what}: failed as in the sketch ({exc})')
                continue
            if to_chip and self.config.profile == 'intended':
                try:
                    back = self._retrying(self.bus.read_byte_data, w.address, w.register)
                except OSError as exc:
                    raise DeviceError(f'configuring {self.where}: reading back register '
                                      f'0x{w.register:02X} failed: {exc}') from exc
                if back != w.value:
                    raise DeviceError(f'configuring {self.where}: register 0x{w.register:02X} '
                                      f'reads 0x{back:02X} after writing 0x{w.value:02X}')
            notes.append(w.what)
        self.notes = notes
        return notes

    def read(self) -> Reading | None:
        """One 14-byte burst read at ACCEL_XOUT_H, converted; ``None`` if every try failed."""
        c = self.counters
        for attempt in range(self.retries + 1):
            if attempt:
                c.retries += 1
            try:
                data = self.bus.read_i2c_block_data(self.config.address, ACCEL_XOUT_H,
                                                    BURST_LENGTH)
            except OSError:
                c.i2c_errors += 1
                continue
            if len(data) != BURST_LENGTH:   # a short read is an error too, not a sample
                c.i2c_errors += 1
                continue
            reading = convert(decode_burst(data), self.config)
            c.reads += 1
            c.consecutive_failures = 0
            if reading.saturated:
                c.saturated += 1
            return reading
        c.failed_reads += 1
        c.consecutive_failures += 1
        return None
