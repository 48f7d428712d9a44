"""The largest initial tilt ANY controller could recover from under the supply-voltage limit.

Method (stated in docs/benchmarks.md): on the nonlinear model of ``bb_description.linear_model``
(:func:`rk4_step`, voltage clamped to +-supply), the robot starts at rest at tilt ``theta0 > 0``
and gets the full supply voltage forward (the direction that catches a forward lean) from t = 0
on, bang-bang, with no delay. It *recovers* if theta comes back to 0 before |theta| reaches
``fall_angle`` (pi/2: the body on the ground). The largest such ``theta0`` is found by bisection.
Any controller's voltage lies within +-supply, and full forward voltage gives the largest
forward wheel torque at every instant, so this is the (optimistic) bound a real controller is
compared with: a controller also has to stop the wheels afterwards, works on estimates, and
answers one sample late.
"""

from __future__ import annotations

import math


def recovers_bang_bang(theta0: float, robot, dt: float = 1e-3, t_max: float = 3.0,
                       fall_angle: float = math.pi / 2, dead_zone_volts: float = 0.0) -> bool:
    """True if full forward voltage brings the body from rest at ``theta0`` back to 0."""
    from bb_description.linear_model import rk4_step
    v = robot.supply_voltage if theta0 >= 0 else -robot.supply_voltage
    if abs(v) < dead_zone_volts:
        v = 0.0
    s = [0.0, 0.0, float(theta0), 0.0]
    t = 0.0
    while t < t_max:
        s = rk4_step(s, v, dt, robot)
        t += dt
        th = s[2]
        if abs(th) >= fall_angle or not math.isfinite(th):
            return False
        if th * theta0 <= 0.0:
            return True
    return False


def largest_recoverable_tilt(robot, tol: float = 1e-4, **kwargs) -> float:
    """Bisection on ``theta0`` in (0, pi/2) of :func:`recovers_bang_bang` [rad]."""
    lo, hi = 0.0, math.pi / 2 - 1e-6
    if recovers_bang_bang(hi, robot, **kwargs):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if recovers_bang_bang(mid, robot, **kwargs):
            lo = mid
        else:
            hi = mid
    return lo
