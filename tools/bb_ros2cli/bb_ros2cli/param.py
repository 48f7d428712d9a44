"""``ros2 param list|get|set|describe`` through the rcl_interfaces parameter services."""

from __future__ import annotations

import re
import sys

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.parameter import get_parameter_value

from bb_ros2cli import graph

SERVICE_TIMEOUT = 5.0

TYPE_STRINGS = {
    ParameterType.PARAMETER_BOOL: 'boolean',
    ParameterType.PARAMETER_INTEGER: 'integer',
    ParameterType.PARAMETER_DOUBLE: 'double',
    ParameterType.PARAMETER_STRING: 'string',
    ParameterType.PARAMETER_BYTE_ARRAY: 'byte array',
    ParameterType.PARAMETER_BOOL_ARRAY: 'boolean array',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'integer array',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'double array',
    ParameterType.PARAMETER_STRING_ARRAY: 'string array',
    ParameterType.PARAMETER_NOT_SET: 'not set',
}


def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('list', help='Output a list of available parameters')
    p.add_argument('node_name', nargs='?', help='Name of the ROS node')
    p.add_argument('--filter', nargs=1,
                   help='Only parameters matching the regex expression will be showed. '
                        'Supports `re` regex syntax.')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('--param-prefixes', nargs='+', default=[],
                   help='Only list parameters with the provided prefixes')
    p.add_argument('--param-type', action='store_true',
                   help='Print parameter types with parameter names')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('get', help='Get parameter')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('name', help='Name of the parameter')
    p.add_argument('--hide-type', action='store_true', help='Hide the type information')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=get_main)

    p = subparsers.add_parser('set', help='Set parameter')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('parameter_name', help='Name of the parameter')
    p.add_argument('value', help='Value of the parameter')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=set_main)

    add_file_arguments(subparsers)

    p = subparsers.add_parser(
        'describe', help='Show descriptive information about declared parameters')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('parameter_names', nargs='+', help='Names of the parameters')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=describe_main)


def add_file_arguments(subparsers) -> None:
    """``param dump`` and ``param load`` (ros2param's options)."""
    p = subparsers.add_parser(
        'dump', help='Show all of the parameters of a node in a YAML file format')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('--timeout', metavar='N', type=int, default=1,
                   help='Wait for N seconds until node becomes available (default %(default)s '
                        'sec)')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=dump_main)

    p = subparsers.add_parser('load', help='Load parameter file for a node')
    p.add_argument('node_name', help='Name of the ROS node')
    p.add_argument('--include-hidden-nodes', action='store_true',
                   help='Consider hidden nodes as well')
    p.add_argument('parameter_file', help='Parameter file')
    p.add_argument('--no-use-wildcard', action='store_true',
                   help="Do not load parameters in the '/**' namespace into the node")
    p.add_argument('--timeout', metavar='N', type=int, default=1,
                   help='Wait for N seconds until node becomes available (default %(default)s '
                        'sec)')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=load_main)


def _call(strategy, srv_type, node_name: str, suffix: str, request):
    """A parameter service of ``node_name`` (through the daemon if one runs)."""
    try:
        return strategy.call_service(srv_type, f'{node_name}/{suffix}', request,
                                     SERVICE_TIMEOUT)
    except RuntimeError as e:
        if str(e).startswith('Exception while calling service'):
            raise RuntimeError(f"Exception while calling service of node '{node_name}': "
                               f"{str(e).split(': ', 1)[-1]}") from None
        raise


def _require_node(strategy, node_name: str, include_hidden: bool) -> bool:
    return graph.wait_for_node(strategy, node_name, include_hidden)


