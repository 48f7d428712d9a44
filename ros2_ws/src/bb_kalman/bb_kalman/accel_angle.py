"""Accelerometer pitch angle and the input check shared by every tilt estimator (no rclpy).

Body frame (REP-103, the project's IMU frame ``imu_link``): x forward, y left, z up. At rest
upright the accelerometer reads the specific force ``(0, 0, +g)``; tilted forward by ``theta``
(pitch about +y, top towards +x) it reads ``ax = -g sin(theta)``, ``az = g cos(theta)``, so

    theta_acc = atan2(-ax, az)                                   (the report's equation 7, for pitch)

which is right in every quadrant and needs no value of g (only the direction of the vector).

A sample is refused before it reaches a filter when one of its six values is not finite (NaN,
inf) or sits at the sensor's full-scale limit (a saturated axis carries no information about the
true value, only a bound), or when the specific force is (nearly) zero: a frame of zeros from a
failed read, or free fall, where the accelerometer says nothing about the tilt. The limits come
from the configured ranges; the MPU-6050 defaults of the report are +-2 g and +-1000 deg/s.
"""

from __future__ import annotations

import math

STANDARD_GRAVITY = 9.80665
"""m/s^2 per g: the unit of the MPU-6050 accelerometer's sensitivity (LSB/g)."""

DEFAULT_ACCEL_RANGE_G = 2.0
"""MPU-6050 accelerometer full scale, g (AFS_SEL = 0)."""

DEFAULT_GYRO_RANGE_DPS = 1000.0
"""MPU-6050 gyro full scale, deg/s (FS_SEL = 2)."""

SATURATION_FRACTION = 0.999
"""An axis whose magnitude is at least this fraction of full scale counts as saturated.

A 16-bit sensor clips at +32767/-32768 LSB, i.e. just below (or at) full scale; 0.1 % below it
(about 33 LSB) catches both ends without touching any value a real motion produces unclipped.
"""

REASON_NONFINITE = 'nonfinite'
REASON_SATURATED = 'saturated'
REASON_FREEFALL = 'freefall'

FREE_FALL_G = 0.1
"""Specific force [g] below which a sample is free fall (or a frame of zeros): at rest it is 1 g,
and a balancing or falling body pivoting on its wheels stays far above 0.1 g."""


def accel_pitch(ax: float, az: float) -> float:
    """Pitch angle [rad] from the accelerometer's x and z specific force (any common unit).

    Positive when the top of the body leans forward (+x). ``atan2(0, 0) = 0``: a free-falling
    sensor gives 0, never NaN.
    """
    return math.atan2(-ax, az)


def accel_limit(accel_range_g: float) -> float:
    """Magnitude [m/s^2] from which an accelerometer axis counts as saturated."""
    return SATURATION_FRACTION * accel_range_g * STANDARD_GRAVITY


def gyro_limit(gyro_range_dps: float) -> float:
    """Magnitude [rad/s] from which a gyro axis counts as saturated."""
    return SATURATION_FRACTION * math.radians(gyro_range_dps)


def check_sample(gyro, accel, gyro_lim: float, accel_lim: float) -> str | None:
    """Why an IMU sample must be dropped, or ``None`` when it is usable.

    Parameters
    ----------
    gyro : sequence of 3 float
        Angular velocity (x, y, z) [rad/s], body frame.
    accel : sequence of 3 float
        Specific force (x, y, z) [m/s^2], body frame.
    gyro_lim, accel_lim : float
        Saturation magnitudes from :func:`gyro_limit` / :func:`accel_limit`.

    Returns
    -------
    str or None
        :data:`REASON_NONFINITE` if any value is NaN or infinite, :data:`REASON_SATURATED` if any
        axis is at its full-scale limit, :data:`REASON_FREEFALL` if the specific force is below
        :data:`FREE_FALL_G`, else ``None``.
    """
    gx, gy, gz = gyro
    ax, ay, az = accel
    # A NaN fails every comparison, so one chained test per group covers NaN and inf together.
    if not (abs(gx) < math.inf and abs(gy) < math.inf and abs(gz) < math.inf
            and abs(ax) < math.inf and abs(ay) < math.inf and abs(az) < math.inf):
        return REASON_NONFINITE
    if (abs(gx) >= gyro_lim or abs(gy) >= gyro_lim or abs(gz) >= gyro_lim
            or abs(ax) >= accel_lim or abs(ay) >= accel_lim or abs(az) >= accel_lim):
        return REASON_SATURATED
    if ax * ax + ay * ay + az * az < (FREE_FALL_G * STANDARD_GRAVITY) ** 2:
        return REASON_FREEFALL
    return None
