"""How a graph verb sees the graph: the daemon's cache, or a short-lived node of its own.

:class:`NodeStrategy` is ros2cli's ``NodeStrategy``: graph queries go to the running ``ros2``
daemon (:mod:`bb_ros2cli.daemon`) when there is one; otherwise (first use, ``--no-daemon``) the
daemon is started for the next command and this one creates its own hidden node
(:class:`DirectNode`, ros2cli's ``DirectNode``: ``_ros2cli_<pid>``), which is given
``--spin-time`` (0.5 s) to discover the graph. Service calls (``ros2 param``) go through the
daemon's node as well (:meth:`NodeStrategy.call_service`), so such a command makes no DDS
participant of its own either; verbs that need one (subscriptions, publishers) use
:attr:`NodeStrategy.direct`.

A participant that has just joined may not know the graph yet. A verb that names a target (a
node, a topic) therefore gives a fresh participant up to :data:`DISCOVERY_WAIT`
(``BB_ROS2CLI_DISCOVERY_WAIT``, 5 s) to see it: a direct node from its creation, the daemon
from its start (with the wait of the command that started it); a daemon that has been up
longer answers at once, so that a missing node or topic is reported without waiting.
"""

from __future__ import annotations

import os
import time
from typing import Callable, NamedTuple

from bb_ros2cli import daemon

# rclpy is imported where a verb needs it (a node of its own, a topic name to check): a verb
# answered from the daemon's cache (``node list``, ``node info``) then never loads it, which is
# 0.06 s of a command's 0.2 s of CPU (tools/bb_ros2cli/README.md, "CPU priority").

HIDDEN_NODE_PREFIX = '_'
NODE_NAME_PREFIX = '_ros2cli'
DEFAULT_SPIN_TIME = 0.5
# How long a fresh participant (a direct node) is given to discover a named target.
DISCOVERY_WAIT = daemon.discovery_wait()
POLL_PERIOD = 0.05
_NO_DAEMON = object()   # NodeStrategy._from_daemon: no daemon answered


def add_spin_time_argument(parser) -> None:
    """``--spin-time`` of the verbs that always use a node of their own."""
    parser.add_argument(
        '--spin-time', type=float, default=DEFAULT_SPIN_TIME,
        help='Spin time in seconds to wait for discovery (default: %(default)s)')


def add_strategy_arguments(parser) -> None:
    """ros2cli's NodeStrategy options: ``--spin-time`` and ``--no-daemon``."""
    parser.add_argument(
        '--spin-time', type=float, default=DEFAULT_SPIN_TIME,
        help='Spin time in seconds to wait for discovery (only applies when not using an '
             'already running daemon)')
    parser.add_argument(
        '--no-daemon', action='store_true',
        help='Do not spawn nor use an already running daemon')


class NodeName(NamedTuple):
    name: str
    namespace: str
    full_name: str