def list_main(args):
    # With a node named, waiting for that node replaces the fixed discovery time.
    with graph.NodeStrategy(args) as strategy:
        target = graph.absolute_node_name(args.node_name)
        if target:
            if not _require_node(strategy, target, args.include_hidden_nodes):
                return 'Node not found'
            names = [n for n in graph.get_node_names(strategy, args.include_hidden_nodes)
                     if n.full_name == target][:1]
        else:
            strategy.discover()
            names = graph.get_node_names(strategy, args.include_hidden_nodes)
        regex = re.compile(args.filter[0]) if args.filter else None
        for entry in sorted(set(names), key=lambda n: n.full_name):
            request = ListParameters.Request()
            request.prefixes = args.param_prefixes
            try:
                response = _call(strategy, ListParameters, entry.full_name, 'list_parameters',
                                 request)
            except RuntimeError as e:
                print(f"Exception while calling service of node '{entry.full_name}': {e}",
                      file=sys.stderr)
                continue
            param_names = sorted(response.result.names)
            if regex is not None:
                param_names = [n for n in param_names if regex.match(n)]
            if not args.node_name and param_names:
                print(f'{entry.full_name}:')
            types = {}
            if args.param_type:
                req = DescribeParameters.Request()
                req.names = param_names
                resp = _call(strategy, DescribeParameters, entry.full_name, 'describe_parameters',
                             req)
                types = {d.name: TYPE_STRINGS[d.type] for d in resp.descriptors}
            for name in param_names:
                if args.param_type:
                    print(f'  {name} (type: {types[name]})')
                else:
                    print(f'  {name}')
    return 0


_GET_LABELS = {
    ParameterType.PARAMETER_BOOL: ('Boolean value is:', 'bool_value'),
    ParameterType.PARAMETER_INTEGER: ('Integer value is:', 'integer_value'),
    ParameterType.PARAMETER_DOUBLE: ('Double value is:', 'double_value'),
    ParameterType.PARAMETER_STRING: ('String value is:', 'string_value'),
    ParameterType.PARAMETER_BYTE_ARRAY: ('Byte values are:', 'byte_array_value'),
    ParameterType.PARAMETER_BOOL_ARRAY: ('Boolean values are:', 'bool_array_value'),
    ParameterType.PARAMETER_INTEGER_ARRAY: ('Integer values are:', 'integer_array_value'),
    ParameterType.PARAMETER_DOUBLE_ARRAY: ('Double values are:', 'double_array_value'),
    ParameterType.PARAMETER_STRING_ARRAY: ('String values are:', 'string_array_value'),
}


def get_main(args):
    with graph.NodeStrategy(args) as strategy:
        target = graph.absolute_node_name(args.node_name)
        if not _require_node(strategy, target, args.include_hidden_nodes):
            return 'Node not found'
        request = GetParameters.Request()
        request.names = [args.name]
        response = _call(strategy, GetParameters, target, 'get_parameters', request)
        if not response.values:
            return 'Parameter not set'
        pvalue = response.values[0]
        if pvalue.type == ParameterType.PARAMETER_NOT_SET:
            label, value = 'Parameter not set.', None
        elif pvalue.type in _GET_LABELS:
            label, attr = _GET_LABELS[pvalue.type]
            value = getattr(pvalue, attr)
        else:
            return f"Unknown parameter type '{pvalue.type}'"
        if args.hide_type:
            print(value)
        elif value is not None:
            print(label, value)
        else:
            print(label)
    return 0


def set_main(args):
    with graph.NodeStrategy(args) as strategy:
        target = graph.absolute_node_name(args.node_name)
        if not _require_node(strategy, target, args.include_hidden_nodes):
            return 'Node not found'
        parameter = Parameter()
        parameter.name = args.parameter_name
        parameter.value = get_parameter_value(string_value=args.value)
        request = SetParameters.Request()
        request.parameters = [parameter]
        response = _call(strategy, SetParameters, target, 'set_parameters', request)
        result = response.results[0]
        if result.successful:
            msg = 'Set parameter successful'
            if result.reason:
                msg += ': ' + result.reason
            print(msg)
        else:
            msg = 'Setting parameter failed'
            if result.reason:
                msg += ': ' + result.reason
            print(msg, file=sys.stderr)
    return 0


