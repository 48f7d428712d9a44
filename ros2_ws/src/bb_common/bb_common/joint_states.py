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
    names = list(names)
    idx = [names.index(j) for j in WHEEL_JOINTS]
    pos = sum(position[i] for i in idx) / len(idx)
    vel = sum(velocity[i] for i in idx) / len(idx) if len(velocity) else math.nan
    return float(pos), float(vel)
