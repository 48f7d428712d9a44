# Defaults of the bb_hardware nodes (equal to the code defaults: test_hardware_config.py checks).
# Pins are BCM numbers; docs/hardware.md has the wiring table.
imu:
  ros__parameters:
    device: i2c                 # or emulated (fed by /sim/imu)
    i2c_bus: 1                  # /dev/i2c-1
    i2c_address: 104            # 0x68 (AD0 low)
    sensor_rate: 200.0          # Hz; SMPLRT_DIV = 1000 / rate - 1
    register_profile: intended  # or report_sketch (the report's MPUsetup bytes and scaling)
    accel_range_g: 2
    gyro_range_dps: 1000
    dlpf: 2                     # 94/98 Hz
    axes: ['x', 'y', 'z']       # (quoted: rcl reads a bare y as a bool) chip axis along imu_link x, y, z
    i2c_retries: 2
    fail_after: 0.5             # s of failed reads before the node exits (status 3)
motor_driver:
  ros__parameters:
    device: gpio
    left_pins: [17, 27, 12]     # IN1, IN2, EN (PWM)
    right_pins: [23, 24, 13]
    left_invert: false
    right_invert: false
    pwm_frequency: 1000.0       # Hz
    dead_zone_offset: 0.0       # duty added to non-zero commands (the report's sketch)
    command_timeout: 0.1        # s
encoders:
  ros__parameters:
    device: gpio
    left_pins: [5, 6]           # A, B
    right_pins: [16, 26]
    left_invert: false
    right_invert: false
    encoder_pull: up
    decoding: x1                # x1 (562), x4 (2248), report (562, the report's interrupt)
    counts_per_rev: 562
    speed_window: 10
    sensor_rate: 200.0
