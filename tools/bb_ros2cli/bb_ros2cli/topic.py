"""``ros2 topic list|info|echo|hz|pub`` (output as ros2topic of ROS 2 Jazzy)."""

from __future__ import annotations

import math
import sys
import threading
import time
import types
from argparse import ArgumentTypeError

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy,
                       QoSPresetProfiles, QoSReliabilityPolicy, qos_profile_sensor_data)

from bb_ros2cli import daemon, graph


def _msgconv():
    """bb_ros2cli.msgconv, imported when a verb handles messages (it pulls in numpy, which
    would slow every ``ros2 topic list``)."""
    from bb_ros2cli import msgconv
    return msgconv

DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000
DEFAULT_BW_WINDOW_SIZE = 100


# ---------------------------------------------------------------------------------------------
# Argument types and QoS options (ros2topic.api)
# ---------------------------------------------------------------------------------------------

def unsigned_int(string):
    try:
        value = int(string)
    except ValueError:
        value = -1
    if value < 0:
        raise ArgumentTypeError('value must be non-negative integer')
    return value


def positive_int(string):
    try:
        value = int(string)
    except ValueError:
        value = -1
    if value <= 0:
        raise ArgumentTypeError('value must be a positive integer')
    return value


def positive_float(string):
    try:
        value = float(string)
    except ValueError:
        raise ArgumentTypeError('Expects a floating point number')
    if value <= 0.0:
        raise ArgumentTypeError('Value must be positive')
    return value


def nonnegative_int(string):
    value = int(string)
    if value < 0:
        raise ValueError('Value must be positive or zero')
    return value


def add_qos_arguments(parser, entity: str, default_profile: str, extra: str = '') -> None:
    profile = QoSPresetProfiles.get_from_short_key(default_profile)
    parser.add_argument(
        '--qos-profile', choices=QoSPresetProfiles.short_keys(), default=default_profile,
        help=f'Quality of service preset profile to {entity} with (default: {default_profile})')
    parser.add_argument(
        '--qos-depth', metavar='N', type=int,
        help=f'Queue size setting to {entity} with (overrides depth value of --qos-profile '
             f'option, default: {profile.depth})')
    parser.add_argument(
        '--qos-history', choices=QoSHistoryPolicy.short_keys(),
        help=f'History of samples setting to {entity} with (overrides history value of '
             f'--qos-profile option, default: {profile.history.short_key})')
    parser.add_argument(
        '--qos-reliability', choices=QoSReliabilityPolicy.short_keys(),
        help=f'Quality of service reliability setting to {entity} with (overrides reliability '
             f'value of --qos-profile option, default: {profile.reliability.short_key} {extra})')
    parser.add_argument(
        '--qos-durability', choices=QoSDurabilityPolicy.short_keys(),
        help=f'Quality of service durability setting to {entity} with (overrides durability '
             f'value of --qos-profile option, default: {profile.durability.short_key} {extra})')
    parser.add_argument(
        '--qos-liveliness', choices=QoSLivelinessPolicy.short_keys(),
        help=f'Quality of service liveliness setting to {entity} with (overrides liveliness '
             f'value of --qos-profile option, default {profile.liveliness.short_key})')
    parser.add_argument(
        '--qos-liveliness-lease-duration-seconds', type=float,
        help=f'Quality of service liveliness lease duration setting to {entity} with '
             '(overrides liveliness lease duration value of --qos-profile option, default: '
             f'{profile.liveliness_lease_duration})')


def profile_from_args(args):
    """The preset named by --qos-profile with every --qos-* override applied."""
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    if args.qos_history:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_durability:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_reliability:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_liveliness:
        profile.liveliness = QoSLivelinessPolicy.get_from_short_key(args.qos_liveliness)
    lease = args.qos_liveliness_lease_duration_seconds
    if lease and lease >= 0:
        profile.liveliness_lease_duration = Duration(seconds=lease)
    if args.qos_depth and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1
    return profile


def _qos_overridden(args) -> bool:
    return any(v is not None for v in (
        args.qos_reliability, args.qos_durability, args.qos_depth, args.qos_history,
        args.qos_liveliness, args.qos_liveliness_lease_duration_seconds))


