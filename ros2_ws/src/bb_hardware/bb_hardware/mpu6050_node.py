"""Node ``imu`` on the robot: an MPU-6050 over Linux I2C publishing ``/imu/data_raw``.

A thin shell around :class:`bb_hardware.mpu6050_driver.Mpu6050Driver`. At start-up it opens
``/dev/i2c-<i2c_bus>``, checks WHO_AM_I at ``i2c_address`` and writes the configuration
(``register_profile``: ``intended`` or the report sketch's ``report_sketch``); any failure ends
the node with one line naming the bus and the address, exit status 3. Then it reads the 14
data registers at ``sensor_rate`` and publishes each sample exactly as the simulated ``imu``
node does (bb_imu.messages.imu_message: frame ``imu_link``, no orientation, the IMU model's
per-axis variances at the read rate), stamped with the node's clock at the read.

A failed read is retried at once (``i2c_retries``); a read whose tries all failed publishes
nothing. Errors, retries and lost samples are counted and reported on ``/diagnostics``; after
``fail_after`` seconds of nothing but failed reads the device is taken as gone and the node
exits (status 3) naming bus and address.

``device: emulated`` (hardware in the loop, docs/hardware.md): the bus is an emulated MPU-6050
(bb_hardware.emulated_mpu6050, on bb_imu's noise model with this node's ``seed``) fed by the
simulator's ``/sim/imu``; each sim sample is the chip's data-ready event, so the node reads
once per sample and stamps it with the sample's time (lockstep stays deterministic).
"""

from __future__ import annotations

import math
import sys
from functools import partial

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu

from bb_common.node_params import NodeParameters
from bb_common.parameters import Param as _Param
from bb_common.parameters import ParamTable
from bb_common.stamps import stamp_ns
from bb_common.throttled_log import ThrottledLogger
from bb_hardware.emulated_mpu6050 import EmulatedMpu6050Bus
from bb_hardware.mpu6050_driver import DeviceError, Mpu6050Driver, describe, open_bus
from bb_hardware.mpu6050_registers import (DEFAULT_ADDRESS, DEFAULT_BUS, DLPF_BANDWIDTH,
                                           PROFILES, ChipConfig)
from bb_hardware.runtime import run_hardware_node, stop_with
from bb_imu.messages import IMU_FRAME_ID, imu_message
from bb_imu.mpu6050 import Mpu6050Config

DEVICES = ('i2c', 'emulated')
WARN_PERIOD = 5.0


_CHIP = ChipConfig()
# Every parameter of a driver is read at start only.
Param = partial(_Param, read_only=True)


def chip_config(values: dict) -> ChipConfig:
    """The chip's configuration from the node's parameter values (ValueError: the reason)."""
    return ChipConfig(accel_range_g=values['accel_range_g'],
                      gyro_range_dps=values['gyro_range_dps'], sample_rate=values['sensor_rate'],
                      dlpf=values['dlpf'], profile=values['register_profile'],
                      axes=tuple(values['axes']), address=values['i2c_address'])


def _chip_problem(values: dict) -> str | None:
    try:
        chip_config(values)
    except (TypeError, ValueError) as exc:
        return str(exc)
    return None


#: The imu driver's parameters (config/hardware.yaml holds the same defaults, but for the ones
#: marked yaml=False; a test checks); the chip's own rules are ChipConfig's, its cross-check.
PARAMS = ParamTable((
    Param('device', 'i2c', 'i2c (smbus2 on /dev/i2c-N) or emulated (fed by /sim/imu)',
          choices=DEVICES),
    Param('i2c_bus', DEFAULT_BUS, 'I2C bus number: /dev/i2c-<i2c_bus>', range=(0, 255)),
    Param('i2c_address', DEFAULT_ADDRESS, '7-bit I2C address (0x68, 0x69 with AD0 high)',
          range=(3, 0x77)),
    Param('sensor_rate', 200.0, 'read rate (1000 / n: the sample-rate divider)', 'Hz',
          range=(3.90625, 1000.0)),
    Param('register_profile', _CHIP.profile, 'the intended configuration or the report '
          'sketch\'s bytes and scaling', choices=PROFILES),
    Param('accel_range_g', _CHIP.accel_range_g, 'accelerometer full scale: 2, 4, 8, 16', 'g'),
    Param('gyro_range_dps', _CHIP.gyro_range_dps, 'gyro full scale: 250 .. 2000', 'deg/s'),
    Param('dlpf', _CHIP.dlpf, f'CONFIG.DLPF_CFG, 0..6 ({DLPF_BANDWIDTH})'),
    Param('axes', list(_CHIP.axes), 'chip axis along imu_link x, y, z, e.g. [-y, x, z]',
          length=3),
    Param('frame_id', IMU_FRAME_ID, 'frame_id of /imu/data_raw', yaml=False),
    Param('i2c_retries', 2, 'immediate retries of a failed read', range=(0, 10)),
    Param('fail_after', 0.5, 'time of nothing but failed reads before the node gives up', 's',
          range=(0.0, 60.0)),
    Param('diagnostics_period', 1.0, 'time between /diagnostics messages', 's', positive=True,
          yaml=False),
    Param('seed', 0, 'emulated device: seed of the IMU noise model', yaml=False),
    Param('emulated_fail_every', 0, 'emulated device: every N-th I2C transaction fails (0: none)',
          yaml=False),
    Param('emulated_fail_after', 0, 'emulated device: gone after N good reads (0: never)',
          yaml=False),
), validate=_chip_problem)


