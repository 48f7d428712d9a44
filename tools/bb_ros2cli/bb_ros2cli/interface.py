"""``ros2 interface list|show|package|packages`` (output as ros2interface of ROS 2 Jazzy).

The interface index is the ament index's ``rosidl_interfaces`` resource, read as Jazzy's
``rosidl_runtime_py.get_interfaces`` reads it (that package is not on PyPI); ``show`` parses
each line with ``rosidl_adapter.parser`` as ros2interface does, expanding nested types one tab
deeper.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys

from ament_index_python import get_resource, get_resources, has_resource

SERVICE_REQUEST_RESPONSE_SEPARATOR = '---'
ACTION_REQUEST_RESPONSE_SEPARATOR = '---'


# ---------------------------------------------------------------------------------------------
# The interface index (rosidl_runtime_py.get_interfaces of Jazzy)
# ---------------------------------------------------------------------------------------------

def get_interface_packages() -> dict:
    """All packages that generate interfaces."""
    return get_resources('rosidl_interfaces')


def _get_interfaces(package_names=()) -> dict:
    if not package_names:
        package_names = get_resources('rosidl_interfaces')
    interfaces = {}
    for package_name in package_names:
        if not has_resource('packages', package_name):
            raise LookupError(f"Unknown package '{package_name}'")
        try:
            content, _ = get_resource('rosidl_interfaces', package_name)
        except LookupError:
            continue
        interfaces[package_name] = content.splitlines()
    return interfaces


def _select(package_names, keep) -> dict:
    """{package: [names]} of the index entries ``keep(entry)`` maps to a name (None: skip)."""
    selected = {}
    for package_name, entries in _get_interfaces(package_names).items():
        names = list({keep(e) for e in entries if '_' not in e and keep(e) is not None})
        if names:
            selected[package_name] = names
    return selected


def get_interfaces(package_names=()) -> dict:
    return _select(package_names, lambda e: e.rsplit('.', 1)[0])


def get_message_interfaces(package_names=()) -> dict:
    return _select(package_names, lambda e: e[:-4] if e.startswith('msg/')
                   and e[-4:] in ('.idl', '.msg') else None)


def get_service_interfaces(package_names=()) -> dict:
    return _select(package_names, lambda e: e[:-4] if e.startswith('srv/')
                   and e[-4:] in ('.idl', '.srv') else None)


def get_action_interfaces(package_names=()) -> dict:
    return _select(package_names, lambda e: e.rsplit('.', 1)[0] if e.startswith('action/')
                   and (e.endswith('.idl') or e.endswith('.action')) else None)


def get_interface_path(interface_name: str) -> str:
    """Path of an interface's definition file (ValueError if malformed, LookupError if absent)."""
    parts = interface_name.split('/')
    if len(parts) < 2:
        raise ValueError(
            f"Invalid name '{interface_name}'. Expected at least two parts separated by '/'")
    if not all(parts):
        raise ValueError(f"Invalid name '{interface_name}'. Must not contain empty parts")
    if '..' in parts:
        raise ValueError(f"Invalid name '{interface_name}'. Must not contain '..'")
    prefix_path = has_resource('packages', parts[0])
    if not prefix_path:
        raise LookupError(f"Unknown package '{parts[0]}'")
    interface_path = os.path.join(prefix_path, 'share', interface_name)
    if len(parts[-1].rsplit('.', 1)) == 1:
        with_suffix = interface_path + '.' + parts[-2]
        if os.path.exists(with_suffix):
            return with_suffix
        interface_path += '.idl'
    if not os.path.exists(interface_path):
        raise LookupError(f"Could not find the interface '{interface_path}'")
    return interface_path


# ---------------------------------------------------------------------------------------------
# show: one definition, nested types expanded
# ---------------------------------------------------------------------------------------------

class InterfaceTextLine:
    """One line of a .msg/.srv/.action file, parsed as ros2interface parses it."""

    def __init__(self, pkg_name: str, msg_name: str, line_text: str):
        from rosidl_adapter.parser import parse_message_string
        self._raw = line_text
        self._spec = None
        if line_text not in (SERVICE_REQUEST_RESPONSE_SEPARATOR,
                             ACTION_REQUEST_RESPONSE_SEPARATOR):
            self._spec = parse_message_string(pkg_name=pkg_name, msg_name=msg_name,
                                              message_string=line_text)
            if len(self._spec.fields) > 1:
                raise ValueError("'line_text' must be only one line")

    def __str__(self) -> str:
        return self._raw

    @property
    def _field(self):
        return self._spec.fields[0] if self._spec and self._spec.fields else None

    @property
    def _constant(self):
        return self._spec.constants[0] if self._spec and self._spec.constants else None

    def is_comment(self) -> bool:
        return bool(self._spec and self._spec.annotations['comment'])

    @property
    def trailing_comment(self) -> str | None:
        for item in (self._field, self._constant):
            if item is not None and item.annotations['comment']:
                return item.annotations['comment'][0]
        return None

    @property
    def nested_type(self) -> str | None:
        field = self._field
        if field is None or '/' not in str(field.type):
            return None
        name = str(field.type)
        if field.type.is_array:
            name = name[:name.find('[')]
        return name.replace('/', '/msg/')


