# Defaults of the tilt estimator nodes (kalman_node, complementary_node, model_kalman_node; node name
# tilt_estimator). Equal to the code defaults in bb_kalman/settings.py (a unit test checks).
# SI units, radians. The Kalman tuning is the report's (degree units) times (pi/180)^2, which keeps
# every ratio and so the filter's gain: see docs/estimation.md.
# Each node declares only the parameters of its own filter and ignores the others.
tilt_estimator:
  ros__parameters:
    init_samples: 50                 # stationary start-up samples (report: 50)
    init_max_rate_std: 0.05          # rad/s; a start-up with more gyro spread (motion) restarts
    init_max_tilt: 0.785             # rad; a start-up on a body tilted more (fallen) restarts
    max_gap: 0.1                     # s; a longer gap is coasted over (start-up: restarted)
    stamp_tolerance: 0.1             # s; a stamp this far off the node's clock is dropped
    accel_range_g: 2.0               # MPU-6050 accelerometer full scale [g]
    gyro_range_dps: 1000.0           # MPU-6050 gyro full scale [deg/s]
    allow_unsafe_tuning: false       # true: accept a tuning bb_kalman.tuning refuses
    # Kalman filter (kalman_node)
    q_angle: 9.138522593601256e-06   # rad^2/s       = 0.03 deg^2/s   (report's Q_angle)
    q_bias: 3.0461741978670857e-06   # (rad/s)^2/s   = 0.01 (deg/s)^2/s (report's Q_gyro)
    r_measure: 1.5230870989335429e-05  # rad^2       = 0.05 deg^2     (report's R)
    p0: 0.0015230870989335428        # rad^2         = 5 deg^2        (report's sketch P_00, P_11)
    # Complementary filter (complementary_node)
    time_constant: 0.0844            # s; 1 - beta = K0 of the Kalman filter at 200 Hz
    # Full-state model Kalman filter (model_kalman_node): stated figures, docs/estimation.md
    accel_noise_density: 0.00392266          # m/s^2/sqrt(Hz) = 400 ug/sqrt(Hz) (MPU-6050 datasheet)
    gyro_noise_density: 8.726646259971648e-05  # rad/s/sqrt(Hz) = 0.005 deg/s/sqrt(Hz) (datasheet)
    bias_walk: 0.0017453292519943296         # rad/s/sqrt(s) = sqrt(report's Q_gyro 0.01 (deg/s)^2/s)
    encoder_counts_per_rev: 562              # the report's encoders (tick 11.2 mrad)
    voltage_sigma: 0.013584712216226489      # V = (12 V / 255) / sqrt(12): 8-bit PWM
    force_density: 0.003                     # N/sqrt(Hz): model error measured against the plant
    gate: 16.0                               # chi-square gate per component (4 sigma)
    max_rejections: 40                       # rejected accelerometer samples in a row, then use
    command_delay: 0.005                     # s: longest from a sample to its command at the motors (live; lockstep 0)
    command_timeout: 0.1                     # s: an older /wheel_pwm counts as 0 V
    motor_dead_zone: 0.0                     # the robot's drive: ideal motors (the report's: 0.0392 = 10/255)
    gear_backlash: 0.0                       # rad, total gear play (the report's drive train: 0.05)
    joint_state_wait: 0.0                    # s wall an IMU sample waits for its joint state (0: never; lockstep sets it)
