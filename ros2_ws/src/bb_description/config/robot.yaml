# The robot of the report (Table 4 and section 6.3): the one source of every physical
# parameter. Every node of the graph is started with this file (the launcher passes it to all
# of them), and the pure cores read it through bb_sim.robot_params.load_robot_params().
# SI units throughout. Values not in the report are marked "not in the report".
/**:
  ros__parameters:
    robot:
      body_mass: 0.987          # M_b [kg], Table 4
      body_height: 0.204        # height of the homogeneous body box [m], eq. 55
      body_depth: 0.07          # depth of the box along x (forward) [m], eq. 55
      body_width: 0.12          # width of the box along y [m]: not in the report, no effect on pitch
      com_height: 0.102         # L: axle to body centre of mass [m], Table 4
      body_inertia: 3.83e-3     # J_b about the body's centre of mass, pitch axis [kg m^2], Table 4
      wheel_radius: 0.04        # r [m], Table 4
      wheel_mass: 0.025         # M_w, each wheel [kg], Table 4
      wheel_inertia: 4.0e-5     # J_w, each wheel about its axle [kg m^2], Table 4 (see docs/model.md)
      wheel_width: 0.02         # tyre width [m]: not in the report
      wheel_separation: 0.16    # distance between the wheels' mid-planes [m]: not in the report
      motor_ke: 0.855           # K_e back-EMF constant at the wheel [V s/rad], eq. 56
      motor_km: 0.316           # K_m torque constant at the wheel [N m/A], section 6.3
      motor_resistance: 7.2     # R armature resistance [ohm], Table 4
      motor_friction: 0.002     # b viscous friction [N m s/rad], Table 4
      imu_height: 0.102         # IMU above the axle, on the body centre line, at the height of the centre of mass [m]: not in the report (docs/imu_placement.md)
      supply_voltage: 12.0      # 3S LiPo / motor rating [V]
      gravity: 9.81             # g [m/s^2], Table 4
