"""Small shared pieces of the benchmarks: paths, percentiles, machine description, domains."""

from __future__ import annotations

import datetime
import math
import os
import platform
from typing import Iterable, Sequence

#: The launcher, as ``scripts/balance.py`` runs it (the module, so no source tree is needed).
BALANCE = ('-m', 'bb_bringup.launcher.balance')


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0..100) of ``values``, linear interpolation; NaN if empty."""
    xs = sorted(values)
    if not xs:
        return math.nan
    pos = (len(xs) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def summary(values: Sequence[float]) -> dict:
    """p50 / p90 / p99 / max and count of ``values``."""
    return {'n': len(values), 'p50': percentile(values, 50), 'p90': percentile(values, 90),
            'p99': percentile(values, 99), 'max': max(values) if values else math.nan}


def machine() -> dict:
    """What the figures came from: cores, CPU model, load, date (UTC)."""
    model = platform.processor() or 'unknown'
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as f:
            for line in f:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (math.nan,) * 3
    return {'nproc': os.cpu_count(), 'cpu': model,
            'loadavg': tuple(round(x, 2) for x in load),
            'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
            'python': platform.python_version()}


def format_machine(m: dict) -> str:
    return (f"{m['nproc']} cores, {m['cpu']}, load average {m['loadavg'][0]:.2f} "
            f"{m['loadavg'][1]:.2f} {m['loadavg'][2]:.2f}, {m['date']}, Python {m['python']}")


def fmt(x: float, digits: int = 2) -> str:
    return 'n/a' if x is None or (isinstance(x, float) and math.isnan(x)) else f'{x:.{digits}f}'


class Domain:
    """A ROS_DOMAIN_ID for a bench run: the one given, else an exclusive lease (as tests get)."""

    def __init__(self, domain_id: int | None = None):
        self._lease = None
        if domain_id is None:
            from bb_bringup import graph_testing as bbt
            self._lease = bbt.allocate_domain()
            domain_id = self._lease.domain_id
        self.domain_id = int(domain_id)

    def __enter__(self) -> 'Domain':
        return self

    def __exit__(self, *exc) -> None:
        if self._lease is not None:
            self._lease.release()
            self._lease = None


def table(rows: Iterable[Sequence], header: Sequence[str]) -> str:
    """A plain-text table (also valid markdown)."""
    rows = [[str(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
              for i, h in enumerate(header)]

    def line(cells):
        return '| ' + ' | '.join(c.ljust(w) for c, w in zip(cells, widths)) + ' |'
    out = [line(header), '|' + '|'.join('-' * (w + 2) for w in widths) + '|']
    out += [line(r) for r in rows]
    return '\n'.join(out)
