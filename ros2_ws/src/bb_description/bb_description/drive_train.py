"""The robot's drive train beyond the linear model: the motor driver's dead zone, the gear's play.

Pure Python (no rclpy, no PyBullet). The one source of these rules: the simulator's gearmotor
(``bb_sim.motor.GearMotor``) and the model Kalman filter (``bb_kalman.model_kalman``) both call
:func:`motor_voltage`, and both take the figures from a :class:`DriveTrain`.

Figures: the robot the launcher simulates by default has ideal motors (:data:`IDEAL_DRIVE`: no
dead zone, no backlash). The report's drive train (:data:`REPORT_DRIVE`) is a dead zone of 10/255
of the duty (the PWM offset the report's motor sketch adds in each direction to get the wheel
turning) and 0.05 rad of total gear backlash at the wheel (the report says "significant backlash"
without a figure: about 3 degrees is this project's assumption; docs/report_figures.md).
"""

from __future__ import annotations

import dataclasses
import math


def motor_voltage(duty: float, supply_voltage: float, dead_zone: float = 0.0,
                  pwm_levels: int = 0) -> float:
    """The voltage a motor gets for ``duty`` [V].

    ``duty`` is clipped to [-1, 1]; with ``pwm_levels = n > 0`` rounded to the nearest ``k / n``
    (255 for the Arduino's 8-bit ``analogWrite``); a magnitude below ``dead_zone`` gives 0 V (the
    H-bridge short-circuits the motor, back-EMF braking stays); otherwise ``duty * supply``.
    """
    d = -1.0 if duty < -1.0 else (1.0 if duty > 1.0 else float(duty))
    if pwm_levels:
        d = round(d * pwm_levels) / pwm_levels
    if abs(d) < dead_zone:
        return 0.0
    return d * supply_voltage


@dataclasses.dataclass(frozen=True)
class DriveTrain:
    """Figures of each wheel's drive beyond the linear model (SI units).

    Attributes
    ----------
    dead_zone : float
        Duty magnitude below which the motor gets no voltage, in [0, 1).
    backlash : float
        Total play of the gearbox between the motor side and the wheel [rad], >= 0: the wheel
        turns this far against the motor before the gears engage on the other side.
    """

    dead_zone: float = 0.0
    backlash: float = 0.0

    def __post_init__(self):
        for name in ('dead_zone', 'backlash'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
            object.__setattr__(self, name, float(value))
        if not 0.0 <= self.dead_zone < 1.0:
            raise ValueError(f'dead_zone must be a duty in [0, 1), got {self.dead_zone!r}')
        if self.backlash < 0.0:
            raise ValueError(f'backlash must be >= 0 rad, got {self.backlash!r}')

    @property
    def ideal(self) -> bool:
        """No dead zone and no play: the linear model's drive."""
        return self.dead_zone == 0.0 and self.backlash == 0.0

    def voltage(self, duty: float, supply_voltage: float) -> float:
        """:func:`motor_voltage` with this drive's dead zone (a continuous duty)."""
        return motor_voltage(duty, supply_voltage, self.dead_zone)


IDEAL_DRIVE = DriveTrain()
"""The drive the launcher simulates by default (the sim's ``motor_dead_zone`` and
``gear_backlash`` 0)."""
REPORT_DEAD_ZONE = 10.0 / 255.0
"""Duty below which the report's motors get no voltage (its sketch's PWM offset of 10/255)."""
REPORT_BACKLASH = 0.05
"""rad: total gear play of the report's drive train (an assumption: the report gives no figure)."""
REPORT_DRIVE = DriveTrain(dead_zone=REPORT_DEAD_ZONE, backlash=REPORT_BACKLASH)
"""The report's drive train: the figures of issue 14's target 3d."""
