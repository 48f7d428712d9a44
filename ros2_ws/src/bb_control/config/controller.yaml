# Defaults of the balance_controller node (bb_control/controller_node.py DEFAULTS; a test
# checks that the two agree). `mode` is not here on purpose: it is chosen by the executable
# (lqr_node -> lqr, pid_node -> pid) and would otherwise override that choice.
# The LQR gain is not here either: it is computed at start from the robot parameters.
balance_controller:
  ros__parameters:
    fall_angle: 0.785        # rad: motors off beyond this |tilt| (45 deg)
    rearm_angle: 0.175       # rad: motors on again only within this |tilt| (10 deg)
    input_timeout: 0.05      # s (sim time): motors off when the newest estimate is older
    arm_time: 0.0            # s (sim time): the controller does not arm before (0 = no wait; the sim's release_time to wait for the release)
    arm_delay: 0.3           # s (sim time) after first ready before arming (= the sim's release_time: arms at the release)
    control_period: 0.005    # s: the discrete LQR is designed for this sample period
    blend_time: 0.2          # s: output blend after a mode switch
    pending_timeout: 0.02    # s (wall): an /imu/data waiting longer for its joint state uses the newest
    estimate_timeout: 0.5    # s (wall): before the estimator's first /imu/data, a joint state waiting longer for it is answered without an estimate
    watchdog_period: 0.01    # s (sim time)
    status_period: 0.2       # s (wall) between /balance_controller/status messages
    speed_source: observer   # state source: observer (model + voltage + encoder angle + estimate, offsets removed) | encoder (estimate + differenced ticks)
    latency_compensation: true   # carry the state forward by the estimate's age (live; 0 in lockstep)
    command_gate: 0.1        # rad/s: beyond this rate miss the observer tests whether the newest command acted (0 = always taken)
    lqr:
      q_diag: [1.0, 1.0, 1.0, 1.0]   # diag(Q) for [x, x_dot, theta, theta_dot] (report: Q = I)
      r: 1.0                         # R, input in volts (report: 1)
      discrete: true                 # discrete LQR at control_period (false: continuous)
    pid:
      kp: 70.0           # V/rad
      ki: 10.0           # V/(rad s)
      kd: 3.0            # V/(rad/s), on the bias-corrected gyro rate
      i_limit: 0.2       # rad s: integral clamped to [-i_limit, i_limit]
      k_x: 0.15          # rad/m: outer loop, tilt set-point per metre of travel
      k_v: 0.6           # rad/(m/s): outer loop, tilt set-point per m/s
      max_tilt_ref: 0.1  # rad: outer loop set-point limit
