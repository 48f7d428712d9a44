"""``ros2 node list|info`` (output as ros2node of ROS 2 Jazzy)."""

from __future__ import annotations

import sys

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
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('info', help='Output information about a node')
    p.add_argument('node_name', help='Fully qualified node name to request information')
    p.add_argument('--include-hidden', action='store_true',
                   help='Display hidden topics, services, and actions as well')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=info_main)


def list_main(args):
    with graph.NodeStrategy(args) as strategy:
        strategy.discover()
        names = sorted(n.full_name for n in graph.get_node_names(strategy, args.all))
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
    return [(n, t) for n, t in names_and_types if include_hidden or not graph.is_hidden(n)]


def info_main(args):
    with graph.NodeStrategy(args) as strategy:
        target = args.node_name
        graph.wait_for_node(strategy, target, True)
        full_names = [n.full_name for n in graph.get_node_names(strategy, args.include_hidden)]
        count = full_names.count(target)
        if count > 1:
            print(INFO_NONUNIQUE_WARNING.format(num_nodes=count, node_name=target),
                  file=sys.stderr)
        if count == 0:
            return "Unable to find node '" + target + "'"
        name, namespace = graph.split_node_name(target)
        hidden = args.include_hidden
        print(target)
        for title, kind in (('Subscribers', 'subscriber'), ('Publishers', 'publisher'),
                            ('Service Servers', 'service'), ('Service Clients', 'client'),
                            ('Action Servers', 'action_server'),
                            ('Action Clients', 'action_client')):
            print(f'  {title}:')
            _print_names_and_types(_visible(strategy.query(
                f'get_{kind}_names_and_types_by_node', name, namespace), hidden))
    return 0
