"""The sensor messages of the IMU and the encoders, built in one place.

``imu_message`` and ``joint_state_message`` are what ``/imu/data_raw`` and ``/joint_states``
carry, whoever produces them: the simulated sensors of this package (``imu_node``,
``encoder_node``) and the hardware drivers of ``bb_hardware`` (``mpu6050_node``,
``encoder_gpio_node``). Message packages only (no rclpy, no simulator); new messages made by
:func:`bb_common.fresh.factory` (the generated constructor's result, faster).
"""

from __future__ import annotations

from sensor_msgs.msg import Imu, JointState

from bb_common.fresh import factory

_new_imu, _new_joint_state = factory(Imu), factory(JointState)   # = Imu(), JointState()

#: frame of /imu/data_raw (the URDF's IMU link)
IMU_FRAME_ID = 'imu_link'


def imu_message(stamp, linear_acceleration, angular_velocity, accel_variance: float,
                gyro_variance: float, frame_id: str = IMU_FRAME_ID) -> Imu:
    """A REP-145 raw IMU sample: no orientation (``orientation_covariance[0] = -1``).

    Parameters
    ----------
    stamp : builtin_interfaces/Time
        Time of the sample.
    linear_acceleration, angular_velocity : 3 floats
        Specific force [m/s^2] and angular velocity [rad/s] in ``frame_id`` (x, y, z).
    accel_variance, gyro_variance : float
        Per-axis variances [(m/s^2)^2], [(rad/s)^2]: the diagonals of the covariances.
    """
    out = _new_imu()
    out.header.stamp = stamp
    out.header.frame_id = frame_id
    out.orientation_covariance[0] = -1.0  # REP-145: no orientation estimate
    a, g = linear_acceleration, angular_velocity
    out.linear_acceleration.x, out.linear_acceleration.y, out.linear_acceleration.z = (
        float(a[0]), float(a[1]), float(a[2]))
    out.angular_velocity.x, out.angular_velocity.y, out.angular_velocity.z = (
        float(g[0]), float(g[1]), float(g[2]))
    for i in (0, 4, 8):  # diagonal of the row-major 3x3
        out.linear_acceleration_covariance[i] = float(accel_variance)
        out.angular_velocity_covariance[i] = float(gyro_variance)
    return out


def joint_state_message(stamp, frame_id: str, names, position, velocity) -> JointState:
    """Wheel encoders' ``/joint_states``: counted angles [rad] and windowed speeds [rad/s]."""
    out = _new_joint_state()
    out.header.stamp = stamp
    out.header.frame_id = frame_id
    out.name = list(names)
    out.position = [float(v) for v in position]
    out.velocity = [float(v) for v in velocity]
    return out
