"""What a launcher run shares with the terminal it runs in (``balance.py`` and ``robot.py``).

- :class:`StopFlag` and :func:`catch_signals`: SIGINT and SIGTERM end a run politely (the flag
  is set and the run's loop winds the graph down); a second Ctrl-C raises
  ``KeyboardInterrupt`` to stop waiting; the previous handlers come back after the run.
- :class:`Progress`: the one updating line (time, tilt, mode) of a run on a terminal.
"""

from __future__ import annotations

import contextlib
import math
import signal
import sys
import threading
import time


class StopFlag:
    """Set by SIGINT/SIGTERM while a run is going (handlers restored afterwards)."""

    def __init__(self):
        self.signum = None

    def __call__(self, signum, frame):
        if self.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt   # a second Ctrl-C: stop waiting politely
        self.signum = signum


@contextlib.contextmanager
def catch_signals(flag: StopFlag):
    """``flag`` handles SIGINT and SIGTERM inside the ``with`` (main thread only: elsewhere
    Python cannot install handlers, and the ``with`` changes nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, flag) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class Progress:
    """One updating line: time, tilt, mode (at most 5 updates per second).

    ``duration`` is the run's planned length in seconds (shown as ``t / duration``); an
    open-ended run (``math.inf``, a robot run until Ctrl-C) shows ``t`` alone.
    """

    def __init__(self, enabled: bool, duration: float):
        self.enabled = enabled
        self.duration = duration
        self._last = 0.0
        self._shown = False

    def line(self, t: float, tilt, mode: str, held: str | None = None) -> str:
        """The text of the line (without the carriage return and erase)."""
        tilt_text = 'n/a' if tilt is None else f'{math.degrees(tilt):+6.2f} deg'
        extra = f'   {held}' if held else ''
        of = f' / {self.duration:.2f}' if math.isfinite(self.duration) else ''
        return f'  t = {t:6.2f}{of} s   tilt {tilt_text}   mode {mode:<4}{extra}'

    def update(self, sim_time: float, tilt, mode: str, force: bool = False,
               held: str | None = None) -> None:
        now = time.monotonic()
        if not self.enabled or (not force and now - self._last < 0.2):
            return
        self._last = now
        sys.stdout.write(f'\r{self.line(sim_time, tilt, mode, held)}\x1b[K')
        sys.stdout.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            sys.stdout.write('\n')
            sys.stdout.flush()
