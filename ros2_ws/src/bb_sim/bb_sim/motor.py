"""DC gearmotor model of one wheel drive: PWM duty -> voltage -> torque, with optional backlash.

Pure Python (no rclpy, no PyBullet): the plant calls :meth:`GearMotor.step` once per physics
step with the wheel's angle and speed relative to the body, and applies the two torques it
returns.

Electrical and mechanical model (all quantities at the gearbox output, i.e. at the wheel)
----------------------------------------------------------------------------------------
- duty ``d`` is clipped to [-1, 1]; with ``pwm_bits = n > 0`` it is rounded to the nearest
  ``k / (2**n - 1)`` (the Arduino's 8-bit ``analogWrite`` for n = 8);
- ``|d| < dead_zone`` gives no voltage (V = 0: the H-bridge short-circuits the motor, so back-EMF
  braking stays), otherwise ``V = d * supply_voltage``;
- the armature inductance is neglected (electrical time constant << mechanical), so the current
  is ``i = (V - K_e w) / R`` and the torque on the driven side is::

      tau = K_m (V - K_e w) / R - b w            (w: speed relative to the body, rad/s)

  i.e. ``tau = a - c w`` with ``a = K_m V / R`` and ``c = K_m K_e / R + b``. Its reaction
  ``-tau`` acts on the body (the stator is bolted to it).

Gear backlash (``backlash = B > 0`` rad)
----------------------------------------
The gearbox output shaft ("rotor side": the motor armature and gears reflected to the output,
inertia ``J_m = motor_inertia``) and the wheel are separate bodies with a dead band of total
width ``B`` between them. The state is the gap ``g = phi_m - phi_w`` (|g| <= B/2), the rotor
side speed ``w_m`` and the contact side ``s`` in {-1, 0, +1}:

- free (``s = 0``): the wheel gets no torque; the rotor side obeys
  ``J_m dw_m/dt = a - c w_m`` (its stator reaction ``-(a - c w_m)`` still acts on the body).
  With V constant over a step this is integrated exactly (exponential), in ``substeps`` pieces
  per physics step so that the closing of the band is located to ``dt / substeps``;
- contact: when ``g`` reaches ``+-B/2`` with the rotor side closing on the wheel, the impact
  is plastic: the rotor side takes the wheel's speed and hands its relative momentum
  ``J_m (w_m - w_w)`` to the wheel as an impulse (the wheel side, carrying the robot, is much
  heavier than ``J_m``);
- engaged (``s = +-1``): the two turn together and the wheel gets ``tau = a - c w_w``. The
  contact is one-sided: it holds while ``s * tau >= 0`` (the rotor side pushes the wheel) and
  opens as soon as the motor torque reverses, e.g. when the duty changes sign or drops to 0
  while the wheel turns (back-EMF braking), and the rotor side then crosses the band freely.
  While engaged, ``J_m`` is taken as rigidly attached but not added to the wheel's inertia
  (``J_m << J_w`` plus the robot reflected to the wheel).

The body always receives the stator reaction (``-(a - c w_m)`` averaged over the step), the wheel
the transmitted torque; their difference is what changes the rotor side's momentum. With
``backlash = 0`` the model is the direct drive ``tau = a - c w_w`` on the wheel, ``-tau`` on the
body.

Numerical limits
----------------
The plant evaluates ``tau`` with the wheel speed at the start of each physics step (explicit
Euler, as PyBullet integrates velocities). For a wheel alone (in the air), the time constant is
``J_w R / (K_m K_e + b R)`` ~ 1 ms for the report's robot: stable for ``dt < 2 ms`` but only accurate
for ``dt << 1 ms`` (use physics_rate >= 10 kHz for that). On the ground the wheel carries the robot
(effective inertia ~20 times larger, time constant ~20 ms) and 1 kHz is accurate.
"""

from __future__ import annotations

import math

from bb_description.drive_train import motor_voltage

DEFAULT_MOTOR_INERTIA = 4.0e-6  # rotor side inertia at the output [kg m^2]: a guess (0.1 J_w)
DEFAULT_SUBSTEPS = 10


