"""The figures of a run, computed from what the launcher's monitor heard, and their text.

All angles in the figures dict are in degrees (the unit a person reads at a glance), times in
seconds of sim time, duties as fractions in [-1, 1]. ``None`` means "not measured" (e.g. no
estimate was ever published), never zero.
"""

from __future__ import annotations

import math
from array import array

SETTLE_BAND_DEG = 2.0     # "settled" = |theta| within this band for the rest of the run
TAIL_FRACTION = 0.5       # RMS "at rest" is taken over the last half of the run (after release)


MAX_BINS = 8192           # bins of the streaming figures (exact while a run has fewer samples)
PAIR_WINDOW = 2.0         # s of stamps an estimate waits for its true sample (and back)


class _Bins:
    """The true tilt as consecutive bins of samples, each summarised by what the figures need:
    first and last stamp, count, sum of squares, peak |theta|, first stamp at or beyond the
    fall angle, last stamp outside the settle band, and the first stamp after that one.

    One sample per bin until there are ``max_bins`` of them; then neighbours merge in pairs
    (a bin holds 2, 4, ... samples), so memory stays bounded whatever the run's length. The
    figures are exact while each bin holds one sample (8192 samples: 41 s at 200 Hz); beyond,
    the boundaries (release, fall, tail start) fall on a bin edge (a 10-minute run at 200 Hz:
    bins of 16 samples, 0.08 s).
    """

    FIELDS = ('t0', 't1', 'n', 'ss', 'peak', 'fall', 'out', 'after')

    def __init__(self, fall_angle: float, band: float, max_bins: int = MAX_BINS):
        self.fall_angle, self.band, self.max_bins = fall_angle, band, max_bins
        self.width = 1
        self.cols = {f: array('d') for f in self.FIELDS}

    def __len__(self) -> int:
        return len(self.cols['n'])

    def add(self, t: float, th: float) -> None:
        c = self.cols
        a = abs(th)
        if not len(self) or c['n'][-1] >= self.width:
            if len(self) >= self.max_bins:
                self._merge()
            for f, v in zip(self.FIELDS, (t, t, 0.0, 0.0, 0.0, math.inf, -math.inf, math.inf)):
                c[f].append(v)
        c['t0'][-1] = min(c['t0'][-1], t)
        c['t1'][-1] = max(c['t1'][-1], t)
        c['n'][-1] += 1.0
        c['ss'][-1] += th * th
        c['peak'][-1] = max(c['peak'][-1], a)
        if a >= self.fall_angle:
            c['fall'][-1] = min(c['fall'][-1], t)
        if a > self.band:
            if t >= c['out'][-1]:
                c['out'][-1], c['after'][-1] = t, math.inf
        elif t > c['out'][-1]:
            c['after'][-1] = min(c['after'][-1], t)

    def _merge(self) -> None:
        """Neighbours in pairs: half as many bins, twice as wide."""
        old = {f: list(v) for f, v in self.cols.items()}
        n = len(old['n'])
        new = {f: array('d') for f in self.FIELDS}
        for i in range(0, n, 2):
            j = min(i + 1, n - 1)
            new['t0'].append(min(old['t0'][i], old['t0'][j]))
            new['t1'].append(max(old['t1'][i], old['t1'][j]))
            new['n'].append(old['n'][i] + (old['n'][j] if j != i else 0.0))
            new['ss'].append(old['ss'][i] + (old['ss'][j] if j != i else 0.0))
            new['peak'].append(max(old['peak'][i], old['peak'][j]))
            new['fall'].append(min(old['fall'][i], old['fall'][j]))
            if j != i and old['out'][j] > -math.inf:   # the later bin's last excursion
                out, after = old['out'][j], old['after'][j]
            elif old['out'][i] > -math.inf:
                out = old['out'][i]
                after = old['after'][i] if old['after'][i] < math.inf else (
                    old['t0'][j] if j != i else math.inf)
            else:
                out, after = -math.inf, math.inf
            new['out'].append(out)
            new['after'].append(after)
        self.cols = new
        self.width *= 2

    def rows(self):
        c = self.cols
        return zip(*(c[f] for f in self.FIELDS))