def choose_qos(node, topic_name: str, args, warn=print):
    """ros2cli's QoS auto-matching: follow the publishers unless the user chose a policy.
    ``warn``: what gets ros2cli's fall-back warnings (the daemon sends them to the command)."""
    if _qos_overridden(args):
        return profile_from_args(args)
    profile = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    publishers = node.get_publishers_info_by_topic(topic_name)
    if not publishers:
        return profile
    reliable = sum(1 for p in publishers
                   if p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE)
    transient = sum(1 for p in publishers
                    if p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL)
    if reliable == len(publishers):
        profile.reliability = QoSReliabilityPolicy.RELIABLE
    else:
        if reliable > 0:
            warn('Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. '
                 'Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect to all '
                 'publishers')
        profile.reliability = QoSReliabilityPolicy.BEST_EFFORT
    if transient == len(publishers):
        profile.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    else:
        if transient > 0:
            warn('Some, but not all, publishers are offering '
                 'QoSDurabilityPolicy.TRANSIENT_LOCAL. Falling back to '
                 'QoSDurabilityPolicy.VOLATILE as it will connect to all publishers')
        profile.durability = QoSDurabilityPolicy.VOLATILE
    return profile


def _msg_class_of_topic(graph_view, topic_name: str):
    """Message class of a discovered topic; None while it is unknown."""
    types = graph.topic_types(graph_view, graph.expand_topic(topic_name))
    if not types:
        return None
    if len(types) > 1:
        raise RuntimeError(
            "Cannot echo topic '%s', as it contains more than one type: [%s]"
            % (topic_name, ', '.join(types)))
    try:
        return _msgconv().get_message(types[0])
    except (AttributeError, ModuleNotFoundError, ValueError):
        raise RuntimeError("The message type '%s' is invalid" % types[0])


def _warn_not_published(topic_name: str) -> None:
    print('WARNING: topic [%s] does not appear to be published yet' % topic_name, flush=True)


def find_msg_class(strategy: graph.NodeStrategy, topic_name: str):
    """The topic's message class, or None (after ros2cli's warning) if it is not in the graph.

    As Jazzy's ``get_msg_class(blocking=False)``; a fresh participant is first given
    ``graph.DISCOVERY_WAIT`` to discover the topic.
    """
    strategy.wait_until(lambda: _msg_class_of_topic(strategy, topic_name) is not None)
    msg_class = _msg_class_of_topic(strategy, topic_name)
    if msg_class is None:
        _warn_not_published(topic_name)
    return msg_class


def wait_for_msg_class(direct: graph.DirectNode, topic_name: str):
    """The topic's message class; prints ros2cli's warning and waits while it is unknown.

    As Jazzy's ``get_msg_class(blocking=True)`` (``ros2 topic hz``).
    """
    direct.spin_until(lambda: _msg_class_of_topic(direct, topic_name) is not None,
                      graph.DISCOVERY_WAIT)
    msg_class = _msg_class_of_topic(direct, topic_name)
    if msg_class is not None:
        return msg_class
    _warn_not_published(topic_name)
    while rclpy.ok():
        direct.spin_for(0.1)
        msg_class = _msg_class_of_topic(direct, topic_name)
        if msg_class is not None:
            return msg_class
    return None


# ---------------------------------------------------------------------------------------------
# Verbs
# ---------------------------------------------------------------------------------------------

def add_arguments(subparsers) -> None:
    """The ``ros2 topic`` verbs, in ros2cli's order, with ros2cli's options and help texts."""
    _add_graph_verbs(subparsers)
    _add_echo(subparsers)
    _add_rate_verbs(subparsers)
    _add_pub(subparsers)


