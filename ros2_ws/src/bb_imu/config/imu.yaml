# Defaults of the bb_imu nodes (equal to the code defaults: test_imu_config.py checks).
# SI units. Where each figure comes from: docs/sensors.md.
imu:
  ros__parameters:
    seed: 0
    accel_range_g: 2                  # +-2 g, 16384 LSB/g (the report's LQR sketch)
    gyro_range_dps: 1000              # +-1000 deg/s, 32.8 LSB/(deg/s) (the report's LQR sketch)
    accel_noise_density: 3.9305e-3    # m/s^2/sqrt(Hz): var(atan2(-ax, az)) = 0.0527 deg^2 at 200 Hz
    gyro_noise_density: 8.7266e-5     # rad/s/sqrt(Hz): datasheet 0.005 deg/s/sqrt(Hz)
    accel_bias: [0.0, 0.0, 0.0]       # m/s^2
    gyro_bias: [8.727e-4, 1.7453e-3, -5.236e-4]  # rad/s: 0.05, 0.1, -0.03 deg/s
    gyro_bias_sigma: 0.0              # rad/s: extra random constant bias drawn from the seed
    gyro_bias_random_walk: 1.0e-4     # rad/s/sqrt(s)
    frame_id: imu_link
encoders:
  ros__parameters:
    counts_per_rev: 562               # rising edges of channel A only, as the report decoded
    reverse_edge_offset: 0.5          # ticks: the report's rising-edge-of-A decoder; 0.0 with 2248 (full quadrature)
    speed_window: 10                  # samples (the report: 10 loop iterations)
