"""How the introspection commands yield the CPU to the graph's nodes.

Three measures, each needed:

- the command's process runs at ``nice`` +10 (``BB_ROS2_NICE``; 0 turns all three off);
- and in Linux's ``SCHED_IDLE`` policy (``BB_ROS2_IDLE=0`` keeps the normal one): a normal
  process that wakes up preempts it at once;
- and in a session of its own whose scheduling group has the same nice value
  (``BB_ROS2_SESSION=0`` keeps the shell's session). Linux schedules each session as one
  group (``sched_autogroup``, on in most distributions): two sessions share a core as two
  equals, whatever the nice values and policies inside them. A command typed in a second
  terminal (or a script's) is in another session than the nodes it looks at (the launcher
  starts each node in a session of its own), so nice and ``SCHED_IDLE`` alone counted for
  nothing against them: node threads waited up to 26-38 ms for a core the command held
  (``perf sched``, docs/benchmarks.md, "Live operation"). A process may lower its own session's group (``/proc/self/autogroup``), but the
  command's session is the user's shell's; so the command forks: the child starts a session,
  lowers its group and runs the command; the parent stays in the shell's job control, passes
  on Ctrl-C, Ctrl-Z, termination and hang-up, and exits with the child's status.

``ros2 run`` and ``ros2 bag`` keep the shell's priority and session: they start nodes, play or
record the graph's data. The daemon a command starts leads a session of its own and lowers that
session's group the same way (:func:`lower_session_group`). The price: a command on a
machine whose cores are all busy gets only what is left.
"""

from __future__ import annotations

import os
import signal
import sys

#: Commands that only look at or poke the graph: they yield the CPU to the nodes.
LOW_PRIORITY_COMMANDS = ('daemon', 'interface', 'node', 'param', 'pkg', 'service', 'topic')
NICE = 10
AUTOGROUP_SWITCH = '/proc/sys/kernel/sched_autogroup_enabled'
_PR_SET_PDEATHSIG = 1
#: Signals the parent passes on to the command it waits for.
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)


def _command(words) -> str | None:
    return next((w for w in words if not w.startswith('-')), None)


def lower_priority(argv=None, env=None) -> int:
    """Raise this process's nice value by ``BB_ROS2_NICE`` (default 10) and move it to
    ``SCHED_IDLE`` (unless ``BB_ROS2_IDLE=0``) for the commands of
    :data:`LOW_PRIORITY_COMMANDS`; returns the nice increment applied (0 when none).

    Called first thing, before rclpy starts a thread: threads inherit the policy."""
    env = os.environ if env is None else env
    words = sys.argv[1:] if argv is None else list(argv)
    if _command(words) not in LOW_PRIORITY_COMMANDS:
        return 0
    try:
        increment = int(env.get('BB_ROS2_NICE', NICE))
    except ValueError:
        increment = NICE
    if increment <= 0:
        return 0
    try:
        os.nice(increment)
    except OSError:
        return 0
    if env.get('BB_ROS2_IDLE', '1') != '0' and hasattr(os, 'SCHED_IDLE'):
        try:
            os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        except OSError:
            pass
    return increment


def autogroups_on() -> bool:
    """True where the kernel schedules sessions as groups (Linux ``sched_autogroup`` on)."""
    try:
        with open(AUTOGROUP_SWITCH, encoding='ascii') as f:
            return f.read().strip() == '1'
    except OSError:
        return False


def sessions_wanted(env=None) -> bool:
    """True where lowered commands (and their daemon) take a session of their own: the kernel
    groups sessions and ``BB_ROS2_SESSION`` is not ``0``."""
    env = os.environ if env is None else env
    return env.get('BB_ROS2_SESSION', '1') != '0' and autogroups_on()


def lower_session_group(nice: int, pid: int | str = 'self') -> bool:
    """Set the nice value of the scheduling group of ``pid``'s session (only ever lowered by an
    unprivileged process; the callers check :func:`sessions_wanted`); False where there is no
    such group or it was refused."""
    if nice <= 0:
        return False
    try:
        with open(f'/proc/{pid}/autogroup', 'w', encoding='ascii') as f:
            f.write(str(min(nice, 19)))
        return True
    except OSError:
        return False


def session_group_nice(pid: int | str = 'self') -> int | None:
    """The nice value of ``pid``'s session group (``/proc/PID/autogroup``), None without one."""
    try:
        with open(f'/proc/{pid}/autogroup', encoding='ascii') as f:
            return int(f.read().rsplit('nice', 1)[1])
    except (OSError, IndexError, ValueError):
        return None


def _die_with_parent(parent_pid: int) -> None:
    """In the child: SIGTERM when the parent dies (a ``kill -9`` of the command)."""
    import ctypes           # imported after the fork: ctypes.util costs 10 ms of CPU
    import ctypes.util
    try:
        prctl = ctypes.CDLL(ctypes.util.find_library('c') or None, use_errno=True).prctl
        prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (AttributeError, OSError):
        return
    if os.getppid() != parent_pid:
        os._exit(1)


def run_in_own_session(env=None) -> int | None:
    """For a command that :func:`lower_priority` lowered, where sessions are groups: fork.

    Returns None in the child, which now leads a session whose group has the process's nice
    value and goes on to run the command; the parent waits and returns the child's exit status
    (a child killed by a signal: the parent ends by the same signal). Returns None without
    forking where it does not apply (``BB_ROS2_SESSION=0``, no autogroups, no ``fork``)."""
    if os.nice(0) <= 0 or not sessions_wanted(env) or not hasattr(os, 'fork'):
        return None
    sys.stdout.flush()
    sys.stderr.flush()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:
        os.setsid()
        _die_with_parent(parent)
        lower_session_group(os.nice(0))
        return None
    return _wait_for(pid)


def _wait_for(pid: int) -> int:
    def forward(signum, _frame):
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass

    def stop(_signum, _frame):      # Ctrl-Z: stop the command, then this process
        forward(signal.SIGSTOP, None)
        signal.signal(signal.SIGTSTP, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTSTP)

    def resume(_signum, _frame):    # fg / bg
        signal.signal(signal.SIGTSTP, stop)
        forward(signal.SIGCONT, None)

    for signum in FORWARDED:
        signal.signal(signum, forward)
    signal.signal(signal.SIGTSTP, stop)
    signal.signal(signal.SIGCONT, resume)
    try:
        _, status = os.waitpid(pid, 0)     # resumed after each signal handler (PEP 475)
    except ChildProcessError:
        return 1
    code = os.waitstatus_to_exitcode(status)
    if code < 0:                    # killed by a signal: end the same way
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
        return 128 - code
    return code