def _add_graph_verbs(subparsers) -> None:
    """``list``, ``info``, ``type``, ``find``: what the graph knows."""
    p = subparsers.add_parser('list', help='Output a list of available topics')
    p.add_argument('-t', '--show-types', action='store_true',
                   help='Additionally show the topic type')
    p.add_argument('-c', '--count-topics', action='store_true',
                   help='Only display the number of topics discovered')
    p.add_argument('--include-hidden-topics', action='store_true',
                   help='Consider hidden topics as well')
    p.add_argument('-v', '--verbose', action='store_true',
                   help='List full details about each topic')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=list_main)

    p = subparsers.add_parser('info', help='Print information about a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to get info (e.g. '/chatter')")
    p.add_argument('-v', '--verbose', action='store_true',
                   help='Prints detailed information like the node name, node namespace, '
                        'topic type, topic type hash, GUID, and QoS Profile of the '
                        'publishers and subscribers to this topic')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=info_main)

    p = subparsers.add_parser('type', help="Print a topic's type")
    p.add_argument('topic_name', help="Name of the ROS topic to get type (e.g. '/chatter')")
    p.add_argument('--include-hidden-topics', action='store_true',
                   help='Consider hidden topics as well')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=type_main)

    p = subparsers.add_parser('find', help='Output a list of available topics of a given type')
    p.add_argument('topic_type',
                   help="Name of the ROS topic type to filter for (e.g. 'std_msg/msg/String')")
    p.add_argument('-c', '--count-topics', action='store_true',
                   help='Only display the number of topics discovered')
    p.add_argument('--include-hidden-topics', action='store_true',
                   help='Consider hidden topics as well')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=find_main)