class GearMotor:
    """One DC gearmotor driving one wheel (see module docstring for the model).

    Parameters
    ----------
    km : float
        Torque constant K_m at the output [N m/A].
    ke : float
        Back-EMF constant K_e at the output [V s/rad].
    resistance : float
        Armature resistance R [ohm].
    friction : float
        Viscous friction b at the output [N m s/rad].
    supply_voltage : float
        Voltage at duty 1 [V].
    dead_zone : float
        Duty magnitude below which the motor gets no voltage, in [0, 1).
    pwm_bits : int
        0: continuous duty; n > 0: duty rounded to k / (2**n - 1).
    backlash : float
        Total width of the gear dead band [rad], >= 0.
    motor_inertia : float
        Inertia of the rotor side reflected to the output [kg m^2] (only used with backlash).
    substeps : int
        Sub-steps of the free rotor side per physics step (only used with backlash).
    """

    def __init__(self, km: float, ke: float, resistance: float, friction: float,
                 supply_voltage: float, dead_zone: float = 0.0, pwm_bits: int = 0,
                 backlash: float = 0.0, motor_inertia: float = DEFAULT_MOTOR_INERTIA,
                 substeps: int = DEFAULT_SUBSTEPS):
        for name, value in (('km', km), ('ke', ke), ('resistance', resistance),
                            ('supply_voltage', supply_voltage), ('motor_inertia', motor_inertia)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        if not (math.isfinite(friction) and friction >= 0.0):
            raise ValueError(f'friction must be finite and >= 0, got {friction!r}')
        if not (math.isfinite(dead_zone) and 0.0 <= dead_zone < 1.0):
            raise ValueError(f'dead_zone must be in [0, 1), got {dead_zone!r}')
        if isinstance(pwm_bits, bool) or int(pwm_bits) != pwm_bits or not 0 <= pwm_bits <= 16:
            raise ValueError(f'pwm_bits must be an integer in [0, 16] (0 = off), got {pwm_bits!r}')
        if not (math.isfinite(backlash) and backlash >= 0.0):
            raise ValueError(f'backlash must be finite and >= 0 rad, got {backlash!r}')
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f'substeps must be an integer >= 1, got {substeps!r}')
        self.km = float(km)
        self.ke = float(ke)
        self.resistance = float(resistance)
        self.friction = float(friction)
        self.supply_voltage = float(supply_voltage)
        self.dead_zone = float(dead_zone)
        self.pwm_bits = int(pwm_bits)
        self.pwm_levels = (1 << self.pwm_bits) - 1 if self.pwm_bits else 0
        self.backlash = float(backlash)
        self.motor_inertia = float(motor_inertia)
        self.substeps = int(substeps)
        # tau = a - c w, a = gain * V
        self._gain = self.km / self.resistance
        self.damping = self.km * self.ke / self.resistance + self.friction   # c [N m s/rad]
        self._decay_h = None     # cached (h, exp(-h/tau_m)) of the free rotor side
        self.reset()

    # -- closed forms --------------------------------------------------------------------
    @property
    def stall_torque(self) -> float:
        """Torque at zero speed and full supply voltage [N m]: K_m V / R."""
        return self._gain * self.supply_voltage

    @property
    def no_load_speed(self) -> float:
        """Speed at full supply voltage with no load [rad/s]: K_m V / (K_m K_e + b R)."""
        return self._gain * self.supply_voltage / self.damping

    def time_constant(self, inertia: float) -> float:
        """Mechanical time constant of ``inertia`` [kg m^2] driven by this motor [s]."""
        return inertia / self.damping

    # -- duty -> voltage -> torque ---------------------------------------------------------
    def quantise(self, duty: float) -> float:
        """Duty clipped to [-1, 1] and, with pwm_bits, rounded to k / (2**bits - 1)."""
        return motor_voltage(duty, 1.0, 0.0, self.pwm_levels)

    def voltage(self, duty: float) -> float:
        """Motor voltage [V] for ``duty`` (clipping, quantisation, dead zone): the drive
        train's rule :func:`bb_description.drive_train.motor_voltage`, which the model filter
        predicts with too."""
        return motor_voltage(duty, self.supply_voltage, self.dead_zone, self.pwm_levels)

    def torque(self, voltage: float, speed: float) -> float:
        """Torque on the driven side [N m]: K_m (V - K_e w) / R - b w."""
        return self._gain * voltage - self.damping * speed

    # -- state -------------------------------------------------------------------------------
    def reset(self, wheel_speed: float = 0.0) -> None:
        """Backlash state: gap centred, rotor side turning with the wheel, not in contact."""
        self.gap = 0.0
        self.rotor_speed = float(wheel_speed)
        self.side = 0
        self.last_voltage = 0.0
        self.last_wheel_torque = 0.0
        self.last_body_torque = 0.0

    def step(self, duty: float, wheel_speed: float, dt: float) -> tuple[float, float]:
        """Torques over one physics step of ``dt`` seconds.

        Parameters
        ----------
        duty : float
            Commanded duty (any float; clipped).
        wheel_speed : float
            Wheel speed relative to the body at the start of the step [rad/s].
        dt : float
            Step [s], > 0.

        Returns
        -------
        (wheel_torque, body_torque) : tuple of float
            Mean torque about +y on the wheel and on the body over the step [N m]. Without
            backlash ``body_torque == -wheel_torque``.
        """
        v = self.voltage(duty)
        self.last_voltage = v
        if self.backlash <= 0.0:
            tau = self._gain * v - self.damping * wheel_speed
            self.last_wheel_torque = tau
            self.last_body_torque = -tau
            return tau, -tau
        return self._step_backlash(v, wheel_speed, dt)

    def _decay(self, h: float) -> float:
        cached = self._decay_h
        if cached is None or cached[0] != h:
            cached = (h, math.exp(-h * self.damping / self.motor_inertia))
            self._decay_h = cached
        return cached[1]

    def _step_backlash(self, v: float, w_w: float, dt: float) -> tuple[float, float]:
        h = dt / self.substeps
        a = self._gain * v
        c = self.damping
        w_inf = a / c                       # free rotor side's steady speed
        tau_m = self.motor_inertia / c      # free rotor side's time constant
        e = self._decay(h)
        half = 0.5 * self.backlash
        jm = self.motor_inertia
        gap, w_m, side = self.gap, self.rotor_speed, self.side
        wheel_impulse = 0.0                 # integral of the wheel torque over dt [N m s]
        stator_impulse = 0.0                # integral of the stator torque on the rotor side
        tau_engaged = a - c * w_w
        for _ in range(self.substeps):
            if side != 0:
                if side * tau_engaged >= 0.0:
                    wheel_impulse += tau_engaged * h
                    stator_impulse += tau_engaged * h
                    continue
                side = 0                    # the motor torque reversed: contact opens
                w_m = w_w
            # free rotor side, exact over h: w -> w_inf + (w - w_inf) e
            dw0 = w_m - w_inf
            dphi = w_inf * h + dw0 * tau_m * (1.0 - e)
            w_m = w_inf + dw0 * e
            stator_impulse += a * h - c * dphi      # integral of (a - c w_m)
            gap += dphi - w_w * h
            if gap >= half and w_m > w_w:
                side = 1
            elif gap <= -half and w_m < w_w:
                side = -1
            if side != 0:
                # plastic impact: the rotor side's relative momentum goes to the wheel
                wheel_impulse += jm * (w_m - w_w)
                gap = side * half
                w_m = w_w
            elif gap > half:
                gap = half
            elif gap < -half:
                gap = -half
        if side != 0:
            w_m = w_w
        self.gap, self.rotor_speed, self.side = gap, w_m, side
        wheel_torque = wheel_impulse / dt
        body_torque = -stator_impulse / dt
        self.last_wheel_torque = wheel_torque
        self.last_body_torque = body_torque
        return wheel_torque, body_torque
