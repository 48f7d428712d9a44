"""Node processes started as ``ros2 run`` starts them, each in its own process group.

:class:`NodeGraph` is a context manager holding every process of a run: leaving it (normally, on
an exception or on Ctrl-C) stops them all, the simulator first, each with SIGINT (what Ctrl-C
sends) and SIGKILL for the whole process group after a timeout. Output goes to one log file per
node, whose last lines the launcher reports when a node dies.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import Sequence


def find_executable(package: str, executable: str) -> str:
    """``<prefix>/lib/<package>/<executable>`` from AMENT_PREFIX_PATH, as ros2run finds it."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not prefix:
            continue
        path = os.path.join(prefix, 'lib', package, executable)
        if os.path.isfile(path) and os.access(path, os.X_OK):
            return path
    raise FileNotFoundError(
        f'executable {package}/{executable} not found in AMENT_PREFIX_PATH; '
        f'run scripts/setup.sh and source scripts/env.sh')


def tail(path: str, lines: int = 15) -> str:
    """The last ``lines`` lines of a text file ('' if it cannot be read)."""
    try:
        with open(path, encoding='utf-8', errors='replace') as f:
            return ''.join(f.readlines()[-lines:])
    except OSError:
        return ''


@dataclass
class NodeSpec:
    """One node of the graph: a name for reports and the command line."""
    name: str
    cmd: list[str]


@dataclass
class NodeProcess:
    spec: NodeSpec
    popen: subprocess.Popen
    log_path: str
    expected_exit: bool = False   # stopped on purpose (fault injection or teardown)
    stopped_at: float | None = None
    _log_file: object = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self):
        return self.popen.poll()

    def signal(self, sig: int) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, sig)

    def log_tail(self, lines: int = 15) -> str:
        if self._log_file is not None:
            with contextlib.suppress(ValueError, OSError):
                self._log_file.flush()
        return tail(self.log_path, lines)


class NodeGraph:
    """Start node processes; stop them all (in a given order) when the ``with`` block ends."""

    def __init__(self, env: dict, log_dir: str, stop_timeout: float = 5.0):
        self.env = env
        self.log_dir = log_dir
        self.stop_timeout = stop_timeout
        self.processes: list[NodeProcess] = []

    def start(self, spec: NodeSpec) -> NodeProcess:
        log_path = os.path.join(self.log_dir, f'{spec.name}.log')
        log_file = open(log_path, 'w', encoding='utf-8')
        popen = subprocess.Popen(
            spec.cmd, env=self.env, stdout=log_file, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True)
        proc = NodeProcess(spec, popen, log_path, _log_file=log_file)
        self.processes.append(proc)
        return proc

    def get(self, name: str) -> NodeProcess:
        for p in self.processes:
            if p.name == name:
                return p
        raise KeyError(f'no node {name!r} in this run (nodes: {[p.name for p in self.processes]})')

    def unexpected_exits(self) -> list[NodeProcess]:
        """Processes that exited although nobody asked them to."""
        return [p for p in self.processes if not p.expected_exit and p.poll() is not None]

    def stop(self, proc: NodeProcess, sig: int = signal.SIGINT) -> None:
        """Ask one process to stop (its exit then counts as expected)."""
        proc.expected_exit = True
        proc.stopped_at = time.monotonic()
        if proc.poll() is None:
            proc.signal(sig)

    def stop_all(self, first: Sequence[str] = (), between=None) -> None:
        """SIGINT the processes named in ``first`` (in order, each waited for), call
        ``between()``, then SIGINT the rest together; SIGKILL any process group still alive
        after ``stop_timeout``."""
        ordered = [self.get(n) for n in first if any(p.name == n for p in self.processes)]
        rest = [p for p in self.processes if p not in ordered]
        for p in ordered:
            self.stop(p)
            self._wait([p])
        if between is not None:
            between()
        for p in rest:
            self.stop(p)
        self._wait(rest)
        for p in self.processes:
            # Children that outlived their group leader go too.
            p.signal(signal.SIGKILL)
            if p._log_file is not None:
                with contextlib.suppress(OSError):
                    p._log_file.close()

    def _wait(self, procs: Sequence[NodeProcess]) -> None:
        deadline = time.monotonic() + self.stop_timeout
        for p in procs:
            try:
                p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.signal(signal.SIGKILL)
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.popen.wait(timeout=self.stop_timeout)

    def __enter__(self) -> 'NodeGraph':
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all(first=('sim',))
