"""ROS 2 composition in rclpy: several nodes in one process, one context, one executor.

    ros2 run bb_bringup component_container bb_imu/imu_node bb_imu/encoder_node \\
        bb_kalman/kalman_node bb_control/lqr_node bb_sim/sim_node \\
        --ros-args --params-file robot.yaml --params-file run_params.yaml -p use_sim_time:=true

A COMPONENT is ``PKG/EXE``: the node that ``ros2 run PKG EXE`` runs, which each node package
registers under that executable's name in the ``bb_components`` entry-point group of its
``setup.py`` (the node class, or a factory such as ``bb_control.controller_node:lqr_component``;
rclcpp's ``rclcpp_components_register_node`` does the same for C++). ``module:attribute`` (or
``path/to/file.py:attribute``) names any other node class or factory. Components are built in
the order given (put the sim last).

Everything from ``--ros-args`` on is rclpy's global arguments, so every node gets its
parameters exactly as the node of a ``ros2 run`` with the same arguments would: the sections of
the parameter files by node name (and ``/**``), then ``-p``. Node names, topics, services and
sim time are those of the separate processes; only the transport between them stays in the
process, and the nodes' clocks share one ``/clock`` subscription (bb_bringup.shared_clock).

The nodes spin with one executor (bb_common.node_runtime's: the EventsExecutor, or
``BB_EXECUTOR=single``). SIGINT/SIGTERM stop the container cleanly; the nodes are destroyed in
the reverse order of their construction, so the sim stops first. When a node fails (a callback
raises, the sim thread dies, or a constructor refuses its parameters), the container stops all
of them the same way, names the node on stderr and in ``--failure-file`` (JSON: ``node``,
``component``, ``reason``, ``traceback``), and exits with status 1 (2 for refused parameters).
When a node shuts the context down itself (the sim at its ``duration``) the container exits 0.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import sys
import traceback
from importlib.metadata import entry_points

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from bb_bringup.intra_process import IntraProcess
from bb_bringup.shared_clock import SharedClock
from bb_common.node_runtime import EXIT_BAD_PARAMETER, make_executor, spin_nodes, stop_on_signals

GROUP = 'bb_components'
_RCLPY_DIR = os.path.dirname(rclpy.__file__)
EXIT_NODE_FAILED = 1


def _normal(name: str) -> str:
    return name.replace('-', '_').lower()


def _load_module(module: str):
    """A module by name, or a Python file by path (``path/to/file.py``)."""
    if not module.endswith('.py'):
        return importlib.import_module(module)
    spec = importlib.util.spec_from_file_location(
        os.path.splitext(os.path.basename(module))[0], module)
    if spec is None or spec.loader is None:
        raise ImportError(f'cannot load {module}')
    loaded = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loaded)
    return loaded


def resolve(component: str):
    """The node class or factory of ``PKG/EXE`` (entry point) or ``module:attribute``."""
    if ':' in component:
        module, _, attr = component.rpartition(':')
        try:
            return getattr(_load_module(module), attr)
        except (ImportError, AttributeError, OSError) as exc:
            raise LookupError(f'component {component!r}: {exc}') from None
    pkg, sep, exe = component.partition('/')
    if not sep or not pkg or not exe:
        raise LookupError(f'component {component!r}: expected PKG/EXE or module:attribute')
    found = [ep for ep in entry_points(group=GROUP)
             if ep.name == exe and ep.dist is not None and _normal(ep.dist.name) == _normal(pkg)]
    if not found:
        known = sorted(f'{_normal(ep.dist.name)}/{ep.name}' for ep in entry_points(group=GROUP)
                       if ep.dist is not None)
        raise LookupError(f'component {component!r} not found (registered: {", ".join(known)})')
    return found[0].load()


def culprit(exc: BaseException, nodes) -> str | None:
    """The name of the node whose code raised ``exc``: in the frames below the executor (rclpy
    and the spin loop left out), the outermost that runs a method of one of ``nodes``
    (``self``) or a closure over one (``node``)."""
    by_id = {id(n): n for n in nodes}
    frames = []
    tb = exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if frame.f_code is spin_nodes.__code__ or \
                os.path.dirname(frame.f_code.co_filename).startswith(_RCLPY_DIR):
            frames = []   # the executor's own frames and everything above them
        else:
            frames.append(frame)
        tb = tb.tb_next
    for frame in frames:
        for key in ('self', 'node'):
            if id(frame.f_locals.get(key)) in by_id:
                return by_id[id(frame.f_locals[key])].get_name()
    return None


class Container:
    """Build components in one context, spin them with one executor, report a failure."""

    def __init__(self, components, args=None, intra_process: bool = True):
        self.components = list(components)
        self.intra_process = IntraProcess() if intra_process else None
        self.factories = [resolve(c) for c in self.components]   # LookupError: bad name
        self.args = args
        self.nodes = []
        self.clock = SharedClock()   # one /clock subscription for every node's time source
        self.failure: dict | None = None
        self.status = 0

    def _fail(self, node, component, reason, exc=None, status=EXIT_NODE_FAILED) -> None:
        if self.failure is None:
            self.failure = {'node': node, 'component': component, 'reason': reason,
                            'traceback': ''.join(traceback.format_exception(exc)) if exc else ''}
            self.status = status

    def build(self) -> bool:
        for component, factory in zip(self.components, self.factories):
            try:
                node = factory()
                self.nodes.append(node)
                self.clock.add(node)
            except ValueError as exc:   # a refused parameter (as run_node's exit status 2)
                self._fail(None, component, f'refused its parameters: {exc}', exc,
                           EXIT_BAD_PARAMETER)
                return False
            except Exception as exc:  # noqa: BLE001 - reported, the container stops
                self._fail(None, component, f'failed to start: {exc!r}', exc)
                return False
        return True

    def spin(self) -> None:
        executor = make_executor(self.nodes[0].context)
        ipc = self.intra_process
        if ipc is not None:
            ipc.attach(executor)
        try:
            spin_nodes(self.nodes, executor, until=ipc.failed if ipc is not None else None)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception as exc:  # noqa: BLE001 - a callback raised: stop every node
            name = culprit(exc, self.nodes)
            self._fail(name, self._component_of(name), f'raised {exc!r}', exc)
        if ipc is not None:
            ipc.attach(None)
        for node in self.nodes:   # a node that failed in a thread of its own (the sim's)
            failed = getattr(node, 'failure', None)
            if failed:
                self._fail(node.get_name(), self._component_of(node.get_name()),
                           f'failed: {failed}')

    def _component_of(self, name):
        for component, node in zip(self.components, self.nodes):
            if node.get_name() == name:
                return component
        return None

    def destroy(self) -> None:
        """Every node, the last built first (the sim: no more physics on a stale command)."""
        while self.nodes:
            node = self.nodes.pop()
            try:
                self.clock.remove(node)
                node.destroy_node()
            except Exception as exc:  # noqa: BLE001 - the others must still go
                print(f'[component_container] destroying {node.get_name()}: {exc!r}',
                      file=sys.stderr)

    def run(self) -> int:
        stop_on_signals()
        rclpy.init(args=self.args, signal_handler_options=SignalHandlerOptions.NO)
        uninstall = self.intra_process.install() if self.intra_process is not None else None
        try:
            if self.build():
                self.spin()
        finally:
            self.destroy()
            if uninstall is not None:
                uninstall()
                print(f'[component_container] {self.intra_process.summary()}', file=sys.stderr,
                      flush=True)
            rclpy.try_shutdown()
        return self.status


def command(components, params: dict, params_files=(), directory: str | None = None,
            intra_process: bool = True) -> list:
    """The argv of a container running ``components`` with per-node ``params``
    ({node name: {name: value}}, written as one parameter file into ``directory``, a new
    temporary folder by default) after ``params_files``: what separate ``ros2 run ... -p``
    command lines would give each node (``intra_process`` False: ``--no-intra-process``)."""
    import tempfile

    import yaml

    from bb_common.graph_env import find_executable
    directory = directory or tempfile.mkdtemp(prefix='bb-container-')
    path = os.path.join(directory, 'container_params.yaml')
    with open(path, 'w', encoding='utf-8') as f:
        # rcl's parser refuses YAML aliases: a dict given to two nodes is written twice
        yaml.safe_dump(json.loads(json.dumps(
            {n: {'ros__parameters': v} for n, v in params.items() if v})), f)
    files = [a for p in (*params_files, path) for a in ('--params-file', p)]
    return [find_executable('bb_bringup', 'component_container'), *components,
            *([] if intra_process else ['--no-intra-process']), '--ros-args', *files]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='component_container',
        description='Run several balancebot nodes in one process with one executor '
                    '(arguments after --ros-args reach every node).')
    p.add_argument('components', nargs='+', metavar='COMPONENT',
                   help='PKG/EXE (e.g. bb_control/lqr_node) or module:attribute; built in '
                        'this order')
    p.add_argument('--failure-file', metavar='FILE',
                   help='on a node failure, write it here as JSON (node, component, reason)')
    p.add_argument('--no-intra-process', dest='intra_process', action='store_false',
                   help='every message over DDS, also between the nodes of this process '
                        '(by default a topic only they hear skips DDS: bb_bringup.intra_process)')
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = ((argv[:argv.index('--ros-args')], argv[argv.index('--ros-args'):])
                if '--ros-args' in argv else (argv, []))
    opts = build_parser().parse_args(own)
    try:
        container = Container(opts.components, args=['component_container', *ros],
                              intra_process=opts.intra_process)
    except LookupError as exc:
        print(f'component_container: error: {exc}', file=sys.stderr)
        return EXIT_BAD_PARAMETER
    status = container.run()
    failure = container.failure
    if failure is not None:
        who = failure['node'] or failure['component']
        print(f'[component_container] node {who} {failure["reason"]}\n{failure["traceback"]}',
              file=sys.stderr, flush=True)
        if opts.failure_file:
            with open(opts.failure_file, 'w', encoding='utf-8') as f:
                json.dump(failure, f, indent=2)
    return status


if __name__ == '__main__':
    sys.exit(main())
