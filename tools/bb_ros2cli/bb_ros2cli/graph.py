"""The short-lived node every graph verb uses (ros2cli's ``DirectNode``), plus graph helpers.

There is no ros2 daemon here: each command creates its own hidden node (``_ros2cli_<pid>``),
spins ``--spin-time`` seconds for discovery (ros2cli's default 0.5 s) and, where a verb names a
target (a topic, a node), keeps spinning until the target shows up or ``wait`` seconds pass.
"""

from __future__ import annotations

import os
import time
from typing import Callable, NamedTuple

import rclpy
from rclpy.expand_topic_name import expand_topic_name
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.validate_full_topic_name import validate_full_topic_name

HIDDEN_NODE_PREFIX = '_'
DEFAULT_SPIN_TIME = 0.5
# How long a verb that names a target (node, topic) waits for it to be discovered. Fast DDS
# usually discovers a local participant within 0.1 s, but on a loaded machine it can take a
# few seconds (its announcement period after the initial burst is 3 s).
try:
    DEFAULT_TARGET_WAIT = float(os.environ.get('BB_ROS2CLI_DISCOVERY_WAIT', '10'))
except ValueError:
    DEFAULT_TARGET_WAIT = 10.0


def add_spin_time_argument(parser) -> None:
    parser.add_argument(
        '--spin-time', type=float, default=DEFAULT_SPIN_TIME,
        help='Spin time in seconds to wait for discovery (default: %(default)s)')


class NodeName(NamedTuple):
    name: str
    namespace: str
    full_name: str


class DirectNode:
    """rclpy initialised, one hidden node, discovery given time; everything undone on exit."""

    def __init__(self, args=None, *, node_name: str | None = None, discover: bool = True):
        self._args = args
        rclpy.init()
        use_sim_time = bool(getattr(args, 'use_sim_time', False))
        overrides = []
        if use_sim_time:
            from rclpy.parameter import Parameter
            overrides.append(Parameter('use_sim_time', Parameter.Type.BOOL, True))
        name = node_name or f'{HIDDEN_NODE_PREFIX}ros2cli_{os.getpid()}'
        self.node = rclpy.create_node(
            name, start_parameter_services=False, parameter_overrides=overrides,
            automatically_declare_parameters_from_overrides=bool(overrides))
        if discover:
            self.spin_for(getattr(args, 'spin_time', DEFAULT_SPIN_TIME) or 0.0)

    def __enter__(self) -> 'DirectNode':
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 - the context may already be shut down by Ctrl-C
            pass
        rclpy.try_shutdown()

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while rclpy.ok() and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` holds (True) or ``timeout`` seconds pass (False)."""
        deadline = time.monotonic() + timeout
        while rclpy.ok():
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return False


def expand_topic(node, topic_name: str) -> str:
    """Fully qualified topic name as ros2cli resolves it (RuntimeError if invalid)."""
    try:
        expanded = expand_topic_name(topic_name, node.get_name(), node.get_namespace())
    except ValueError as e:
        raise RuntimeError(e)
    try:
        validate_full_topic_name(expanded)
    except rclpy.exceptions.InvalidTopicNameException as e:
        raise RuntimeError(e)
    return expanded


def get_topic_names_and_types(node, include_hidden_topics: bool = False):
    names_and_types = node.get_topic_names_and_types()
    if not include_hidden_topics:
        names_and_types = [(n, t) for (n, t) in names_and_types if not topic_or_service_is_hidden(n)]
    return names_and_types


def topic_types(node, topic_name: str) -> list[str] | None:
    for name, types in node.get_topic_names_and_types():
        if name == topic_name:
            return list(types)
    return None


def get_node_names(node, include_hidden_nodes: bool = False) -> list[NodeName]:
    out = []
    for name, namespace in node.get_node_names_and_namespaces():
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


def wait_for_node(direct: DirectNode, node_name: str, include_hidden: bool, timeout: float) -> bool:
    return direct.spin_until(
        lambda: node_name in {n.full_name for n in get_node_names(direct.node, include_hidden)},
        timeout)
