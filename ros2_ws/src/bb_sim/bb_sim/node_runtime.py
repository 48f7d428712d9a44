"""How every balancebot node process runs: init, spin, and a quiet, clean shutdown.

``run_node(MyNode, args)`` is the whole ``main()`` of a node: ``rclpy.init``, build the node,
spin it until Ctrl-C / SIGTERM / an external shutdown, then destroy it and shut down. It spins
with rclpy's EventsExecutor (about half the CPU and latency of the single-threaded executor
here), polled with a timeout because its untimed ``spin()`` busy-loops in the Jazzy wheels.
``BB_EXECUTOR=single`` selects the single-threaded executor instead.

A node whose constructor raises ``ValueError`` (a bad parameter) exits with status 2 after
logging the reason, so a launcher can tell a refused configuration from a crash.
"""

from __future__ import annotations

import os
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXIT_BAD_PARAMETER = 2


def make_executor(context=None):
    """The executor nodes of this project spin with (see module docstring)."""
    if os.environ.get('BB_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def spin(node, executor=None, poll: float = 0.5) -> None:
    """Spin ``node`` until the context shuts down (timeouts keep EventsExecutor from busy-looping)."""
    executor = executor or make_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=poll)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run_node(factory: Callable[..., object], args=None, **kwargs) -> int:
    """Init rclpy, build ``factory(**kwargs)``, spin it, and always shut down cleanly."""
    rclpy.init(args=args)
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
    return status