def _interface_lines(identifier: str):
    parts = identifier.split('/')
    if len(parts) != 3:
        raise ValueError(f"Invalid name '{identifier}'. Expected three parts separated by '/'")
    pkg_name, _, msg_name = parts
    with open(get_interface_path(identifier)) as f:
        for line in f:
            yield InterfaceTextLine(pkg_name, msg_name, line.rstrip())


def _print_line(line: InterfaceTextLine, show_comments: bool, indent: int) -> None:
    text = str(line)
    if not show_comments:
        if not text or line.is_comment():
            return
        if line.trailing_comment is not None:
            text = text[:text.find(line.trailing_comment) - 1].strip()
    print(indent * '\t' + text if text else '')


def show_interface(identifier: str, show_comments: bool = True,
                   show_nested_comments: bool = False, indent: int = 0) -> None:
    for line in _interface_lines(identifier):
        _print_line(line, show_comments, indent)
        if line.nested_type:
            show_interface(line.nested_type, show_nested_comments, show_nested_comments,
                           indent + 1)


# ---------------------------------------------------------------------------------------------
# Verbs
# ---------------------------------------------------------------------------------------------

class _ReadStdinPipe(argparse.Action):
    """``-`` reads the argument from stdin (``ros2 topic type /x | ros2 interface show -``)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values == '-':
            if sys.stdin.isatty():
                parser.error('expected stdin pipe')
            values = sys.stdin.readline().strip()
        if not values:
            parser.error('the passed value is empty')
        setattr(namespace, self.dest, values)


def _add_only_arguments(parser, action='store_true') -> None:
    parser.add_argument('-m', '--only-msgs', action=action,
                        help='Print out only the message types')
    parser.add_argument('-s', '--only-srvs', action=action,
                        help='Print out only the service types')
    parser.add_argument('-a', '--only-actions', action=action,
                        help='Print out only the action types')


def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('list', help='List all interface types available')
    _add_only_arguments(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('package',
                              help='Output a list of available interface types within one '
                                   'package')
    _add_only_arguments(p)
    p.add_argument('package_name', help="Name of the ROS package (e.g. 'example_interfaces')")
    p.set_defaults(verb_main=package_main)

    p = subparsers.add_parser('packages',
                              help='Output a list of packages that provide interfaces')
    p.add_argument('-m', '--only-msgs', action='count',
                   help='Only list packages that generate messages')
    p.add_argument('-s', '--only-srvs', action='count',
                   help='Only list packages that generate services')
    p.add_argument('-a', '--only-actions', action='count',
                   help='Only list packages that generate actions')
    p.set_defaults(verb_main=packages_main)

    p = subparsers.add_parser('show', help='Output the interface definition')
    group = p.add_mutually_exclusive_group()
    group.add_argument('--all-comments', action='store_true',
                       help='Show all comments, including for nested interface definitions')
    group.add_argument('--no-comments', action='store_true',
                       help='Show no comments or whitespace')
    p.add_argument('type', action=_ReadStdinPipe,
                   help="Show an interface definition (e.g. 'example_interfaces/msg/String'). "
                        "Passing '-' reads the argument from stdin (e.g. "
                        "'ros2 topic type /chatter | ros2 interface show -').")
    p.set_defaults(verb_main=show_main)


def _print_section(title: str, interfaces: dict) -> None:
    print(f'{title}:')
    for package_name in sorted(interfaces):
        for name in sorted(interfaces[package_name]):
            print(f'    {package_name}/{name}')


def list_main(args):
    sections = (('Messages', get_message_interfaces, args.only_msgs),
                ('Services', get_service_interfaces, args.only_srvs),
                ('Actions', get_action_interfaces, args.only_actions))
    some = args.only_msgs or args.only_srvs or args.only_actions
    for title, get, only in sections:
        if only or not some:
            _print_section(title, get())
    return 0


def package_main(args):
    interfaces = collections.defaultdict(list)
    try:
        if not (args.only_msgs or args.only_srvs or args.only_actions):
            interfaces = get_interfaces([args.package_name])
        else:
            for only, get in ((args.only_msgs, get_message_interfaces),
                              (args.only_srvs, get_service_interfaces),
                              (args.only_actions, get_action_interfaces)):
                if only:
                    for package_name, names in get([args.package_name]).items():
                        interfaces[package_name] += names
    except LookupError as e:
        return str(e)
    for package_name in sorted(interfaces):
        for name in sorted(interfaces[package_name]):
            print(f'{package_name}/{name}')
    return 0


def packages_main(args):
    if args.only_msgs:
        packages = get_message_interfaces()
    elif args.only_srvs:
        packages = get_service_interfaces()
    elif args.only_actions:
        packages = get_action_interfaces()
    else:
        packages = get_interface_packages()
    for name in sorted(packages):
        print(name)
    return 0


def show_main(args):
    try:
        show_interface(args.type, show_comments=not args.no_comments,
                       show_nested_comments=args.all_comments)
    except (ValueError, LookupError) as e:
        return str(e)
    return 0
