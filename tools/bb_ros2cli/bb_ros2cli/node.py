"""``ros2 node list|info`` (output as ros2node of ROS 2 Jazzy)."""

from __future__ import annotations

import sys

from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from bb_ros2cli import graph

NONUNIQUE_WARNING = ('WARNING: Be aware that there are nodes in the graph that share an exact '
                     'name, which can have unintended side effects.')
INFO_NONUNIQUE_WARNING = ('There are {num_nodes} nodes in the graph with the exact name '
                          '"{node_name}". You are seeing information about only one of them.')


def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('list', help='Output a list of available nodes')
    p.add_argument('-a', '--all', action='store_true', help='Display all nodes even hidden ones')
    p.add_argument('-c', '--count-nodes', action='store_true',
                   help='Only display the number of nodes discovered')
    graph.add_spin_time_argument(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('info', help='Output information about a node')
    p.add_argument('node_name', help='Fully qualified node name to request information')
    p.add_argument('--include-hidden', action='store_true',
                   help='Display hidden topics, services, and actions as well')
    graph.add_spin_time_argument(p)
    p.set_defaults(verb_main=info_main)


def list_main(args):
    with graph.DirectNode(args) as direct:
        names = sorted(n.full_name for n in graph.get_node_names(direct.node, args.all))
        if args.count_nodes:
            print(len(names))
            return 0
        if len(names) != len(set(names)):
            print(NONUNIQUE_WARNING, file=sys.stderr)
        for name in names:
            print(name)
    return 0


def _print_names_and_types(names_and_types) -> None:
    print(*['    ' + name + ': ' + ', '.join(types) for name, types in names_and_types], sep='\n')


def _visible(names_and_types, include_hidden: bool):
    return [(n, t) for n, t in names_and_types if include_hidden or not topic_or_service_is_hidden(n)]


def _actions(node, name, namespace, kind):
    try:
        from rclpy.action import graph as action_graph
    except ImportError:  # pragma: no cover
        return []
    fn = getattr(action_graph, f'get_action_{kind}_names_and_types_by_node')
    return fn(node, name, namespace)


def info_main(args):
    with graph.DirectNode(args, discover=False) as direct:
        node = direct.node
        target = args.node_name
        graph.wait_for_node(direct, target, True, graph.DEFAULT_TARGET_WAIT)
        full_names = [n.full_name for n in graph.get_node_names(node, args.include_hidden)]
        count = full_names.count(target)
        if count > 1:
            print(INFO_NONUNIQUE_WARNING.format(num_nodes=count, node_name=target),
                  file=sys.stderr)
        if count == 0:
            return "Unable to find node '" + target + "'"
        name, namespace = graph.split_node_name(target)
        hidden = args.include_hidden
        print(target)
        print('  Subscribers:')
        _print_names_and_types(_visible(
            node.get_subscriber_names_and_types_by_node(name, namespace), hidden))
        print('  Publishers:')
        _print_names_and_types(_visible(
            node.get_publisher_names_and_types_by_node(name, namespace), hidden))
        print('  Service Servers:')
        _print_names_and_types(_visible(
            node.get_service_names_and_types_by_node(name, namespace), hidden))
        print('  Service Clients:')
        _print_names_and_types(_visible(
            node.get_client_names_and_types_by_node(name, namespace), hidden))
        print('  Action Servers:')
        _print_names_and_types(_visible(_actions(node, name, namespace, 'server'), hidden))
        print('  Action Clients:')
        _print_names_and_types(_visible(_actions(node, name, namespace, 'client'), hidden))
    return 0