class DirectNode:
    """rclpy initialised, one hidden node, discovery given time; everything undone on exit."""

    started: float  # time.monotonic() when the node was created

    def __init__(self, args=None, *, node_name: str | None = None, discover: bool = True):
        import rclpy
        self._args = args
        rclpy.init()
        use_sim_time = bool(getattr(args, 'use_sim_time', False))
        overrides = []
        if use_sim_time:
            from rclpy.parameter import Parameter
            overrides.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
        name = node_name or f'{NODE_NAME_PREFIX}_{os.getpid()}'
        self.node = rclpy.create_node(
            name, start_parameter_services=False, parameter_overrides=overrides,
            automatically_declare_parameters_from_overrides=bool(overrides))
        self.started = time.monotonic()
        if discover:
            self.spin_for(getattr(args, 'spin_time', DEFAULT_SPIN_TIME) or 0.0)

    def __enter__(self) -> 'DirectNode':
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - the context may already be shut down by Ctrl-C
            pass
        import rclpy
        rclpy.try_shutdown()

    def query(self, method: str, *args):
        """A graph query by name, as the daemon answers it (rclpy Node or rclpy.action)."""
        if method.startswith('get_action_'):
            import rclpy.action
            return getattr(rclpy.action, method)(self.node, *args)
        return getattr(self.node, method)(*args)

    def spin_for(self, seconds: float) -> None:
        import rclpy
        deadline = time.monotonic() + seconds
        while rclpy.ok() and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` holds (True) or ``timeout`` seconds pass (False)."""
        import rclpy
        deadline = time.monotonic() + timeout
        while rclpy.ok():
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return False


def call_service_direct(node, srv_type, service: str, request, timeout: float):
    """One service call from ``node`` (see :meth:`NodeStrategy.call_service`)."""
    import rclpy
    client = node.create_client(srv_type, service)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError('Wait for service timed out')
        future = client.call_async(request)
        # A server that exists but never answers (a node not spinning) must not hang the
        # command (ros2cli would wait forever).
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise RuntimeError('Timed out waiting for the response')
        response = future.result()
        if response is None:
            raise RuntimeError(f'Exception while calling service {service}: '
                               f'{future.exception()}')
        return response
    finally:
        node.destroy_client(client)


class NodeStrategy:
    """Graph queries from the daemon if one runs, else from a :class:`DirectNode` (see above).

    ``spawn=False``: never start a daemon (``ros2 daemon`` itself, verbs of ros2cli that use a
    direct node only).
    """

    def __init__(self, args=None, *, spawn: bool = True):
        self._args = args
        self._direct: DirectNode | None = None
        self.daemon: daemon.DaemonClient | None = None
        self._daemon_started = 0.0
        self._daemon_settle = 0.0
        if not getattr(args, 'no_daemon', False):
            self.daemon = daemon.connect()
            if self.daemon is not None:
                state = self.daemon.call('status')
                self._daemon_started = time.monotonic() - state['age_s']
                self._daemon_settle = state['settle_s']
            elif spawn:
                try:
                    daemon.spawn()  # for the next command; this one discovers by itself
                except (OSError, RuntimeError):
                    pass

    def __enter__(self) -> 'NodeStrategy':
        return self

    def __exit__(self, *exc) -> None:
        if self.daemon is not None:
            self.daemon.close()
        if self._direct is not None:
            self._direct.__exit__(*exc)

    @property
    def direct(self) -> DirectNode:
        """A node of this command's own (created on first use, without the fixed spin)."""
        if self._direct is None:
            self._direct = DirectNode(self._args, discover=False)
        return self._direct

    @property
    def uses_daemon(self) -> bool:
        return self.daemon is not None

    def _from_daemon(self, method: str, *args):
        """The daemon's answer to ``method``, or :data:`_NO_DAEMON` when none runs or it went
        away (this command then discovers the graph by itself from here on)."""
        if self.daemon is None:
            return _NO_DAEMON
        try:
            return self.daemon.call(method, *args)
        except ConnectionError:  # the daemon went away: carry on by ourselves
            self.daemon.close()
            self.daemon = None
            self.direct.spin_for(self._spin_time())
            return _NO_DAEMON
        except daemon.DaemonError as e:
            raise RuntimeError(str(e))

    def query(self, method: str, *args):
        answer = self._from_daemon(method, *args)
        return self.direct.query(method, *args) if answer is _NO_DAEMON else answer

    def call_service(self, srv_type, service: str, request, timeout: float):
        """``request`` to ``service`` (``srv_type``, e.g. ``rcl_interfaces.srv.GetParameters``):
        made by the daemon's node if a daemon runs, else by this command's direct node; the
        response, or RuntimeError (``Wait for service timed out``, ``Timed out waiting for
        the response``)."""
        if self.daemon is not None:
            import base64
            from rclpy.serialization import deserialize_message, serialize_message
            raw = base64.b64encode(serialize_message(request)).decode('ascii')
            answer = self._from_daemon('call_service', service,
                                       daemon.service_type_name(srv_type), raw, timeout)
            if answer is not _NO_DAEMON:
                return deserialize_message(base64.b64decode(answer), srv_type.Response)
        return call_service_direct(self.direct.node, srv_type, service, request, timeout)

    def _spin_time(self) -> float:
        return getattr(self._args, 'spin_time', DEFAULT_SPIN_TIME) or 0.0

    def _participant_started(self) -> float:
        return self._daemon_started if self.daemon is not None else self.direct.started

    def _pause(self, seconds: float) -> None:
        if self.daemon is not None:
            time.sleep(max(0.0, seconds))
        else:
            self.direct.spin_for(seconds)

    def discover(self) -> None:
        """Give discovery ``--spin-time`` (counted from when the participant joined)."""
        remaining = self._participant_started() + self._spin_time() - time.monotonic()
        if remaining > 0:
            self._pause(remaining)

    def wait_until(self, predicate: Callable[[], bool]) -> bool:
        """True once ``predicate()`` holds; False when it does not and the participant has had
        its discovery time (a direct node :data:`DISCOVERY_WAIT`, the daemon its own)."""
        if self.daemon is None:
            self.direct  # noqa: B018 - joins the graph now (its discovery time starts)
        while self.daemon is not None or _rclpy_ok():
            if predicate():
                return True
            settle = self._daemon_settle if self.daemon is not None else DISCOVERY_WAIT
            if time.monotonic() >= self._participant_started() + settle:
                return False
            self._pause(POLL_PERIOD)
        return False


def _rclpy_ok() -> bool:
    import rclpy
    return rclpy.ok()


def is_hidden(name: str) -> bool:
    """ROS 2's rule for hidden topic, service and node names: a token of the name begins with
    ``_`` (design.ros2.org, "Topic and Service name mapping"; rclpy's
    ``topic_or_service_is_hidden``, which imports all of rclpy; a test holds the two equal)."""
    return any(token.startswith(HIDDEN_NODE_PREFIX) for token in name.split('/'))


def expand_topic(topic_name: str) -> str:
    """Fully qualified topic name as ros2cli resolves it (RuntimeError if invalid)."""
    import rclpy
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name
    try:
        expanded = expand_topic_name(topic_name, NODE_NAME_PREFIX, '/')
    except ValueError as e:
        raise RuntimeError(e)
    try:
        validate_full_topic_name(expanded)
    except rclpy.exceptions.InvalidTopicNameException as e:
        raise RuntimeError(e)
    return expanded


# The helpers below take a ``graph``: a NodeStrategy or a DirectNode (anything with query()).

def get_topic_names_and_types(graph, include_hidden_topics: bool = False):
    names_and_types = graph.query('get_topic_names_and_types')
    if not include_hidden_topics:
        names_and_types = [(n, t) for (n, t) in names_and_types
                           if not is_hidden(n)]
    return names_and_types


def topic_types(graph, topic_name: str) -> list[str] | None:
    for name, types in graph.query('get_topic_names_and_types'):
        if name == topic_name:
            return list(types)
    return None


def get_node_names(graph, include_hidden_nodes: bool = False) -> list[NodeName]:
    out = []
    for name, namespace in graph.query('get_node_names_and_namespaces'):
        full = namespace + name if namespace.endswith('/') else namespace + '/' + name
        out.append(NodeName(name, namespace, full))
    if not include_hidden_nodes:
        out = [n for n in out if not n.name.startswith(HIDDEN_NODE_PREFIX)]
    return out


def absolute_node_name(node_name: str | None) -> str | None:
    if not node_name:
        return None
    return node_name if node_name.startswith('/') else '/' + node_name


def split_node_name(full_name: str) -> tuple[str, str]:
    """``/ns/name`` -> (``name``, ``/ns``)."""
    namespace, _, name = full_name.rpartition('/')
    return name, namespace or '/'


def wait_for_node(strategy: NodeStrategy, node_name: str, include_hidden: bool) -> bool:
    """True once ``node_name`` is in the graph; False when a settled participant lacks it."""
    return strategy.wait_until(
        lambda: node_name in {n.full_name for n in get_node_names(strategy, include_hidden)})
