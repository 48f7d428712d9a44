# Defaults of the sim node (bb_sim sim_node), equal to the code's defaults (a test checks).
# The robot's physical parameters are in robot.yaml (passed to every node).
sim:
  ros__parameters:
    initial_tilt: 0.0          # rad, + leaning forward, at start and after /sim/reset
    release_time: 0.3          # s (sim): body still held at initial_tilt this long after the graph is ready
    wait_for_ready: true       # hold until ready_topics say ready (false: release at release_time)
    ready_topics: ['/tilt_estimator/ready', '/balance_controller/ready']
    lockstep: false            # step one sensor period per /wheel_pwm answer (or timeout)
    physics_rate: 1000.0       # Hz, an integer multiple of sensor_rate
    sensor_rate: 200.0         # Hz, /sim/* samples (the report's loop rate)
    seed: 0
    gui: false                 # PyBullet GUI window
    motor_dead_zone: 0.0       # duty magnitude below which a motor gets no voltage
    gear_backlash: 0.0         # rad, total dead band of each gearbox
    motor_inertia: 4.0e-06     # kg m^2, rotor side at the gearbox output (with backlash only)
    pwm_bits: 0                # 0: continuous duty; 8: Arduino 8-bit PWM
    rate_factor: 1.0           # real-time mode: sim s per wall s (0: as fast as possible)
    catch_up_limit: 0.005      # wall s behind beyond which sim time slips (no burst; counted)
    lockstep_timeout: 1.0      # wall s to wait for /wheel_pwm in lockstep (counted)
    command_timeout: 0.1       # s (sim): motors off when no valid /wheel_pwm for longer
    push_time: -1.0            # s of episode time of a scheduled push (< 0: none)
    push_impulse: 0.0          # N s, horizontal, + forward
    push_height: 0.15          # m above the axle
    mode: balance              # balance | rig
    rig_profile: sine          # sine | square | steps
    rig_amplitude: 0.1         # rad
    rig_period: 2.0            # s
    rig_hold: false            # rig: held at tilt 0 until release_time, then the profile starts
    duration: 0.0              # s (sim) then exit 0; 0: run forever
    status_period: 1.0         # s (sim) between /sim/status messages
    ground_friction: 1.0       # tyre-ground Coulomb friction coefficient
    fall_angle: 0.785          # rad: a released body tilted beyond this has fallen (counted)
    auto_reset: false          # reset by itself after a fall (counted in auto_resets)
    auto_reset_delay: 1.0      # s (sim) a fallen body lies before the auto-reset
    command_source: balance_controller   # the sender of the /wheel_pwm that is taken (layout.dim[0].label); '' = any
    allow_unsafe: false        # accept a dead zone > 0.5 or a rate_factor the graph cannot hold
