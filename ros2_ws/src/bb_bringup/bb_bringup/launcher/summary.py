"""The figures of a run, computed from what the launcher's monitor heard, and their text.

All angles in the figures dict are in degrees (the unit a person reads at a glance), times in
seconds of sim time, duties as fractions in [-1, 1]. ``None`` means "not measured" (e.g. no
estimate was ever published), never zero.
"""

from __future__ import annotations

import math

SETTLE_BAND_DEG = 2.0     # "settled" = |theta| within this band for the rest of the run
TAIL_FRACTION = 0.5       # RMS "at rest" is taken over the last half of the run (after release)


def _rms(values):
    values = list(values)
    return math.sqrt(sum(v * v for v in values) / len(values)) if values else None


def fall_time(true_tilt, release_time: float, fall_angle: float):
    """Sim time of the first |theta| >= fall_angle after release, or None."""
    for t, th in true_tilt:
        if t >= release_time and abs(th) >= fall_angle:
            return t
    return None


def settle_time(true_tilt, release_time: float, band_deg: float = SETTLE_BAND_DEG):
    """Time after release from which |theta| stays within the band (None if it never does)."""
    band = math.radians(band_deg)
    last_out = None
    after = [(t, th) for t, th in true_tilt if t >= release_time]
    if not after:
        return None
    for t, th in after:
        if abs(th) > band:
            last_out = t
    if last_out is None:
        return 0.0
    later = [t for t, _ in after if t > last_out]
    return (later[0] - release_time) if later else None


def estimation_errors(true_tilt, est_tilt):
    """Pairs each estimate with the true tilt of the same sample (stamp) -> errors [rad]."""
    truth = {}
    for t, th in true_tilt:
        truth[round(t, 6)] = th
    return [est - truth[round(t, 6)] for t, est in est_tilt if round(t, 6) in truth]


def compute(series, *, duration: float, release_time: float, fall_angle: float,
            sim_time: float) -> dict:
    """The figures of a run (see module docstring)."""
    end = duration + 1e-9   # the graph may run a little longer than asked: not counted
    true_tilt = [s for s in series.true_tilt if s[0] <= end]
    after = [(t, th) for t, th in true_tilt if t >= release_time]
    fell_at = fall_time(true_tilt, release_time, fall_angle)
    until_fall = [(t, th) for t, th in after if fell_at is None or t < fell_at]
    sim_time = min(sim_time, duration)
    tail_start = release_time + (1.0 - TAIL_FRACTION) * max(0.0, sim_time - release_time)
    tail = [th for t, th in until_fall if t >= tail_start]
    errors = estimation_errors(true_tilt, [s for s in series.est_tilt if s[0] <= end])
    duties = [max(abs(l), abs(r)) for t, l, r in series.pwm if t <= end]
    st = settle_time(until_fall, release_time) if fell_at is None else None
    return {
        'sim_time': sim_time,
        'duration': duration,
        'stayed_up': fell_at is None and bool(after),
        'fell_at': fell_at,
        'settle_time': st,
        'rms_tilt_deg': _deg(_rms(th for _, th in until_fall)),
        'peak_tilt_deg': _deg(max((abs(th) for _, th in until_fall), default=None)),
        'rms_tilt_tail_deg': _deg(_rms(tail)),
        'tail_start': tail_start,
        'final_tilt_deg': _deg(true_tilt[-1][1]) if true_tilt else None,
        'rms_estimation_error_deg': _deg(_rms(errors)),
        'estimates': len(series.est_tilt),
        'peak_duty': max(duties, default=None),
    }


def _deg(rad):
    return None if rad is None else math.degrees(rad)


def _fmt(value, unit='', digits=2):
    if value is None:
        return 'n/a'
    if isinstance(value, float):
        return f'{value:.{digits}f}{unit}'
    return f'{value}{unit}'