def describe_main(args):
    with graph.NodeStrategy(args) as strategy:
        target = graph.absolute_node_name(args.node_name)
        if not _require_node(strategy, target, args.include_hidden_nodes):
            return 'Node not found'
        request = DescribeParameters.Request()
        request.names = args.parameter_names
        response = _call(strategy, DescribeParameters, target, 'describe_parameters',
                         request)
        for d in response.descriptors:
            print('Parameter name:', d.name)
            print('  Type:', TYPE_STRINGS[d.type])
            if d.description:
                print('  Description:', d.description)
            print('  Constraints:')
            if d.read_only:
                print('    Read only: true')
            ranges = list(d.floating_point_range) + list(d.integer_range)
            if ranges:
                r = ranges[0]
                print('    Min value:', r.from_value)
                print('    Max value:', r.to_value)
                if r.step:
                    print('    Step:', r.step)
            if d.additional_constraints:
                print('    Additional constraints:', d.additional_constraints)
    return 0


def _insert(dictionary: dict, key: str, value) -> None:
    """``a.b.c: v`` as nested ``{a: {b: {c: v}}}`` (ros2param dump's layout)."""
    head, sep, rest = key.partition('.')
    if sep:
        _insert(dictionary.setdefault(head, {}), rest, value)
    else:
        dictionary[key] = value


def dump_main(args):
    import yaml
    from rclpy.parameter import parameter_value_to_python
    with graph.NodeStrategy(args) as strategy:
        target = graph.absolute_node_name(args.node_name)
        if not _require_node(strategy, target, args.include_hidden_nodes):
            return 'Node not found'
        try:
            names = sorted(_call(strategy, ListParameters, target, 'list_parameters',
                                 ListParameters.Request()).result.names)
        except RuntimeError:
            print('Wait for service timed out waiting for parameter services for node '
                  f'{target}', file=sys.stderr)
            return 0
        response = _call(strategy, GetParameters, target, 'get_parameters',
                         GetParameters.Request(names=names))
        params: dict = {}
        for name, value in zip(names, response.values):
            _insert(params, name, parameter_value_to_python(value))
        print(yaml.dump({target: {'ros__parameters': params}}, default_flow_style=False))
    return 0


def load_main(args):
    import yaml
    from rclpy.parameter import parameter_dict_from_yaml_file
    from rclpy.parameter_client import AsyncParameterClient
    target = graph.absolute_node_name(args.node_name)
    use_wildcard = not args.no_use_wildcard
    with graph.NodeStrategy(args) as strategy:
        if not _require_node(strategy, target, args.include_hidden_nodes):
            return 'Node not found'
        # Read the whole file before anything is set: a bad file changes nothing. As ros2cli,
        # every node's section (and '/**' unless --no-use-wildcard) is loaded.
        try:
            parameters = list(parameter_dict_from_yaml_file(
                args.parameter_file, use_wildcard).values())
        except (OSError, RuntimeError, yaml.YAMLError, AttributeError, TypeError) as e:
            return str(e)
        node = strategy.direct.node
        client = AsyncParameterClient(node, target)
        if not client.wait_for_services(timeout_sec=SERVICE_TIMEOUT):
            return ('Wait for service timed out waiting for parameter services for node '
                    f'{target}')
        future = client.set_parameters(parameters)
        rclpy.spin_until_future_complete(node, future)
        response = future.result()
        if response is None:
            return f"Exception while calling service of node '{target}': {future.exception()}"
        for parameter, result in zip(parameters, response.results):
            if result.successful:
                msg = f'Set parameter {parameter.name} successful'
                out = sys.stdout
            else:
                msg = f'Set parameter {parameter.name} failed'
                out = sys.stderr
            if result.reason:
                msg += ': ' + result.reason
            print(msg, file=out)
    return 0
