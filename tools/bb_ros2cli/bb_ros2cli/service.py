"""``ros2 service list|type|find|call`` (output as ros2service of ROS 2 Jazzy)."""

from __future__ import annotations

import importlib
import sys
import time


from bb_ros2cli import graph


def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('list', help='Output a list of available services')
    p.add_argument('-t', '--show-types', action='store_true',
                   help='Additionally show the service type')
    p.add_argument('-c', '--count-services', action='store_true',
                   help='Only display the number of services discovered')
    _add_common(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('type', help="Output a service's type")
    p.add_argument('service_name',
                   help="Name of the ROS service to get type (e.g. '/talker/list_parameters')")
    _add_common(p)
    p.set_defaults(verb_main=type_main)

    p = subparsers.add_parser('find', help='Output a list of available services of a given type')
    p.add_argument('service_type',
                   help='Name of the ROS service type to filter for '
                        "(e.g. 'rcl_interfaces/srv/ListParameters')")
    p.add_argument('-c', '--count-services', action='store_true',
                   help='Only display the number of services discovered')
    _add_common(p)
    p.set_defaults(verb_main=find_main)

    p = subparsers.add_parser('call', help='Call a service')
    p.add_argument('service_name', help="Name of the ROS service to call to (e.g. '/add_two_ints')")
    p.add_argument('service_type', help="Type of the ROS service (e.g. 'std_srvs/srv/Empty')")
    group = p.add_mutually_exclusive_group()
    group.add_argument('values', nargs='?', default='{}',
                       help="Values to fill the service request with in YAML format (e.g. "
                            "'{a: 1, b: 2}'), otherwise the service request will be published "
                            'with default values')
    group.add_argument('--stdin', action='store_true', help='Read values from standard input')
    p.add_argument('-r', '--rate', metavar='N', type=float,
                   help='Repeat the call at a specific rate in Hz')
    p.set_defaults(verb_main=call_main)


def _add_common(parser) -> None:
    parser.add_argument('--include-hidden-services', action='store_true',
                        help='Consider hidden services as well')
    graph.add_strategy_arguments(parser)


def get_service_names_and_types(strategy, include_hidden_services: bool = False):
    names_and_types = strategy.query('get_service_names_and_types')
    if not include_hidden_services:
        names_and_types = [(n, t) for n, t in names_and_types if not graph.is_hidden(n)]
    return names_and_types


def list_main(args):
    with graph.NodeStrategy(args) as strategy:
        strategy.discover()
        services = get_service_names_and_types(strategy, args.include_hidden_services)
    if args.count_services:
        print(len(services))
        return 0
    for name, types in services:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _types_of(services, service_name):
    for name, types in services:
        if name == service_name:
            return types
    return None


def type_main(args):
    # As ros2cli: the type(s) on stdout, or nothing and exit status 1 for an unknown service.
    with graph.NodeStrategy(args) as strategy:
        strategy.wait_until(lambda: _types_of(get_service_names_and_types(
            strategy, args.include_hidden_services), args.service_name) is not None)
        types = _types_of(get_service_names_and_types(strategy, args.include_hidden_services),
                          args.service_name)
    if types is None:
        return 1
    for service_type in types:
        print(service_type)
    return 0


def find_main(args):
    with graph.NodeStrategy(args) as strategy:
        strategy.discover()
        services = get_service_names_and_types(strategy, args.include_hidden_services)
    found = [name for name, types in services if args.service_type in types]
    if args.count_services:
        print(len(found))
    else:
        for name in found:
            print(name)
    return 0


def get_service_class(service_type: str):
    """The service class of ``pkg/srv/Name`` or ``pkg/Name`` (ros2cli's errors otherwise)."""
    try:
        parts = service_type.split('/')
        if len(parts) == 2:
            parts = [parts[0], 'srv', parts[1]]
        module = importlib.import_module('.'.join(parts[:-1]))
        srv_class = getattr(module, parts[-1])
    except (AttributeError, ModuleNotFoundError, ValueError):
        raise RuntimeError('The passed service type is invalid')
    if not (hasattr(srv_class, 'Request') and hasattr(srv_class, 'Response')):
        raise RuntimeError('The passed type is not a service')
    return srv_class


def call_main(args):
    import rclpy
    import yaml

    from bb_ros2cli.msgconv import set_message_fields
    if args.rate is not None and args.rate <= 0:
        raise RuntimeError('rate must be greater than zero')
    period = 1.0 / args.rate if args.rate else None
    srv_class = get_service_class(args.service_type)
    values = yaml.safe_load(sys.stdin.read() if args.stdin else args.values)
    package_name, srv_name = args.service_type.split('/')[0], args.service_type.split('/')[-1]
    with graph.DirectNode(args, node_name=f'{graph.NODE_NAME_PREFIX}_requester_{package_name}_'
                                          f'{srv_name}', discover=False) as direct:
        node = direct.node
        client = node.create_client(srv_class, args.service_name)
        request = srv_class.Request()
        try:
            set_message_fields(request, values or {})
        except Exception as e:  # noqa: BLE001 - reported as ros2cli does
            return 'Failed to populate field: {0}'.format(e)
        if not client.service_is_ready():
            print('waiting for service to become available...', flush=True)
            while rclpy.ok() and not client.wait_for_service(timeout_sec=0.1):
                pass
        while rclpy.ok():
            print('requester: making request: %r\n' % request, flush=True)
            last_call = time.time()
            future = client.call_async(request)
            rclpy.spin_until_future_complete(node, future)
            if future.result() is None:
                raise RuntimeError('Exception while calling service: %r' % future.exception())
            print('response:\n%r\n' % future.result(), flush=True)
            if period is None:
                break
            time.sleep(max(0.0, last_call + period - time.time()))
    return 0
