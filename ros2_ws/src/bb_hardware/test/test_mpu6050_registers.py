"""Register-level tests of the MPU-6050 driver core: hand-computed frames, configuration
writes, the emulated chip behind the SMBus interface, and I2C fault injection."""

import errno
import math

import numpy as np
import pytest

from bb_hardware.emulated_mpu6050 import EmulatedMpu6050Bus
from bb_hardware.mpu6050_driver import DeviceError, Mpu6050Driver
from bb_hardware.mpu6050_registers import (ACCEL_CONFIG, CONFIG, GYRO_CONFIG, PWR_MGMT_1,
                                           PWR_MGMT_2, SMPLRT_DIV, ChipConfig, RawFrame,
                                           axis_map, convert, decode_burst, encode_burst)
from bb_imu.mpu6050 import Mpu6050, Mpu6050Config

G0 = 9.80665
DEG = math.pi / 180

# Hand-made frame: ax = 0x4000 = +16384 (+1 g at +-2 g), ay = 0xC000 = -16384 (-1 g),
# az = 0x7FFF (full scale), T = 0xF0B0 = -3920 (25.0 C), gx = 0x0020 = +32, gy = 0xFFE0 = -32,
# gz = 0x8000 = -32768 (full scale).
FRAME = bytes([0x40, 0x00, 0xC0, 0x00, 0x7F, 0xFF, 0xF0, 0xB0,
               0x00, 0x20, 0xFF, 0xE0, 0x80, 0x00])


def test_burst_decoding_byte_order_sign_scale_and_saturation():
    raw = decode_burst(FRAME)
    assert raw.accel.tolist() == [16384, -16384, 32767]
    assert raw.temperature == -3920
    assert raw.gyro.tolist() == [32, -32, -32768]
    r = convert(raw, ChipConfig())    # +-2 g, +-1000 deg/s
    assert r.linear_acceleration[0] == pytest.approx(G0, abs=1e-12)
    assert r.linear_acceleration[1] == pytest.approx(-G0, abs=1e-12)
    assert r.linear_acceleration[2] == pytest.approx(32767 / 16384 * G0)   # 1.99994 g
    assert r.angular_velocity[0] == pytest.approx(32 / 32.8 * DEG)
    assert r.angular_velocity[1] == pytest.approx(-32 / 32.8 * DEG)
    assert r.angular_velocity[2] == pytest.approx(-32768 / 32.8 * DEG)     # -999.0 deg/s
    assert r.temperature == pytest.approx(-3920 / 340 + 36.53)
    assert r.accel_saturated.tolist() == [False, False, True]
    assert r.gyro_saturated.tolist() == [False, False, True]
    assert encode_burst(raw) == FRAME
    # other full scales: the same counts, other sensitivities
    r = convert(raw, ChipConfig(accel_range_g=16, gyro_range_dps=250))
    assert r.linear_acceleration[0] == pytest.approx(16384 / 2048 * G0)
    assert r.angular_velocity[0] == pytest.approx(32 / 131 * DEG)
    with pytest.raises(ValueError, match='14 bytes'):
        decode_burst(FRAME[:12])


def test_intended_configuration_writes():
    writes = [(w.address, w.register, w.value) for w in ChipConfig().writes()]
    assert writes == [(0x68, PWR_MGMT_1, 0x01), (0x68, PWR_MGMT_2, 0x00),
                      (0x68, SMPLRT_DIV, 4), (0x68, CONFIG, 0x02),
                      (0x68, GYRO_CONFIG, 0x10), (0x68, ACCEL_CONFIG, 0x00)]
    assert ChipConfig(sample_rate=100.0, address=0x69).writes()[2].value == 9
    with pytest.raises(ValueError, match='sample_rate'):
        ChipConfig(sample_rate=300.0)
    with pytest.raises(ValueError, match='profile'):
        ChipConfig(profile='nonsense')


def test_report_sketch_profile_writes_the_sketch_bytes_and_reads_with_its_slip():
    cfg = ChipConfig(profile='report_sketch')
    writes = [(w.address, w.register, w.value) for w in cfg.writes()]
    assert writes == [(0x68, SMPLRT_DIV, 0x00), (0x1A, 0x00, 0x00), (0x68, PWR_MGMT_1, 0x00),
                      (0x68, PWR_MGMT_2, 0x00), (0x68, GYRO_CONFIG, 0x02),
                      (0x68, ACCEL_CONFIG, 0x00)]
    # 0x02 leaves FS_SEL 0 (+-250 deg/s: 131 LSB/(deg/s)); the LQR sketch divides by 32.768
    bus = EmulatedMpu6050Bus(Mpu6050Config(accel_noise_density=0.0, gyro_noise_density=0.0,
                                           gyro_bias=(0, 0, 0), gyro_bias_random_walk=0.0))
    drv = Mpu6050Driver(bus, cfg, bus_number=1)
    drv.probe()
    notes = drv.configure()
    assert any('failed as in the sketch' in n for n in notes), notes
    assert bus.ranges() == (2, 250)
    bus.load((0, 0, 9.81), (0.0, 100 * DEG, 0.0), 0.005)
    assert bus.last_sample.gyro_raw[1] == 13100                    # 100 deg/s * 131
    r = drv.read()
    assert math.degrees(r.angular_velocity[1]) == pytest.approx(13100 / 32.768)   # 399.8
    assert math.degrees(r.angular_velocity[1]) / 100 == pytest.approx(4.0, rel=1e-3)