def _add_echo(subparsers) -> None:
    p = subparsers.add_parser('echo', help='Output messages from a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument('message_type', nargs='?',
                   help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    add_qos_arguments(p, 'subscribe', 'sensor_data')
    p.add_argument('--csv', action='store_true',
                   help='Output all recursive fields separated by commas (e.g. for plotting)')
    p.add_argument('--field', type=str, default=None,
                   help="Echo a selected field of a message. Use '.' to select sub-fields. "
                        'For example, to echo the position field of a nav_msgs/msg/Odometry '
                        "message: 'ros2 topic echo /odom --field pose.pose.position'")
    p.add_argument('--full-length', '-f', action='store_true',
                   help='Output all elements for arrays, bytes, and string with a length > '
                        "'--truncate-length', by default they are truncated after "
                        "'--truncate-length' elements with '...'")
    p.add_argument('--truncate-length', '-l', type=unsigned_int, default=DEFAULT_TRUNCATE_LENGTH,
                   help='The length to truncate arrays, bytes, and string to '
                        '(default: %d)' % DEFAULT_TRUNCATE_LENGTH)
    p.add_argument('--no-arr', action='store_true', help="Don't print array fields of messages")
    p.add_argument('--no-str', action='store_true', help="Don't print string fields of messages")
    p.add_argument('--flow-style', action='store_true',
                   help='Print collections in the block style (not available with csv format)')
    p.add_argument('--no-lost-messages', action='store_true',
                   help="Don't report when a message is lost")
    p.add_argument('--raw', action='store_true', help='Echo the raw binary representation')
    p.add_argument('--filter', dest='filter_expr',
                   help='Python expression to filter messages that are printed. Expression can '
                        'use Python builtins as well as m (the message).')
    p.add_argument('--once', action='store_true',
                   help='Print the first message received and then exit.')
    p.add_argument('--timeout', metavar='N', type=positive_float, default=None,
                   help='Set a timeout in seconds for waiting')
    p.add_argument('--include-message-info', '-i', action='store_true',
                   help='Shows the associated message info.')
    p.add_argument('--use-sim-time', action='store_true', help='Enable ROS simulation time')
    graph.add_strategy_arguments(p)
    p.set_defaults(verb_main=echo_main)


def _add_rate_verbs(subparsers) -> None:
    """``hz`` and ``bw``: rates and bandwidth of a topic."""
    p = subparsers.add_parser('hz', help='Print the average receiving rate to screen')
    p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    p.add_argument('--window', '-w', dest='window_size', type=positive_int,
                   default=DEFAULT_WINDOW_SIZE, metavar='WINDOW',
                   help='window size, in # of messages, for calculating rate '
                        '(default: %d)' % DEFAULT_WINDOW_SIZE)
    p.add_argument('--filter', dest='filter_expr', default=None, metavar='EXPR',
                   help='only measure messages matching the specified Python expression')
    p.add_argument('--wall-time', dest='use_wtime', default=False, action='store_true',
                   help='calculates rate using wall time which can be helpful when clock is '
                        'not published during simulation')
    p.add_argument('--use-sim-time', action='store_true', help='Enable ROS simulation time')
    graph.add_spin_time_argument(p)
    p.set_defaults(verb_main=hz_main)

    p = subparsers.add_parser('bw', help='Display bandwidth used by topic')
    p.add_argument('topic', help='Topic name to monitor for bandwidth utilization')
    p.add_argument('--window', '-w', type=positive_int, default=DEFAULT_BW_WINDOW_SIZE,
                   metavar='WINDOW',
                   help='maximum window size, in # of messages, for calculating rate '
                        f'(default: {DEFAULT_BW_WINDOW_SIZE})')
    p.add_argument('--use-sim-time', action='store_true', help='Enable ROS simulation time')
    graph.add_spin_time_argument(p)
    p.set_defaults(verb_main=bw_main)


def _add_pub(subparsers) -> None:
    p = subparsers.add_parser('pub', help='Publish a message to a topic')
    p.add_argument('topic_name', help="Name of the ROS topic to publish to (e.g. '/chatter')")
    p.add_argument('message_type', help="Type of the ROS message (e.g. 'std_msgs/String')")
    p.add_argument('values', nargs='?', default='{}',
                   help="Values to fill the message with in YAML format (e.g. 'data: Hello "
                        "World'), otherwise the message will be published with default values")
    p.add_argument('-r', '--rate', metavar='N', type=positive_float, default=1.0,
                   help='Publishing rate in Hz (default: 1)')
    p.add_argument('-p', '--print', metavar='N', type=int, default=1,
                   help='Only print every N-th published message (default: 1)')
    group = p.add_mutually_exclusive_group()
    group.add_argument('-1', '--once', action='store_true', help='Publish one message and exit')
    group.add_argument('-t', '--times', type=nonnegative_int, default=0,
                       help='Publish this number of times and then exit')
    p.add_argument('-w', '--wait-matching-subscriptions', type=nonnegative_int, default=None,
                   help='Wait until finding the specified number of matching subscriptions. '
                        'Defaults to 1 when using "-1"/"--once"/"--times", otherwise defaults '
                        'to 0.')
    p.add_argument('--keep-alive', metavar='N', type=positive_float, default=0.1,
                   help='Keep publishing node alive for N seconds after the last msg '
                        '(default: 0.1)')
    p.add_argument('-n', '--node-name', help='Name of the created publishing node')
    add_qos_arguments(p, 'publish', 'default')
    p.add_argument('--use-sim-time', action='store_true', help='Enable ROS simulation time')
    graph.add_spin_time_argument(p)
    p.set_defaults(verb_main=pub_main)


def list_main(args):
    with graph.NodeStrategy(args) as strategy:
        strategy.discover()
        topics = graph.get_topic_names_and_types(strategy, args.include_hidden_topics)
        if args.count_topics:
            print(len(topics))
            return 0
        if args.verbose:
            rows = [(n, t, strategy.query('count_publishers', n),
                     strategy.query('count_subscribers', n)) for n, t in topics]
            print('Published topics:')
            for n, t, pubs, _ in rows:
                if pubs:
                    print(f" * {n} [{', '.join(t)}] {pubs} "
                          + ('publishers' if pubs > 1 else 'publisher'))
            print('')
            print('Subscribed topics:')
            for n, t, _, subs in rows:
                if subs:
                    print(f" * {n} [{', '.join(t)}] {subs} "
                          + ('subscribers' if subs > 1 else 'subscriber'))
            print('')
            return 0
        for name, types in topics:
            if args.show_types:
                print(f"{name} [{', '.join(types)}]")
            else:
                print(name)
    return 0


def _types_of(names_and_types, topic_name):
    for name, types in names_and_types:
        if name == topic_name:
            return types
    return None


def type_main(args):
    # As ros2cli: the type(s) on stdout, or nothing and exit status 1 for an unknown topic.
    with graph.NodeStrategy(args) as strategy:
        def known():
            return _types_of(graph.get_topic_names_and_types(
                strategy, args.include_hidden_topics), args.topic_name)
        strategy.wait_until(lambda: known() is not None)
        types = known()
    if types is None:
        return 1
    for topic_type in types:
        print(topic_type)
    return 0


def find_main(args):
    with graph.NodeStrategy(args) as strategy:
        strategy.discover()
        topics = graph.get_topic_names_and_types(strategy, args.include_hidden_topics)
    found = [name for name, types in topics if args.topic_type in types]
    if args.count_topics:
        print(len(found))
    else:
        for name in found:
            print(name)
    return 0


def info_main(args):
    topic_name = graph.expand_topic(args.topic_name)
    with graph.NodeStrategy(args) as strategy:
        strategy.wait_until(lambda: graph.topic_types(strategy, topic_name) is not None)
        types = graph.topic_types(strategy, topic_name)
        if types is None:
            return "Unknown topic '%s'" % topic_name
        if not args.verbose:
            print('Type: %s' % (types[0] if len(types) == 1 else types))
            print('Publisher count: %d' % strategy.query('count_publishers', topic_name))
            print('Subscription count: %d' % strategy.query('count_subscribers', topic_name))
            return 0
        # Endpoint details (QoS, GIDs) come from a node of our own, as in ros2cli.
        direct = strategy.direct
        node = direct.node
        direct.spin_until(lambda: graph.topic_types(direct, topic_name) is not None,
                          graph.DISCOVERY_WAIT)

        # Endpoints can be discovered before their node's name: wait for the names.
        def names_known():
            infos = (node.get_publishers_info_by_topic(topic_name)
                     + node.get_subscriptions_info_by_topic(topic_name))
            return all(not i.node_name.startswith('_NODE_NAME_UNKNOWN') for i in infos)
        direct.spin_until(names_known, graph.DISCOVERY_WAIT)
        end = '\n\n'
        print('Type: %s' % (types[0] if len(types) == 1 else types), end=end)
        print('Publisher count: %d' % node.count_publishers(topic_name), end=end)
        for info in node.get_publishers_info_by_topic(topic_name):
            print(info, end=end)
        print('Subscription count: %d' % node.count_subscribers(topic_name), end=end)
        for info in node.get_subscriptions_info_by_topic(topic_name):
            print(info, end=end)
    return 0


class _Echo:
    def __init__(self, args):
        self.args = args
        self.field = None
        if args.field is not None:
            self.field = [f for f in args.field.split('.') if f]
            if not self.field:
                raise RuntimeError(f"Invalid field value '{args.field}'")
        self.truncate = None if args.full_length else args.truncate_length
        self.filter_fn = None
        if args.filter_expr:
            expr = args.filter_expr
            self.filter_fn = lambda m: eval(expr)  # noqa: S307 - ros2cli's --filter semantics
        self.done = False
        self.error: Exception | None = None

    def raise_error(self) -> None:
        """Re-raise what a callback met (after the spin, as ros2cli does)."""
        if self.error is not None:
            if isinstance(self.error, (RuntimeError, BrokenPipeError)):
                raise self.error
            raise RuntimeError(str(self.error))

    def callback(self, msg, info=None):
        try:
            self._print(msg, info)
        except Exception as e:  # noqa: BLE001 - reported after the spin, as ros2cli does
            self.error = e
            self.done = True

    def _print(self, msg, info):
        sub = msg
        if self.field is not None:
            for f in self.field:
                try:
                    sub = getattr(sub, f)
                except AttributeError as ex:
                    raise RuntimeError(f"Invalid field '{'.'.join(self.field)}': {ex}")
        if self.filter_fn is not None and not self.filter_fn(sub):
            return
        if self.args.once:
            self.done = True
        out = sys.stdout
        if not hasattr(sub, '__slots__'):
            if self.args.include_message_info:
                print('---Got new message, message info:---', file=out)
                print(info, file=out)
                print('---Message data:---', file=out)
            if hasattr(sub, '__len__') and not isinstance(sub, (str, bytes)):
                # A sequence field: YAML list items (ros2cli prints the Python repr here).
                msgconv = _msgconv()
                text = yaml.dump(msgconv._plain(sub, truncate_length=self.truncate),
                                 Dumper=msgconv._EchoDumper,
                                 width=sys.maxsize, default_flow_style=self.args.flow_style)
                print(text, end='---\n', file=out, flush=True)
            else:
                print(sub, end='\n---\n', file=out, flush=True)
            return
        if self.args.csv:
            text = _msgconv().message_to_csv(sub, truncate_length=self.truncate,
                                             no_arr=self.args.no_arr,
                                             no_str=self.args.no_str)
            if self.args.include_message_info and info is not None:
                text = f"{','.join(str(x) for x in info.values())},{text}"
            print(text, file=out, flush=True)
            return
        if self.args.include_message_info and info is not None:
            print(yaml.dump(info), end='---\n', file=out)
        print(_msgconv().message_to_yaml(sub, truncate_length=self.truncate,
                                         no_arr=self.args.no_arr, no_str=self.args.no_str,
                                         flow_style=self.args.flow_style),
              end='---\n', file=out, flush=True)


def _message_lost(status):
    print('A message was lost!!!\n\ttotal count change:'
          f'{status.total_count_change}\n\ttotal count: {status.total_count}',
          end='---\n', flush=True)


def _qos_choices(args) -> dict:
    """What :func:`choose_qos` reads of the arguments, for the daemon to choose with."""
    return {k: getattr(args, k) for k in (
        'qos_profile', 'qos_reliability', 'qos_durability', 'qos_depth', 'qos_history',
        'qos_liveliness', 'qos_liveliness_lease_duration_seconds')}


def _echo_through_daemon(strategy, echo, topic: str, msg_class, args):
    """Echo through the daemon's node (``subscribe``, bb_ros2cli.daemon): this command then
    creates no DDS participant, which every node of a live graph would have to discover.
    Returns the exit status, or None when the daemon went away (echo by ourselves then)."""
    import base64
    from rclpy.serialization import deserialize_message
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    try:
        for item in strategy.daemon.stream('subscribe', topic,
                                           daemon.interface_type_name(msg_class, 'msg'),
                                           _qos_choices(args)):
            if item is not None and 'msg' in item:
                raw = base64.b64decode(item['msg'])
                echo.callback(raw if args.raw else deserialize_message(raw, msg_class))
            elif item is not None and 'warning' in item:     # choose_qos's, in the daemon
                print(item['warning'], flush=True)
            elif item is not None and 'lost' in item and not args.no_lost_messages:
                change, count = item['lost']
                _message_lost(types.SimpleNamespace(total_count_change=change,
                                                    total_count=count))
            if echo.done or (deadline is not None and time.monotonic() >= deadline):
                break
    except ConnectionError:
        strategy.daemon.close()
        strategy.daemon = None
        return None
    except daemon.DaemonError as e:
        raise RuntimeError(str(e))
    finally:
        if strategy.daemon is not None:
            strategy.daemon.close()       # ends the daemon's subscription
            strategy.daemon = None
    echo.raise_error()
    return 0


def echo_main(args):
    echo = _Echo(args)
    topic = graph.expand_topic(args.topic_name)
    with graph.NodeStrategy(args) as strategy:
        if args.message_type is None:
            msg_class = find_msg_class(strategy, args.topic_name)
            if msg_class is None:
                raise RuntimeError('Could not determine the type for the passed topic')
        else:
            try:
                msg_class = _msgconv().get_message(args.message_type)
            except (AttributeError, ModuleNotFoundError, ValueError):
                raise RuntimeError('The passed message type is invalid')
        if strategy.uses_daemon and not args.include_message_info:
            answer = _echo_through_daemon(strategy, echo, topic, msg_class, args)
            if answer is not None:
                return answer
        direct = strategy.direct
        node = direct.node
        if args.message_type is not None or strategy.uses_daemon:
            # Give discovery a moment so that the QoS can follow existing publishers.
            direct.spin_until(lambda: node.count_publishers(topic) > 0, 1.0)
        qos = choose_qos(node, topic, args)
        if args.timeout is not None:
            def timed_out():
                echo.done = True
            node.create_timer(args.timeout, timed_out)
        kwargs = {'raw': args.raw}
        if not args.no_lost_messages:
            from rclpy.event_handler import SubscriptionEventCallbacks
            kwargs['event_callbacks'] = SubscriptionEventCallbacks(message_lost=_message_lost)
        try:
            node.create_subscription(msg_class, args.topic_name, echo.callback, qos, **kwargs)
        except Exception as e:  # UnsupportedEventTypeError: try without the lost-message event
            if 'event_callbacks' not in kwargs or 'Unsupported' not in type(e).__name__:
                raise
            kwargs.pop('event_callbacks')
            node.create_subscription(msg_class, args.topic_name, echo.callback, qos, **kwargs)
        while rclpy.ok() and not echo.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        echo.raise_error()
    return 0


class _RateMeter:
    """ros2topic hz's statistics: intervals between receptions over a sliding window."""

    def __init__(self, node, window_size, filter_fn=None, use_wtime=False):
        self.lock = threading.Lock()
        self.window_size = window_size
        self.filter_fn = filter_fn
        self.use_wtime = use_wtime
        self.clock = node.get_clock()
        self.msg_t0 = -1
        self.msg_tn = 0
        self.last_printed_tn = 0
        self.times: list[int] = []

    def callback(self, msg):
        if self.filter_fn is not None and not self.filter_fn(msg):
            return
        with self.lock:
            now = (Clock(clock_type=ClockType.SYSTEM_TIME).now() if self.use_wtime
                   else self.clock.now())
            if now.nanoseconds == 0:  # time reset (sim time not started)
                if self.times:
                    print('time has reset, resetting counters')
                    self.times = []
                return
            t = now.nanoseconds
            if self.msg_t0 < 0 or self.msg_t0 > t:
                self.msg_t0 = t
                self.msg_tn = t
                self.times = []
            else:
                self.times.append(t - self.msg_tn)
                self.msg_tn = t
            if len(self.times) > self.window_size:
                self.times.pop(0)

    def get_hz(self):
        if not self.times:
            return None
        if self.last_printed_tn == 0:
            self.last_printed_tn = self.msg_tn
            return None
        if self.msg_tn < self.last_printed_tn + 1e9:
            return None
        with self.lock:
            n = len(self.times)
            mean = sum(self.times) / n
            rate = 1.0 / mean if mean > 0.0 else 0
            std_dev = math.sqrt(sum((x - mean) ** 2 for x in self.times) / n)
            self.last_printed_tn = self.msg_tn
            return rate, min(self.times), max(self.times), std_dev, n

    def print_hz(self):
        stats = self.get_hz()
        if stats is None:
            return
        rate, min_delta, max_delta, std_dev, window = stats
        print('average rate: %.3f\n\tmin: %.3fs max: %.3fs std dev: %.5fs window: %s'
              % (rate * 1e9, min_delta * 1e-9, max_delta * 1e-9, std_dev * 1e-9, window),
              flush=True)


def hz_main(args):
    filter_fn = None
    if args.filter_expr:
        expr = args.filter_expr
        filter_fn = lambda m: eval(expr)  # noqa: E731,S307 - ros2cli's --filter semantics
    with graph.DirectNode(args, discover=False) as direct:
        node = direct.node
        msg_class = wait_for_msg_class(direct, args.topic_name)
        if msg_class is None:
            return 0
        meter = _RateMeter(node, args.window_size, filter_fn=filter_fn, use_wtime=args.use_wtime)
        node.create_subscription(msg_class, args.topic_name, meter.callback,
                                 qos_profile_sensor_data, raw=filter_fn is None)
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
            meter.print_hz()
    return 0


class BandwidthMeter:
    """ros2topic bw's statistics: serialized sizes and reception times over a sliding window.

    ``add(size_bytes, now_ns)`` per message; ``report(now_ns)`` is ros2cli's two lines, or None
    with fewer than two messages (or after a time reset, as ros2cli, with a warning).
    """

    def __init__(self, window_size: int = DEFAULT_BW_WINDOW_SIZE):
        self.window_size = window_size
        self.lock = threading.Lock()
        self.sizes: list[int] = []
        self.times: list[int] = []

    def add(self, size_bytes: int, now_ns: int) -> None:
        with self.lock:
            self.times.append(now_ns)
            self.sizes.append(size_bytes)
            if len(self.times) > self.window_size:
                self.times.pop(0)
                self.sizes.pop(0)

    def report(self, now_ns: int) -> str | None:
        with self.lock:
            n = len(self.times)
            if n < 2:
                return None
            if now_ns <= self.times[0]:
                print('WARNING: time is reset!', file=sys.stderr)
                self.times, self.sizes = [], []
                return None
            total = sum(self.sizes)
            bytes_per_s = total / ((now_ns - self.times[0]) * 1e-9)
            values = (bytes_per_s, total / n, min(self.sizes), max(self.sizes))
        if bytes_per_s < 1000:
            bw, mean, low, high = (f'{v:.0f} B' for v in values)
        elif bytes_per_s < 1000000:
            bw, mean, low, high = (f'{v / 1000:.2f} KB' for v in values)
        else:
            bw, mean, low, high = (f'{v / 1000 / 1000:.2f} MB' for v in values)
        return f'{bw}/s from {n} messages\n\tMessage size mean: {mean} min: {low} max: {high}'


def bw_main(args):
    with graph.DirectNode(args) as direct:
        node = direct.node
        msg_class = wait_for_msg_class(direct, args.topic)
        if msg_class is None:
            return 0
        meter = BandwidthMeter(args.window)
        clock = node.get_clock()
        node.create_subscription(
            msg_class, args.topic, lambda data: meter.add(len(data), clock.now().nanoseconds),
            qos_profile_sensor_data, raw=True)
        print(f'Subscribed to [{args.topic}]', flush=True)

        def print_bw():
            text = meter.report(clock.now().nanoseconds)
            if text is not None:
                print(text, flush=True)
        node.create_timer(1.0, print_bw)
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def pub_main(args):
    profile = profile_from_args(args)
    times = 1 if args.once else args.times
    wait_subs = (args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None
                 else int(times != 0))
    try:
        msg_class = _msgconv().get_message(args.message_type)
    except (AttributeError, ModuleNotFoundError, ValueError):
        raise RuntimeError('The passed message type is invalid')
    values = yaml.safe_load(args.values)
    if not isinstance(values, dict):
        return 'The passed value needs to be a dictionary in YAML format'
    with graph.DirectNode(args, node_name=args.node_name, discover=False) as direct:
        node = direct.node
        pub = node.create_publisher(msg_class, args.topic_name, profile)
        ticks = 0
        while rclpy.ok() and pub.get_subscription_count() < wait_subs:
            if not ticks:
                print(f'Waiting for at least {wait_subs} matching subscription(s)...', flush=True)
            ticks = (ticks + 1) % 10
            time.sleep(0.1)
        if not rclpy.ok():
            return 0
        msg = msg_class()
        try:
            stamp_setters = _msgconv().set_message_fields(msg, values,
                                                          expand_header_auto=True,
                                               expand_time_now=True)
        except Exception as e:  # noqa: BLE001 - reported as ros2cli does
            return 'Failed to populate field: {0}'.format(e)
        print('publisher: beginning loop', flush=True)
        count = 0

        def publish_once():
            nonlocal count
            stamp = node.get_clock().now().to_msg()
            for setter in stamp_setters:
                setter(stamp)
            count += 1
            if args.print and count % args.print == 0:
                print('publishing #%d: %r\n' % (count, msg), flush=True)
            pub.publish(msg)

        publish_once()
        if times != 1:
            timer = node.create_timer(1.0 / args.rate, publish_once)
            while rclpy.ok() and (times == 0 or count < times):
                rclpy.spin_once(node, timeout_sec=0.1)
            node.destroy_timer(timer)
        time.sleep(args.keep_alive)
    return 0