class TiltFigures:
    """The figures of a run, computed as the samples come (bounded memory, see :class:`_Bins`).

    Feed it with :meth:`add_truth` (stamp [s], true tilt [rad]), :meth:`add_estimate` (stamp,
    estimated tilt) and :meth:`add_duty` (sim time, left, right); :meth:`figures` gives the
    dict of :func:`compute`. Samples stamped after ``duration`` are not counted. An estimate is
    paired with the true sample of the same stamp when both have come within
    :data:`PAIR_WINDOW` s of stamps of each other (any order).
    """

    def __init__(self, duration: float, fall_angle: float, max_bins: int = MAX_BINS):
        self.end = duration + 1e-9   # the graph may run a little longer than asked: not counted
        self.duration = duration
        self.truth = _Bins(fall_angle, math.radians(SETTLE_BAND_DEG), max_bins)
        self.final_tilt = None
        self.estimates = 0
        self.err_n = 0
        self.err_ss = 0.0
        self.peak_duty = None
        self._truth_by_stamp: dict = {}     # round(t, 6) -> theta, the last PAIR_WINDOW s
        self._waiting: dict = {}            # round(t, 6) -> estimate without its truth yet
        self._newest = -math.inf

    def add_truth(self, t: float, th: float) -> None:
        if t > self.end:
            return
        self.truth.add(t, th)
        self.final_tilt = th
        key = round(t, 6)
        self._truth_by_stamp[key] = th
        est = self._waiting.pop(key, None)
        if est is not None:
            self._error(est - th)
        if t > self._newest:
            self._newest = t
            self._prune()

    def add_estimate(self, t: float, est: float) -> None:
        self.estimates += 1
        if t > self.end:
            return
        key = round(t, 6)
        th = self._truth_by_stamp.get(key)
        if th is not None:
            self._error(est - th)
        elif t >= self._newest - PAIR_WINDOW:
            self._waiting[key] = est

    def add_duty(self, t: float, left: float, right: float) -> None:
        if t <= self.end:
            d = max(abs(left), abs(right))
            self.peak_duty = d if self.peak_duty is None else max(self.peak_duty, d)

    def _error(self, e: float) -> None:
        self.err_n += 1
        self.err_ss += e * e

    def _prune(self) -> None:
        oldest = round(self._newest - PAIR_WINDOW, 6)
        for d in (self._truth_by_stamp, self._waiting):
            while d:
                k = next(iter(d))
                if k >= oldest:
                    break
                del d[k]

    def figures(self, release_time: float, sim_time: float) -> dict:
        """The figures (see the module docstring) for the release at ``release_time`` [s]
        (math.inf: never released) and a run that reached ``sim_time``."""
        rows = list(self.truth.rows())
        after = [r for r in rows if r[0] >= release_time]
        falls = [r[5] for r in after if r[5] < math.inf]
        fell_at = min(falls) if falls else None
        until = [r for r in after if fell_at is None or r[1] < fell_at]
        sim_time = min(sim_time, self.duration)
        tail_start = release_time + (1.0 - TAIL_FRACTION) * max(0.0, sim_time - release_time)
        tail = [r for r in until if r[0] >= tail_start]
        return {
            'sim_time': sim_time,
            'duration': self.duration,
            'stayed_up': fell_at is None and bool(after),
            'fell_at': fell_at,
            'settle_time': _settle(until, release_time) if fell_at is None else None,
            'rms_tilt_deg': _deg(_rms(until)),
            'peak_tilt_deg': _deg(max((r[4] for r in until), default=None)),
            'rms_tilt_tail_deg': _deg(_rms(tail)),
            'tail_start': tail_start,
            'final_tilt_deg': _deg(self.final_tilt),
            'rms_estimation_error_deg': _deg(math.sqrt(self.err_ss / self.err_n)
                                             if self.err_n else None),
            'estimates': self.estimates,
            'peak_duty': self.peak_duty,
        }


def _rms(rows):
    n = sum(r[2] for r in rows)
    return math.sqrt(sum(r[3] for r in rows) / n) if n else None


def _settle(rows, release_time: float):
    """Time after release from which |theta| stays within the band (None if it never
    does), from bin rows in time order."""
    if not rows:
        return None
    last = max(range(len(rows)), key=lambda i: rows[i][6])
    if rows[last][6] == -math.inf:
        return 0.0
    first_after = rows[last][7]
    if first_after == math.inf:
        first_after = rows[last + 1][0] if last + 1 < len(rows) else None
    return None if first_after is None else first_after - release_time


def fall_time(true_tilt, release_time: float, fall_angle: float):
    """Sim time of the first |theta| >= fall_angle after release, or None."""
    for t, th in true_tilt:
        if t >= release_time and abs(th) >= fall_angle:
            return t
    return None


def compute(series, *, duration: float, release_time: float, fall_angle: float,
            sim_time: float) -> dict:
    """The figures of a run from a whole series (``true_tilt``, ``est_tilt``, ``pwm``)."""
    stats = TiltFigures(duration, fall_angle)
    for t, th in series.true_tilt:
        stats.add_truth(t, th)
    for t, est in series.est_tilt:
        stats.add_estimate(t, est)
    for t, left, right in series.pwm:
        stats.add_duty(t, left, right)
    return stats.figures(release_time, sim_time)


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


def loop_text(figures: dict) -> str:
    """The loop's line: lockstep timeouts, or live the late answers, the estimates the
    controller carried forward for their age, its stale-estimate cuts; dropped messages."""
    dropped = f"messages dropped {_fmt(figures.get('messages_dropped'))}"
    if figures.get('lockstep'):
        return (f"  lockstep        {_fmt(figures.get('lockstep_timeouts'))} timeouts;  "
                f"{dropped}")
    late = ''
    if figures.get('samples') is not None:      # the sim's count (a robot has no sim)
        late = (f"{_fmt(figures.get('late_answers'))} of {_fmt(figures.get('samples'))} "
                f"samples answered after the next one; ")
    if figures.get('pace_slips'):
        late += f"the sim's clock slipped {_fmt(figures.get('pace_slips'))} times; "
    return (f"  loop            {late}{_fmt(figures.get('carried_forward'))} estimates "
            f"carried forward for their age (at most "
            f"{_fmt(figures.get('latency_periods_max'))} periods); "
            f"{_fmt(figures.get('stale_cuts'))} stale-estimate cuts;  {dropped}")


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
        loop_text(figures),
    ]
    if 'bad_inputs_total' in figures or figures.get('strange_stamps_total'):
        lines.append(f'  bad input       {bad_input_text(figures)}')
    if figures.get('auto_reset') or figures.get('resets'):
        up = figures.get('up_at_end')
        lines.append(f"  resets          {figures.get('falls', 0)} falls, "
                     f"{figures.get('resets', 0)} resets ({figures.get('auto_resets', 0)} "
                     f"automatic); up at the end: "
                     f"{'n/a' if up is None else 'yes' if up else 'no'}")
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