class Mpu6050Node(Node):
    """The ``imu`` node on hardware (see module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('imu', **kwargs)
        self._throttled = ThrottledLogger(self.get_logger())
        self.fatal = None
        p = NodeParameters(self, PARAMS).values     # ValueError: a refused value -> exit 2
        self.chip = chip_config(p)
        try:
            model = Mpu6050Config(seed=p['seed'], accel_range_g=self.chip.effective_accel_range_g,
                                  gyro_range_dps=self.chip.effective_gyro_range_dps)
        except ValueError as exc:
            raise ValueError(f'imu: {exc}') from exc
        self.period = 1.0 / p['sensor_rate']
        self.frame_id = p['frame_id']
        self.fail_after = p['fail_after']
        # REP-145 covariances: the IMU model's white noise + quantisation at the read rate
        self.accel_variance = model.accel_variance(self.period)
        self.gyro_variance = model.gyro_variance(self.period)
        self.emulated = p['device'] == 'emulated'
        self.bus_number = p['i2c_bus']
        if self.emulated:
            self.bus = EmulatedMpu6050Bus(model, address=DEFAULT_ADDRESS, axes=self.chip.axes,
                                          fail_every=p['emulated_fail_every'],
                                          fail_after=p['emulated_fail_after'])
            where = f'emulated {describe(self.bus_number, self.chip.address)}'
        else:
            self.bus = open_bus(self.bus_number)   # DeviceError -> exit 3
            where = describe(self.bus_number, self.chip.address)
        self.driver = Mpu6050Driver(self.bus, self.chip, bus_number=self.bus_number,
                                    retries=p['i2c_retries'])
        self.driver.probe()
        for note in self.driver.configure():
            self.get_logger().info(f'configured: {note}')
        self.published = 0
        self.temperature = math.nan
        self._reported_errors = 0
        self._last_ns = None
        self.pub = self.create_publisher(Imu, '/imu/data_raw', qos_profile_sensor_data)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        if self.emulated:
            self.create_subscription(Imu, '/sim/imu', self._on_sim_imu, qos_profile_sensor_data)
        else:
            self.create_timer(self.period, self._on_timer)
        self.get_logger().info(
            f'MPU-6050 on {where}: +-{self.chip.effective_accel_range_g} g, '
            f'+-{self.chip.effective_gyro_range_dps} deg/s, {p["sensor_rate"]:g} Hz, '
            f'profile {self.chip.profile}, axes {list(self.chip.axes)}')

    # -- reading ----------------------------------------------------------------------------
    def _on_timer(self) -> None:
        self._cycle(self.get_clock().now().to_msg())

    def _on_sim_imu(self, msg: Imu) -> None:
        """Emulation: one /sim/imu sample is one chip sample, then the data-ready read."""
        f = (msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z)
        w = (msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z)
        if not all(math.isfinite(v) for v in f + w):
            return
        t = stamp_ns(msg.header.stamp)
        last, self._last_ns = self._last_ns, t
        if last is None or t == last:
            self._last_ns = t if last is None else last
            return                     # the first sample starts the clock; repeats dropped
        if t < last:
            self.bus.reset_model()     # the sim was reset: the noise model starts again
            self.get_logger().info(f'/sim/imu stamp went back in time ({t * 1e-9:.6f} s): sim '
                                   f'reset, emulated noise model restarted')
            return
        if self.bus.load(f, w, (t - last) * 1e-9):
            self._cycle(msg.header.stamp)

    def _cycle(self, stamp) -> None:
        reading = self.driver.read()
        c = self.driver.counters
        if reading is None:
            self._throttled.warning(
                f'MPU-6050 read failed after {self.driver.retries} retries: no sample '
                f'(I2C errors so far: {c.i2c_errors})', WARN_PERIOD)
            if c.consecutive_failures * self.period >= self.fail_after:
                stop_with(self, f'imu: the MPU-6050 on '
                          f'{describe(self.bus_number, self.chip.address)} stopped answering: '
                          f'{c.consecutive_failures} reads in a row failed')
            return
        self.temperature = reading.temperature
        self.pub.publish(imu_message(stamp, reading.linear_acceleration,
                                     reading.angular_velocity, self.accel_variance,
                                     self.gyro_variance, self.frame_id))
        self.published += 1

    def _publish_diagnostics(self) -> None:
        c = self.driver.counters
        status = DiagnosticStatus()
        status.name = 'imu: MPU-6050'
        status.hardware_id = ('emulated ' if self.emulated else '') + \
            describe(self.bus_number, self.chip.address)
        if c.consecutive_failures:
            status.level, status.message = DiagnosticStatus.ERROR, 'reads failing'
        elif c.i2c_errors > self._reported_errors:
            status.level, status.message = DiagnosticStatus.WARN, 'I2C errors (retried)'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'ok'
        self._reported_errors = c.i2c_errors
        values = dict(published=self.published, reads=c.reads, i2c_errors=c.i2c_errors,
                      retries=c.retries, failed_reads=c.failed_reads,
                      consecutive_failures=c.consecutive_failures, saturated=c.saturated,
                      temperature_c=round(self.temperature, 2))
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        out = DiagnosticArray()
        out.header.stamp = self.get_clock().now().to_msg()
        out.status = [status]
        self.diag_pub.publish(out)

    def destroy_node(self):
        try:
            self.bus.close()
        finally:
            super().destroy_node()


def main(args=None):
    sys.exit(run_hardware_node(Mpu6050Node, args))


if __name__ == '__main__':
    main()
