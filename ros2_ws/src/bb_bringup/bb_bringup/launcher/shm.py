"""Fast DDS shared-memory files left in /dev/shm by node processes that died.

With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps (Jazzy) configures the
participant's transports itself: UDPv4 on loopback *and* shared memory, whatever
``FASTDDS_BUILTIN_TRANSPORTS`` or an XML profile says (measured: docs/launcher.md). A process
that ends cleanly removes its files; one killed outright (SIGKILL) leaves them:

- a segment ``fastrtps_<16 hex>`` with its lock file ``fastrtps_<16 hex>_el``;
- a port ``fastrtps_port<N>`` with ``fastrtps_port<N>_el`` (or ``_sl``) and the semaphore
  ``sem.fastrtps_port<N>_mutex``.

A lock file is held (``flock``) by its living owner, so a file set whose lock files nobody holds
(or that has none left) belongs to no living process. :func:`clean` removes such sets, and only among the names it is given
(the files the launcher saw its own nodes map, :func:`mapped`), so files of anyone else's live
or dead processes are left alone.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
from typing import Iterable

SHM_DIR = '/dev/shm'
_BASE = re.compile(r'^(fastrtps_(?:port\d{1,5}|[0-9a-z]{16}))(?:_el|_sl)?$')


def base_name(name: str) -> str | None:
    """``fastrtps_port7411_el`` -> ``fastrtps_port7411``; None for other files."""
    m = _BASE.match(os.path.basename(name))
    return m.group(1) if m else None


def mapped(pid: int) -> set[str]:
    """Base names of the Fast DDS shared-memory files process ``pid`` maps (empty if gone)."""
    out = set()
    try:
        with open(f'/proc/{pid}/maps', encoding='utf-8', errors='replace') as f:
            for line in f:
                path = line.rstrip('\n').rsplit(' ', 1)[-1]
                if path.startswith(SHM_DIR + '/'):
                    base = base_name(path)
                    if base:
                        out.add(base)
    except OSError:
        pass
    return out


def lock_owners(directory: str = SHM_DIR) -> dict[str, set[int]]:
    """{base name: pids holding one of its lock files}, from /proc/locks (flock entries)."""
    by_inode = {}
    try:
        names = os.listdir(directory)
    except OSError:
        return {}
    for name in names:
        base = base_name(name)
        if base and name != base:
            with contextlib.suppress(OSError):
                by_inode[os.stat(os.path.join(directory, name)).st_ino] = base
    out: dict[str, set[int]] = {}
    try:
        with open('/proc/locks', encoding='utf-8') as f:
            for line in f:
                parts = line.split()
                if len(parts) < 6 or parts[1] != 'FLOCK':
                    continue
                with contextlib.suppress(ValueError):
                    pid, inode = int(parts[4]), int(parts[5].rsplit(':', 1)[-1])
                    if inode in by_inode:
                        out.setdefault(by_inode[inode], set()).add(pid)
    except OSError:
        pass
    return out


def _held(path: str) -> bool:
    """True if a living process holds a lock on ``path`` (we could not take it)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    except OSError:
        return True
    finally:
        os.close(fd)


def files_of(base: str, directory: str = SHM_DIR) -> list[str]:
    """The files of one segment or port that exist."""
    names = [base, base + '_el', base + '_sl']
    if base.startswith('fastrtps_port'):
        names.append(f'sem.{base}_mutex')
    return [os.path.join(directory, n) for n in names if os.path.exists(os.path.join(directory, n))]


def is_stale(base: str, directory: str = SHM_DIR) -> bool:
    """True if no living process holds a lock file of the segment/port (a port whose listener
    closed keeps its segment and semaphore but no lock file: stale too)."""
    locks = [os.path.join(directory, base + s) for s in ('_el', '_sl')]
    return not any(_held(p) for p in locks if os.path.exists(p))


def clean(bases: Iterable[str], directory: str = SHM_DIR) -> list[str]:
    """Remove the files of every base name in ``bases`` whose owner is dead; the paths removed."""
    removed = []
    for base in sorted(set(bases)):
        if not is_stale(base, directory):
            continue
        for path in files_of(base, directory):
            with contextlib.suppress(OSError):
                os.remove(path)
                removed.append(path)
    return removed
