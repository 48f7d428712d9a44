"""How every balancebot node process runs: init, spin, and a quiet, clean shutdown.

``run_node(MyNode, args)`` is the whole ``main()`` of a node: ``rclpy.init``, build the node,
spin it until Ctrl-C / SIGTERM / an external shutdown, then destroy it and shut down. It spins
with rclpy's EventsExecutor (about half the CPU and latency of the single-threaded executor
here), polled with a timeout because its untimed ``spin()`` busy-loops in the Jazzy wheels:
``spin_until_future_complete`` on a future that never completes, which handles every event of
``POLL`` seconds in C++ (``spin_once`` returns to Python after each one: about 5 % more CPU in
a composed 200 Hz graph).
``BB_EXECUTOR=single`` selects the single-threaded executor instead.

SIGINT and SIGTERM end the spin loop quietly: the handlers only set a flag (the loop polls it
at least every ``POLL`` seconds), so no KeyboardInterrupt is ever raised inside a callback (the
EventsExecutor would log it as a FATAL exception in that callback).

SIGTERM is also what every node gets when its launcher dies (the parent-death signal of
``bb_bringup.launcher.processes``), all at once on a loaded machine: the node is then destroyed
(its ``destroy_node`` zeroes what it drives, e.g. the controller's last ``/wheel_pwm``), the
context shut down and destroyed (the DDS participant goes, with its shared-memory files), and
the process ends at once with ``os._exit``, without the interpreter's finalisation: that
finalisation (module teardown, garbage collection of numpy, scipy, pybullet) took 0.2-0.4 s of
the 0.3-0.5 s a node needed to end after a SIGTERM here, and five nodes end together
(docs/launcher.md). SIGINT (Ctrl-C, the launcher's teardown) ends the ordinary way.

Once its nodes are built, :func:`spin_nodes` freezes the start-up's objects out of the garbage
collector's reach and times every later collection (:mod:`bb_common.gc_pauses`): a full
collection of a node process took 17-20 ms here, a stall a 200 Hz loop feels. A collection
longer than ``gc_pauses.SLOW`` is logged as a warning. ``BB_GC_FREEZE=0`` leaves the collector
as Python sets it up (for comparison).

A node whose constructor raises ``ValueError`` (a bad parameter) exits with status 2 after
logging the reason, so a launcher can tell a refused configuration from a crash.
The run-time half of that rule (a change refused with the reason, nothing changed) is
:class:`bb_common.node_params.NodeParameters`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from bb_common import gc_pauses
from bb_common.throttled_log import ThrottledLogger

EXIT_BAD_PARAMETER = 2
POLL = 0.1  # s: longest a stop request waits for the spin loop

_stop = threading.Event()
_stop_signal: list[int] = []   # the signal that asked for the stop (first one)


def _request_stop(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    if not _stop_signal:
        _stop_signal.append(signum)
    _stop.set()


def _exit_now(status: int) -> None:
    """End the process now (after a SIGTERM): the context destroyed, streams flushed,
    ``os._exit`` (no interpreter finalisation)."""
    import logging
    with contextlib.suppress(Exception):
        rclpy.get_default_context().destroy()    # the DDS participant and its shm files
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(status)


def make_executor(context=None):
    """The executor nodes of this project spin with (see module docstring)."""
    if os.environ.get('BB_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def spin(node, executor=None, poll: float = POLL) -> None:
    """Spin ``node`` until its context shuts down or a stop is requested (SIGINT, SIGTERM).

    The timeout keeps the EventsExecutor from busy-looping and bounds the reaction to a stop.
    """
    spin_nodes([node], executor, poll)


def spin_nodes(nodes, executor=None, poll: float = POLL, until=None) -> None:
    """:func:`spin` for several nodes of one context with one executor (a component
    container): an exception raised in a callback ends the spin and propagates, as does one
    set on the future ``until`` (which also ends the spin when it completes)."""
    executor = executor or make_executor(nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    monitor = _watch_collections(nodes[0].get_logger())
    until = until if until is not None else Future()   # by default one that never completes
    if isinstance(executor, SingleThreadedExecutor):
        def spin_for(timeout):
            executor.spin_once(timeout_sec=timeout)
    else:
        def spin_for(timeout):
            executor.spin_until_future_complete(until, timeout_sec=timeout)
    try:
        while nodes[0].context.ok() and not _stop.is_set():
            spin_for(poll)
            if until.done():
                until.result()     # raises what the future was given
                break
    finally:
        monitor.uninstall()
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()


def _watch_collections(logger) -> gc_pauses.PauseMonitor:
    """Freeze the start-up's objects (unless ``BB_GC_FREEZE=0``) and warn of slow collections."""
    if os.environ.get('BB_GC_FREEZE', '1') != '0':
        gc_pauses.freeze()

    throttled = ThrottledLogger(logger)

    def slow(generation: int, seconds: float) -> None:
        throttled.warning(f'garbage collection (generation {generation}) took '
                          f'{seconds * 1e3:.1f} ms', 5.0)

    return gc_pauses.PauseMonitor(on_slow=slow).install()


def stop_on_signals() -> None:
    """SIGINT and SIGTERM end :func:`spin` quietly (see module docstring)."""
    _stop.clear()
    _stop_signal.clear()
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)


def run_node(factory: Callable[..., object], args=None, *,
             finish: Callable[[object, int], int] | None = None, **kwargs) -> int:
    """Init rclpy, build ``factory(**kwargs)``, spin it, and always shut down cleanly.

    ``finish(node, status)`` (node None if it was never built) gives the final exit status
    once the node is destroyed, also on a SIGTERM, after which the process ends at once
    (see the module docstring).
    """
    stop_on_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    status = 0
    try:
        node = factory(**kwargs)
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        # A refused configuration: say why, exit with a distinct status.
        print(f'[ERROR] {exc}', file=sys.stderr)
        status = EXIT_BAD_PARAMETER
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if finish is not None:
        status = finish(node, status)
    if _stop_signal and _stop_signal[0] == signal.SIGTERM and \
            threading.current_thread() is threading.main_thread():
        _exit_now(status)
    return status
