"""Node processes started as ``ros2 run`` starts them, each in its own process group.

:class:`NodeGraph` is a context manager holding every process of a run: leaving it (normally, on
an exception or on Ctrl-C) stops them all, the simulator first, each with SIGINT (what Ctrl-C
sends) and SIGKILL for the whole process group after a timeout. Output goes to one log file per
node, whose last lines the launcher reports when a node dies.

Should the launcher itself die without its teardown (SIGKILL, a crash of the interpreter), every
node still goes: each is started with a parent-death signal (Linux ``prctl(PR_SET_PDEATHSIG)``,
set in the child between fork and exec), SIGTERM by default, which rclpy nodes answer with a
clean shutdown (their DDS participant removes its shared-memory files).

The graph notes the Fast DDS shared-memory files its nodes map (:meth:`NodeGraph.note_shm`) and,
once they are all gone, removes those their dead owners left behind (:mod:`bb_bringup.launcher.shm`).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import Sequence

from bb_bringup.launcher import shm
from bb_common.graph_env import (  # noqa: F401 - the launcher's names for them
    DDS_PROFILE, DDS_PROFILE_VARIABLE, dds_profile_env, find_executable)


PDEATHSIG = signal.SIGTERM   # what a node gets when the launcher dies without stopping it
_PR_SET_PDEATHSIG = 1
try:
    _prctl = ctypes.CDLL(ctypes.util.find_library('c') or None, use_errno=True).prctl
except (OSError, AttributeError):   # not Linux: no parent-death signal, the teardown only
    _prctl = None


def _die_with_parent(parent_pid: int, sig: int) -> None:
    """In the child, before exec: get ``sig`` when the parent dies (it survives the exec).

    If the parent already died between fork and here, the signal would never come: exit.
    """
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        if os.getppid() != parent_pid:
            os._exit(1)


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

    def __init__(self, env: dict, log_dir: str, stop_timeout: float = 5.0,
                 parent_death_signal: int | None = PDEATHSIG):
        self.env = dds_profile_env(env)
        self.log_dir = log_dir
        self.stop_timeout = stop_timeout
        self.parent_death_signal = parent_death_signal
        self.processes: list[NodeProcess] = []
        self.shm_files: set[str] = set()      # Fast DDS files the nodes were seen to map
        self.shm_removed: list[str] = []      # those removed after the nodes died

    def start(self, spec: NodeSpec) -> NodeProcess:
        log_path = os.path.join(self.log_dir, f'{spec.name}.log')
        log_file = open(log_path, 'w', encoding='utf-8')
        # The parent-death signal is tied to the thread that forks: start nodes from the
        # thread that supervises them (the launcher's main thread).
        preexec = (functools.partial(_die_with_parent, os.getpid(), self.parent_death_signal)
                   if self.parent_death_signal else None)
        popen = subprocess.Popen(
            spec.cmd, env=self.env, stdout=log_file, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=preexec)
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

    def note_shm(self) -> None:
        """Note the Fast DDS shared-memory files every live node maps (cheap: /proc reads)."""
        for p in self.processes:
            if p.poll() is None:
                self.shm_files |= shm.mapped(p.pid)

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
        self.note_shm()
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
        for p in self.processes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.popen.wait(timeout=self.stop_timeout)
        # What the nodes killed outright left in /dev/shm (files of live owners stay).
        self.shm_removed += shm.clean(self.shm_files)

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
