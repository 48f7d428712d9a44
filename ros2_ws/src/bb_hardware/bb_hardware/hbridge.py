"""H-bridge channel logic: wheel duty -> direction pins and PWM enable (pure Python).

The report's board (Aptinex dual L6203) takes per motor two direction inputs (IN1, IN2) and an
enable (EN) that is pulse-width modulated; the sketch's ``motorctrl()`` sets IN1/IN2 by the sign
of the command and writes ``|torque| + offset`` to EN. Here, per channel::

    d > 0:  (dir_a, dir_b) = (1, 0),  pwm = min(1, |d| + offset)      forward
    d < 0:  (dir_a, dir_b) = (0, 1),  pwm = min(1, |d| + offset)      backward
    d = 0:  (0, 0), pwm = 0                                           off (the sketch wrote
                                                                      ``offset`` even at 0)

``invert`` swaps the direction pins (a motor wired, or mounted, the other way round).
``offset`` is the sketch's optional dead-zone offset (duty added to any non-zero command).
"""

from __future__ import annotations

import dataclasses
import math

@dataclasses.dataclass(frozen=True)
class ChannelOutput:
    """What one H-bridge channel's three pins are set to."""
    dir_a: int
    dir_b: int
    pwm: float

    @property
    def duty(self) -> float:
        """The signed duty the motor sees: +pwm forward, -pwm backward, 0 otherwise."""
        if self.dir_a and not self.dir_b:
            return self.pwm
        if self.dir_b and not self.dir_a:
            return -self.pwm
        return 0.0


OFF = ChannelOutput(0, 0, 0.0)


def channel_output(duty: float, offset: float = 0.0, invert: bool = False) -> ChannelOutput:
    """Pins of one channel for ``duty`` in [-1, 1] (see module docstring)."""
    d = float(duty)
    if not math.isfinite(d) or not -1.0 <= d <= 1.0:
        raise ValueError(f'duty must be finite and in [-1, 1], got {duty!r}')
    if not 0.0 <= offset < 1.0:
        raise ValueError(f'offset must be in [0, 1), got {offset!r}')
    if d == 0.0:
        return OFF
    pwm = min(1.0, abs(d) + offset)
    forward = (d > 0.0) != bool(invert)
    return ChannelOutput(1, 0, pwm) if forward else ChannelOutput(0, 1, pwm)


def output_duty(output: ChannelOutput, invert: bool = False) -> float:
    """The wheel duty a channel's pins drive (inverse of :func:`channel_output` without the
    offset): what the emulated motor gets."""
    return -output.duty if invert else output.duty