def bad_input_text(figures: dict) -> str:
    """``N counted by the nodes (source counter n, ...); M stamps off sim time (topic m)``,
    naming only the counters that are not zero."""
    parts = [f"{source} {name} {n}" for source, counters in
             sorted((figures.get('bad_inputs') or {}).items())
             for name, n in sorted(counters.items()) if n]
    text = f"{_fmt(figures.get('bad_inputs_total'))} counted by the nodes"
    if parts:
        text += ' (' + ', '.join(parts) + ')'
    strange = figures.get('strange_stamps') or {}
    text += f"; {figures.get('strange_stamps_total', 0)} stamps off sim time heard"
    if strange:
        text += ' (' + ', '.join(f'{t} {n}' for t, n in sorted(strange.items())) + ')'
    return text


def format_summary(figures: dict) -> str:
    """A few lines a person reads at a glance."""
    ended = figures.get('ended_by')
    if ended not in (None, 'duration', 'fell') and figures.get('fell_at') is None:
        verdict = (f"STOPPED at t = {_fmt(figures.get('sim_time'), ' s')} "
                   f"before the end ({ended}); up until then")
    elif figures.get('stayed_up'):
        verdict = f"STAYED UP for {_fmt(figures['sim_time'], ' s')} of sim time"
    elif figures.get('fell_at') is not None:
        verdict = f"FELL at t = {_fmt(figures['fell_at'], ' s')}"
    else:
        verdict = 'NO RUN (the robot was never released)'
    lines = [
        f"balancebot: {figures.get('controller', '?')} + {figures.get('estimator', '?')}, "
        f"initial tilt {_fmt(figures.get('initial_tilt'), ' rad', 3)}, "
        f"{'lockstep' if figures.get('lockstep') else 'real time'}, seed {figures.get('seed')}",
        f'  result          {verdict}; ended by {figures.get("ended_by", "?")}, '
        f'exit status {figures.get("exit_code")}',
        f"  released at     {_fmt(figures.get('released_at'), ' s')} (held until the graph "
        f"was ready, then release_time)",
        f"  settle time     {_fmt(figures.get('settle_time'), ' s')} after release "
        f'(|theta| < {SETTLE_BAND_DEG:g} deg)',
        f"  tilt            RMS {_fmt(figures.get('rms_tilt_deg'), ' deg')}, "
        f"peak {_fmt(figures.get('peak_tilt_deg'), ' deg')}, "
        f"RMS over the last half {_fmt(figures.get('rms_tilt_tail_deg'), ' deg', 3)}",
        f"  estimate        RMS error {_fmt(figures.get('rms_estimation_error_deg'), ' deg', 3)}"
        f" ({figures.get('estimates', 0)} estimates)",
        f"  peak duty       {_fmt(figures.get('peak_duty'), '', 3)}",
        f"  lockstep        {_fmt(figures.get('lockstep_timeouts'))} timeouts;  "
        f"messages dropped {_fmt(figures.get('messages_dropped'))}",
    ]
    if 'bad_inputs_total' in figures or figures.get('strange_stamps_total'):
        lines.append(f'  bad input       {bad_input_text(figures)}')
    for s in figures.get('switches', []):
        lines.append(f"  switch          t = {s['time']:.2f} s -> {s['mode']}: "
                     f"{'ok' if s.get('ok') else 'FAILED ' + str(s.get('reason', ''))}")
    for p in figures.get('pushes', []):
        lines.append(f"  push            t = {p['time']:.2f} s, {p['impulse']:g} N s "
                     f"at {p['height']:g} m")
    for f in figures.get('failures', []):
        lines.append(f"  NODE FAILED     {f['node']}: {f['reason']}")
        for line in f.get('log_tail', '').rstrip().splitlines()[-8:]:
            lines.append(f'      | {line}')
    for w in figures.get('warnings', []):
        lines.append(f'  warning         {w}')
    for n in figures.get('not_done', []):
        lines.append(f'  NOT DONE        {n}')
    for key, label in (('recording', 'recording'), ('plot', 'plot'), ('log_dir', 'node logs')):
        if figures.get(key):
            lines.append(f'  {label:<15} {figures[key]}')
    return '\n'.join(lines)
