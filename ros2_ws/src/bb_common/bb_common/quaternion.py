"""Tilt (pitch about +y) to and from a quaternion, as the estimator sends it and readers take it.

REP-103: tilt ``theta`` is the pitch about +y, positive when the top leans forward (+x). A pure
pitch is the quaternion ``(x, y, z, w) = (0, sin(theta/2), 0, cos(theta/2))``; its pitch is read
back as the ZYX Euler angle ``asin(2 (w y - z x))``, which equals ``theta`` to rounding for
``|theta| < pi/2``. Every node, the batch path and the tools use these two functions, so the
rounding is the same everywhere (the batch path is bit-identical with the graph).

REP-145 marks an IMU message that carries no orientation with ``orientation_covariance[0] = -1``:
the raw ``/imu/data_raw``, and an ``/imu/data`` of a sample the estimator has no estimate for
(start-up, a dropped sample, re-initialisation). Readers take the tilt with :func:`imu_pitch`,
which says None for such a message.
"""

from __future__ import annotations

import math


def quaternion_from_pitch(theta: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``theta`` [rad] about +y."""
    half = 0.5 * theta
    return 0.0, math.sin(half), 0.0, math.cos(half)


def pitch_from_xyzw(x: float, y: float, z: float, w: float) -> float:
    """Pitch about +y [rad] (ZYX Euler angles) of a quaternion; NaN if it is not finite."""
    s = 2.0 * (w * y - z * x)
    if not math.isfinite(s):
        return math.nan
    return math.asin(max(-1.0, min(1.0, s)))


def pitch_from_quaternion(q) -> float:
    """Pitch about +y [rad] of a geometry_msgs/Quaternion (anything with x, y, z, w)."""
    return pitch_from_xyzw(q.x, q.y, q.z, q.w)


NO_ESTIMATE = -1.0
"""REP-145: element 0 of a covariance of an IMU message that has no estimate of that quantity."""


def has_orientation(imu) -> bool:
    """Whether a sensor_msgs/Imu carries an orientation (REP-145: covariance[0] is not -1)."""
    return imu.orientation_covariance[0] != NO_ESTIMATE


def imu_pitch(imu) -> float | None:
    """Pitch about +y [rad] of a sensor_msgs/Imu's orientation; None when it carries none."""
    return pitch_from_quaternion(imu.orientation) if has_orientation(imu) else None
