"""The /wheel_pwm command check: one rule for every receiver (the sim, the motor driver).

A command is ``[left, right]``: two finite duties in [-1, 1] (docs/interfaces.md). Anything else
is refused (and counted by the receiver), never clipped into something that was not asked for.
"""

from __future__ import annotations

import math
from typing import Sequence

#: a wheel command is [left, right]
WHEELS = 2


def wheel_command_error(data: Sequence[float], n: int = WHEELS) -> str | None:
    """Why ``data`` is not a valid /wheel_pwm command (None: it is)."""
    values = list(data)
    if len(values) != n:
        return f'need {n} duties [left, right], got {len(values)}: {values!r}'
    for v in values:
        if not math.isfinite(v):
            return f'duties must be finite, got {values!r}'
        if not -1.0 <= v <= 1.0:
            return f'duties must be in [-1, 1], got {values!r}'
    return None
