"""Entry point of the ``ros2`` console script.

If the real ros2cli is importable, it runs and this module does nothing else. Otherwise the
subset in this package runs, with ros2cli's conventions: a verb returns 0, or a message that is
printed on stderr with exit status 1; argparse errors exit with 2; Ctrl-C ends quietly with 0.

Introspection commands yield the CPU to the graph: nice +10, ``SCHED_IDLE`` and a session of
their own whose scheduling group has the same nice value (:mod:`bb_ros2cli.priority` says
why each is needed and how to switch them off); ``ros2 run`` and ``ros2 bag`` keep the
shell's priority.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import signal
import sys

from bb_ros2cli.priority import lower_priority, run_in_own_session

_interrupted = False


def _real_ros2cli_main():
    """ros2cli's main when ros2cli is installed (a full ROS 2 install), else None."""
    try:
        found = importlib.util.find_spec('ros2cli') is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return None
    from ros2cli.cli import main as real_main
    return real_main


def _on_sigint(signum, frame):
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


COMMANDS = (
    ('bag', 'Various rosbag related sub-commands'),
    ('daemon', 'Various daemon related sub-commands'),
    ('interface', 'Show information about ROS interfaces'),
    ('node', 'Various node related sub-commands'),
    ('param', 'Various param related sub-commands'),
    ('pkg', 'Various package related sub-commands'),
    ('run', 'Run a package specific executable'),
    ('service', 'Various service related sub-commands'),
    ('topic', 'Various topic related sub-commands'),
)


def _populate(name: str, command_parser) -> None:
    """Add the verbs of one command (imported only when that command runs: rclpy is slow)."""
    if name == 'bag':
        from bb_ros2cli import bag
        _add_verbs(command_parser, name, bag.add_arguments)
    elif name == 'run':
        from bb_ros2cli import pkg
        pkg.add_run_arguments(command_parser)
    elif name == 'pkg':
        from bb_ros2cli import pkg
        _add_verbs(command_parser, name, pkg.add_pkg_arguments)
    elif name == 'topic':
        from bb_ros2cli import topic
        _add_verbs(command_parser, name, topic.add_arguments)
    elif name == 'node':
        from bb_ros2cli import node
        _add_verbs(command_parser, name, node.add_arguments)
    elif name == 'daemon':
        from bb_ros2cli import daemon
        _add_verbs(command_parser, name, daemon.add_arguments)
    elif name == 'interface':
        from bb_ros2cli import interface
        _add_verbs(command_parser, name, interface.add_arguments)
    elif name == 'service':
        from bb_ros2cli import service
        _add_verbs(command_parser, name, service.add_arguments)
    elif name == 'param':
        from bb_ros2cli import param
        _add_verbs(command_parser, name, param.add_arguments)


def build_parser(argv=None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ros2',
        description='ros2 is an extensible command-line tool for ROS 2.\n\n'
                    "(balancebot's subset of ros2cli for pip installs: bag, daemon, interface, "
                    'node, param, pkg, run, service, topic)',
        formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(title='Commands', dest='_command', metavar='')
    words = sys.argv[1:] if argv is None else list(argv)
    selected = next((w for w in words if not w.startswith('-')), None)
    for name, help_text in COMMANDS:
        command_parser = commands.add_parser(name, help=help_text)
        if name == selected:
            _populate(name, command_parser)
    return parser


def _add_verbs(command_parser, name, add_arguments) -> None:
    verbs = command_parser.add_subparsers(title='Commands', dest='_verb', metavar='')
    add_arguments(verbs)
    command_parser.set_defaults(_command_parser=command_parser)
    command_parser.epilog = f"Call `ros2 {name} <command> -h` for more detailed usage."


def _run(argv) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    verb_main = getattr(args, 'verb_main', None)
    if verb_main is None:
        target = getattr(args, '_command_parser', parser)
        target.print_help()
        return 0
    rc = verb_main(args)
    if rc is None or rc == 0:
        return 0
    if isinstance(rc, int):
        return rc
    print(rc, file=sys.stderr)
    return 1


def main(argv=None) -> int:
    if lower_priority(argv):
        waited = run_in_own_session()
        if waited is not None:      # the parent: the command ran in the child
            return waited
    real = _real_ros2cli_main()
    if real is not None:
        return real(argv=argv) if argv is not None else real()

    signal.signal(signal.SIGINT, _on_sigint)
    try:
        return _run(argv)
    except KeyboardInterrupt:
        return 0
    except BrokenPipeError:
        # The reader went away (e.g. `| head`): stop quietly.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except (RuntimeError, ValueError) as e:
        if _interrupted:
            return 0
        print(e, file=sys.stderr)
        return 1
    except Exception:  # noqa: BLE001
        if _interrupted:  # rclpy calls failing because Ctrl-C shut the context down
            return 0
        raise
    finally:
        rclpy = sys.modules.get('rclpy')
        if rclpy is not None:
            try:
                rclpy.try_shutdown()
            except Exception:  # noqa: BLE001
                pass


if __name__ == '__main__':
    sys.exit(main())
