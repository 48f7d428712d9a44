"""The /joint_states check: one rule for every node that reads the wheel joints (no rclpy).

A usable joint state names both wheel joints (``bb_description.urdf.WHEEL_JOINTS``, in any
order, among others), has as many positions as names (and as many velocities, when it has
velocities at all) and finite values for the wheels. Anything else is dropped and counted by
its reason, which is a counter's suffix.
"""

from __future__ import annotations

import math
from typing import Sequence

from bb_description.urdf import WHEEL_JOINTS

LENGTH_MISMATCH = 'length_mismatch'
UNKNOWN_NAMES = 'unknown_names'
NONFINITE = 'nonfinite'
REASONS = (LENGTH_MISMATCH, UNKNOWN_NAMES, NONFINITE)


def joint_state_error(names: Sequence[str], position: Sequence[float],
                      velocity: Sequence[float] = (), need_velocity: bool = True) -> str | None:
    """Why a /joint_states cannot be used (one of :data:`REASONS`), or None when it can.

    ``need_velocity`` false: a joint state without velocities is usable (positions only).
    """
    names = list(names)
    if len(position) != len(names) or (
            (need_velocity or len(velocity)) and len(velocity) != len(names)):
        return LENGTH_MISMATCH
    if not all(j in names for j in WHEEL_JOINTS):
        return UNKNOWN_NAMES
    idx = [names.index(j) for j in WHEEL_JOINTS]
    values = [position[i] for i in idx] + ([velocity[i] for i in idx] if len(velocity) else [])
    if not all(math.isfinite(v) for v in values):
        return NONFINITE
    return None


def wheel_means(names: Sequence[str], position: Sequence[float],
                velocity: Sequence[float] = ()) -> tuple[float, float]:
    """(mean angle [rad], mean speed [rad/s]) of the wheel joints of a checked joint state
    (speed NaN without velocities)."""
    if names is WHEEL_JOINTS:
        idx = _WHEEL_INDEX
    else:
        names = list(names)
        idx = [names.index(j) for j in WHEEL_JOINTS]
    pos = 0                           # sum(): from the integer 0, in the order of idx
    for i in idx:
        pos = pos + position[i]
    pos = pos / len(idx)
    if len(velocity):
        vel = 0
        for i in idx:
            vel = vel + velocity[i]
        vel = vel / len(idx)
    else:
        vel = math.nan
    return float(pos), float(vel)


_WHEEL_INDEX = tuple(range(len(WHEEL_JOINTS)))    # the wheels' indices in WHEEL_JOINTS itself