def test_axis_mapping_is_a_rotation_and_its_inverse():
    for axes in (('x', 'y', 'z'), ('-y', 'x', 'z'), ('y', '-x', 'z'), ('z', 'x', 'y')):
        cfg = ChipConfig(axes=axes)
        raw = RawFrame(np.array([100, 200, 300]), 0, np.array([-1, -2, -3]))
        r = convert(raw, cfg)
        index, sign, _ = axis_map(axes)
        assert np.allclose(r.linear_acceleration, sign * raw.accel[index] * cfg.accel_lsb)
    # the report's board: chip X along the axle (left), so the pitch rate is gyro X
    r = convert(RawFrame(np.array([0, 0, 0]), 0, np.array([328, 0, 0])),
                ChipConfig(axes=('-y', 'x', 'z')))
    assert r.angular_velocity[1] == pytest.approx(10 * DEG)
    for bad in (('x', 'x', 'z'), ('x', 'y'), ('x', 'y', '-z'), ('x', 'y', 'w')):
        with pytest.raises(ValueError, match='axes'):
            ChipConfig(axes=bad)


def rocking(k):
    theta = 0.05 * math.sin(0.3 * k)
    rate = 3.0 * math.cos(0.3 * k)
    return (-9.81 * math.sin(theta), 0.0, 9.81 * math.cos(theta)), (0.0, rate, 0.0)


def test_emulated_chip_through_the_driver_equals_the_imu_model_bit_for_bit():
    model_cfg = Mpu6050Config(seed=5)
    bus = EmulatedMpu6050Bus(model_cfg)
    drv = Mpu6050Driver(bus, ChipConfig(), bus_number=1)
    assert drv.probe() == 0x68
    assert bus.load(*rocking(0), 0.005) is False       # asleep until configured
    drv.configure()
    assert bus.regs[PWR_MGMT_1] == 0x01 and bus.regs[GYRO_CONFIG] == 0x10
    model = Mpu6050(model_cfg)
    for k in range(200):
        f, w = rocking(k)
        assert bus.load(f, w, 0.005)
        expected = model.sample(f, w, 0.005)
        r = drv.read()
        assert np.array_equal(r.linear_acceleration, expected.linear_acceleration)
        assert np.array_equal(r.angular_velocity, expected.angular_velocity)
        assert r.temperature == pytest.approx(25.0, abs=0.01)


def test_a_mounting_other_than_imu_link_comes_back_in_imu_link():
    quiet = Mpu6050Config(accel_noise_density=0.0, gyro_noise_density=0.0,
                          gyro_bias=(0, 0, 0), gyro_bias_random_walk=0.0)
    axes = ('-y', 'x', 'z')
    bus = EmulatedMpu6050Bus(quiet, axes=axes)
    drv = Mpu6050Driver(bus, ChipConfig(axes=axes), bus_number=1)
    drv.probe()
    drv.configure()
    f, w = (-1.0, 0.5, 9.7), (0.1, -2.0, 0.3)
    bus.load(f, w, 0.005)
    r = drv.read()
    cfg = ChipConfig()
    assert np.allclose(r.linear_acceleration, f, atol=cfg.accel_lsb / 2 + 1e-12)
    assert np.allclose(r.angular_velocity, w, atol=cfg.gyro_lsb / 2 + 1e-12)
    assert bus.last_sample.angular_velocity[0] == pytest.approx(-2.0, abs=cfg.gyro_lsb)  # chip X


def test_missing_device_wrong_chip_and_failed_configuration_name_bus_and_address():
    bus = EmulatedMpu6050Bus()
    with pytest.raises(DeviceError, match=r'I2C bus 3 \(/dev/i2c-3\), address 0x69'):
        Mpu6050Driver(bus, ChipConfig(address=0x69), bus_number=3).probe()
    bus.regs[0x75] = 0x70     # an MPU-6500 says 0x70
    with pytest.raises(DeviceError, match='WHO_AM_I.*0x70'):
        Mpu6050Driver(bus, ChipConfig(), bus_number=1).probe()


def test_intermittent_i2c_errors_are_counted_retried_and_never_give_a_stale_sample():
    model_cfg = Mpu6050Config(seed=2)
    bus = EmulatedMpu6050Bus(model_cfg)
    drv = Mpu6050Driver(bus, ChipConfig(), bus_number=1, retries=2)
    drv.probe()
    drv.configure()
    bus.fail_every = 3        # every third transaction NACKs
    model = Mpu6050(model_cfg)
    for k in range(60):
        f, w = rocking(k)
        bus.load(f, w, 0.005)
        expected = model.sample(f, w, 0.005)
        r = drv.read()          # a retry reads the same fresh registers
        assert r is not None
        assert np.array_equal(r.angular_velocity, expected.angular_velocity)
    c = drv.counters
    # 90 transactions for 60 samples: every third failed and was retried once
    assert c.reads == 60 and c.i2c_errors == 30 and c.retries == 30 and c.failed_reads == 0
    # without retries a failed read gives nothing, not the previous sample
    drv.retries = 0
    outcomes = []
    for k in range(60, 90):
        bus.load(*rocking(k), 0.005)
        outcomes.append(drv.read())
    assert sum(o is None for o in outcomes) == 10 and drv.counters.failed_reads == 10
    values = [tuple(o.angular_velocity) for o in outcomes if o is not None]
    assert len(set(values)) == len(values)     # each sample new (the rate changes every step)


def test_a_device_that_goes_away_fails_every_read_and_is_reported():
    bus = EmulatedMpu6050Bus(fail_after=5)
    drv = Mpu6050Driver(bus, ChipConfig(), bus_number=1, retries=1)
    drv.probe()
    drv.configure()
    results = []
    for k in range(10):
        bus.load(*rocking(k), 0.005)
        results.append(drv.read())
    assert all(r is not None for r in results[:5]) and all(r is None for r in results[5:])
    assert drv.counters.consecutive_failures == 5
    with pytest.raises(OSError) as info:
        bus.read_byte_data(0x68, 0x75)
    assert info.value.errno == errno.ENXIO
