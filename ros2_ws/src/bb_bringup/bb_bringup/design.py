#!/usr/bin/env python3
"""Controller design from the robot's parameters: what the report's MATLAB script printed, and more.

Prints the linearised model (A, B), its open-loop poles and the zeros of theta/V and x/V, the
LQR gain K (continuous and discrete at the control period) with the closed-loop poles, and
evaluates any gain given with ``--gain k1 k2 k3 k4`` (u = -K x, volts per SI unit) against the
model: closed-loop poles, stable or not, and the peak voltage from a 0.15 rad tilt (linear closed
loop, zero-order hold at the control period).

    source scripts/env.sh
    python scripts/design.py                                   # the derived model, Q = I, R = 1
    python scripts/design.py --gain 1.0 0.1129 -37.7177 -1.4959 # the report's K (eq. 59)
    python scripts/design.py --gain 1.0 0.1129 -37.7177 -1.4959 --report-sketch-units
    python scripts/design.py --model report-matlab                # the report's MATLAB model
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from bb_description.robot_params import load_robot_params

from bb_control import lqr as lqr_mod
from bb_description import linear_model as model_mod

DEFAULT_PERIOD = 0.005          # s, the report's 200 Hz loop
DEFAULT_THETA0 = 0.15           # rad, the report's Simulink case
DEFAULT_Q = (1.0, 1.0, 1.0, 1.0)
DEFAULT_R = 1.0
DEFAULT_DURATION = 3.0          # s of simulated closed loop
MODELS = {
    'derived': model_mod.linearized_model,
    'report-equations': model_mod.report_equations_model,
    'report-matlab': model_mod.report_matlab_model,
}
REPORT_K = (1.0000, 0.1129, -37.7177, -1.4959)


def report_sketch_effective_gain(K, robot, counts_per_rev: float = 562.0,
                               speed_window: float = 0.05) -> np.ndarray:
    """The gain in SI units (V per m, m/s, rad, rad/s) that the report's Appendix 4 sketch applies.

    The sketch computes ``pwm = -(K1 x1 + K2 x2 + K3 x3 + K4 x4) * (255/12)`` (integer
    division in C: 21) with ``x1 = counts 2 pi 0.04 / 562`` [m], ``x2 = dcounts 2 pi / 0.05``
    (counts, not metres: ``562 / r`` times the speed in m/s), ``x3 = angle_deg / 57.3`` [rad]
    and ``x4 = rate_deg_s / 0.0174533`` (= rate in rad/s times 57.3^2). Volts = pwm 12 / 255.
    """
    K = np.asarray(K, dtype=float).reshape(4)
    volts_per_unit = (255 // 12) * robot.supply_voltage / 255.0       # 21 * 12 / 255
    x2_scale = counts_per_rev / robot.wheel_radius                      # x2 per (m/s)
    x4_scale = (180.0 / np.pi) / 0.0174533                  # rad/s -> deg/s -> / 0.0174533
    return volts_per_unit * K * np.array([1.0, x2_scale, 1.0, x4_scale])


def simulate_linear(model, K, period: float, theta0: float, duration: float):
    """Closed loop x[k+1] = Ad x + Bd u, u = -K x (no saturation): (t, states, voltages)."""
    ad, bd = model.discretize(period)
    K = np.asarray(K, dtype=float).reshape(1, 4)
    n = int(round(duration / period))
    x = np.array([0.0, 0.0, theta0, 0.0])
    xs, us = [], []
    for _ in range(n):
        u = float(-(K @ x)[0])
        xs.append(x)
        us.append(u)
        x = ad @ x + bd[:, 0] * u
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e6:
            break
    return np.arange(len(xs)) * period, np.array(xs), np.array(us)


def evaluate_gain(model, K, period: float = DEFAULT_PERIOD, theta0: float = DEFAULT_THETA0,
                  duration: float = DEFAULT_DURATION) -> dict:
    """Closed-loop poles (continuous and discrete), stability, peak |V| from ``theta0``."""
    K = np.asarray(K, dtype=float).reshape(1, 4)
    cont = np.linalg.eigvals(model.A - model.B @ K)
    ad, bd = model.discretize(period)
    disc = np.linalg.eigvals(ad - bd @ K)
    t, xs, us = simulate_linear(model, K, period, theta0, duration)
    settled = None
    if len(xs):
        bad = np.nonzero(np.abs(xs[:, 2]) > np.radians(2.0))[0]
        settled = 0.0 if len(bad) == 0 else (bad[-1] + 1) * period
    return dict(K=K.ravel(), poles_continuous=cont, poles_discrete=disc,
                stable_continuous=bool(np.all(cont.real < 0)),
                stable_discrete=bool(np.all(np.abs(disc) < 1)),
                peak_voltage=float(np.max(np.abs(us))) if len(us) else float('nan'),
                time_within_2deg=settled if len(xs) == round(duration / period) else None)


def _fmt(a) -> str:
    return np.array2string(np.asarray(a), precision=5, suppress_small=False, max_line_width=110)


def run(model: str = 'derived', q=DEFAULT_Q, r: float = DEFAULT_R,
        period: float = DEFAULT_PERIOD, gain=None, report_sketch_units: bool = False,
        theta0: float = DEFAULT_THETA0, duration: float = DEFAULT_DURATION,
        robot_file: str | None = None, out=None) -> dict:
    """Print the design report; return its figures (for tests)."""
    if not (np.isfinite(period) and period > 0):
        raise ValueError(f'period must be a finite number > 0 s, got {period!r}')
    out = sys.stdout if out is None else out
    robot = load_robot_params(robot_file)
    m = MODELS[model](robot)
    p = lambda *a: print(*a, file=out)  # noqa: E731
    p(f'== model: {m.name} (state x [m], x_dot [m/s], theta [rad], theta_dot [rad/s]; '
      f'input V [V])')
    p('A =\n' + _fmt(m.A))
    p('B =\n' + _fmt(m.B))
    p(f'open-loop poles [1/s]: {_fmt(m.poles())}')
    p(f'zeros of theta/V: {_fmt(m.zeros(2))}')
    p(f'zeros of x/V:     {_fmt(m.zeros(0))}')
    num, den = m.transfer_function(2)
    p(f'theta/V = {_fmt(num)} / {_fmt(den)}')
    num, den = m.transfer_function(0)
    p(f'x/V     = {_fmt(num)} / {_fmt(den)}')
    if model == 'derived':
        p(f'motor time constant (one wheel, body held): {m.motor_time_constant() * 1e3:.3f} ms')
    result = dict(model=m)
    try:
        c = lqr_mod.design_continuous(m, q, r)
        d = lqr_mod.design_discrete(m, period, q, r)
        p(f'\n== LQR, Q = diag{tuple(q)}, R = {r}  (u = -K x, volts)')
        p(f'K continuous               = {_fmt(c.K.ravel())}')
        p(f'closed-loop poles [1/s]    = {_fmt(c.closed_loop_poles)}')
        p(f'K discrete (ZOH {period * 1e3:g} ms)     = {_fmt(d.K.ravel())}')
        p(f'closed-loop poles (z)      = {_fmt(d.closed_loop_poles)}')
        p(f'   as s = ln(z)/T [1/s]    = {_fmt(np.log(d.closed_loop_poles.astype(complex)) / period)}')
        result.update(K_continuous=c.K.ravel(), K_discrete=d.K.ravel(),
                      poles_continuous=c.closed_loop_poles, poles_discrete=d.closed_loop_poles)
        for name, K in (('continuous K', c.K), ('discrete K', d.K)):
            ev = evaluate_gain(m, K, period, theta0, duration)
            p(f'{name}: peak |V| from {theta0} rad = {ev["peak_voltage"]:.2f} V, '
              f'|tilt| < 2 deg after {ev["time_within_2deg"]} s')
    except ValueError as exc:
        p(f'LQR: {exc}')
    if gain is not None:
        K = np.asarray(gain, dtype=float)
        if K.shape != (4,):
            raise ValueError(f'--gain needs 4 numbers, got {K.tolist()}')
        if report_sketch_units:
            K = report_sketch_effective_gain(K, robot)
            p(f'\n== gain {_fmt(np.asarray(gain))} as the report\'s sketch applies it, in SI: '
              f'{_fmt(K)}')
        else:
            p(f'\n== gain {_fmt(K)} (u = -K x, volts per SI unit)')
        ev = evaluate_gain(m, K, period, theta0, duration)
        p(f'closed-loop poles, continuous [1/s]: {_fmt(ev["poles_continuous"])}  '
          f'-> {"stable" if ev["stable_continuous"] else "UNSTABLE"}')
        p(f'closed-loop poles, ZOH {period * 1e3:g} ms (z):   {_fmt(ev["poles_discrete"])}  '
          f'-> {"stable" if ev["stable_discrete"] else "UNSTABLE"} '
          f'(max |z| {np.max(np.abs(ev["poles_discrete"])):.4f})')
        p(f'peak |V| from {theta0} rad (linear, unsaturated, {duration} s): '
          f'{ev["peak_voltage"]:.4g} V; |tilt| < 2 deg after: {ev["time_within_2deg"]} s')
        result['evaluation'] = ev
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--model', choices=sorted(MODELS), default='derived',
                    help='which model (default: derived)')
    ap.add_argument('--q', type=float, nargs=4, default=DEFAULT_Q, metavar='Q',
                    help=f'diag(Q) for x, x_dot, theta, theta_dot (default {DEFAULT_Q})')
    ap.add_argument('--r', type=float, default=DEFAULT_R, help=f'R (default {DEFAULT_R})')
    ap.add_argument('--period', type=float, default=DEFAULT_PERIOD,
                    help=f'control period, s (default {DEFAULT_PERIOD})')
    ap.add_argument('--gain', type=float, nargs=4, metavar='K',
                    help='evaluate this gain (u = -K x) against the model')
    ap.add_argument('--report-sketch-units', action='store_true',
                    help='read --gain as the report\'s Arduino sketch applies it (its units)')
    ap.add_argument('--theta0', type=float, default=DEFAULT_THETA0,
                    help=f'initial tilt for the peak voltage, rad (default {DEFAULT_THETA0})')
    ap.add_argument('--duration', type=float, default=DEFAULT_DURATION,
                    help=f'simulated time, s (default {DEFAULT_DURATION})')
    ap.add_argument('--robot-file', help='robot parameters file (default: installed robot.yaml)')
    a = ap.parse_args(argv)
    try:
        run(model=a.model, q=a.q, r=a.r, period=a.period, gain=a.gain,
            report_sketch_units=a.report_sketch_units, theta0=a.theta0, duration=a.duration,
            robot_file=a.robot_file)
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
