"""``ros2 bag record`` / ``info`` / ``play`` (ros2bag, Jazzy), storage MCAP only.

The bag layout (folder, metadata.yaml, MCAP) is :mod:`bb_ros2cli.bagfile`, shared with the
launcher's ``--record``. Record subscribes raw (no deserialisation) with the QoS the publishers
offer (reliable only if every publisher is, as rosbag2 adapts), and stamps each message with the
receive time (the ROS clock: sim time with ``--use-sim-time``). Play publishes the recorded
bytes at their recorded pace (log times) divided by ``--rate``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import signal
import sys
import time

from bb_ros2cli import bagfile


def _print_error(text: str) -> str:
    return f'[ERROR] [ros2bag]: {text}'


def _check_path_exists(value: str) -> str:
    if os.path.exists(value):
        return value
    raise argparse.ArgumentTypeError(f"Bag path '{value}' does not exist!")


def _positive_float(value: str) -> float:
    f = float(value)
    if f <= 0:
        raise argparse.ArgumentTypeError(f'Value {value} is less than or equal to zero.')
    return f


def _non_negative_float(value: str) -> float:
    f = float(value)
    if f < 0:
        raise argparse.ArgumentTypeError(f'Value {value} is less than zero.')
    return f


def add_arguments(subparsers) -> None:
    p = subparsers.add_parser('info', help='Print information about a bag to the screen')
    p.add_argument('bag_path', type=_check_path_exists, help='Bag to open')
    p.add_argument('-s', '--storage', default='', choices=['', 'mcap'],
                   help='Storage implementation of bag.')
    p.add_argument('-t', '--topic-name', action='store_true', help='Only display topic names.')
    p.set_defaults(verb_main=info_main)

    p = subparsers.add_parser('play', help='Play back ROS data from a bag')
    p.add_argument('bag_path', type=_check_path_exists, help='Bag to open')
    p.add_argument('-s', '--storage', default='', choices=['', 'mcap'])
    p.add_argument('-r', '--rate', type=_positive_float, default=1.0,
                   help='rate at which to play back messages. Valid range > 0.0.')
    p.add_argument('--topics', type=str, default=[], metavar='topic', nargs='+',
                   help='Space-delimited list of topics to play.')
    p.add_argument('-l', '--loop', action='store_true',
                   help='enables loop playback when playing a bagfile.')
    p.add_argument('--remap', '-m', default=[], nargs='+',
                   help='list of topics to be remapped: in the form '
                        '"old_topic1:=new_topic1 old_topic2:=new_topic2 etc." ')
    p.add_argument('--clock', type=_positive_float, nargs='?', const=40, default=0,
                   help='Publish to /clock at a specific frequency in Hz, to act as a ROS Time '
                        'Source. Value must be positive. Defaults to not publishing.'
                        'If specified, /clock topic in the bag file is excluded to publish.')
    p.add_argument('-d', '--delay', type=_positive_float, default=0.0,
                   help='Sleep duration before play (each loop), in seconds.')
    p.add_argument('--start-offset', type=_non_negative_float, default=0.0,
                   help='Start the playback player this many seconds into the bag file.')
    p.add_argument('--wait-for-subscribers', type=_non_negative_float, nargs='?', const=10.0,
                   default=0.0, metavar='SECONDS',
                   help='(balancebot, not in rosbag2) before playing, wait up to SECONDS '
                        '(default 10) until the subscribers in the graph of the played topics '
                        'are matched (at least one), so that no message is lost to discovery')
    p.set_defaults(verb_main=play_main)

    p = subparsers.add_parser('record', help='Record ROS data to a bag')
    p.add_argument('-o', '--output', help='Destination of the bagfile to create, defaults to '
                                          'a timestamped folder in the current directory.')
    p.add_argument('-s', '--storage', default='mcap', choices=['mcap'],
                   help="Storage identifier to be used, defaults to '%(default)s'.")
    group = p.add_mutually_exclusive_group()
    group.add_argument('topics_positional', type=str, default=[], metavar='[Topic ...]',
                       nargs='*', help='Space-delimited list of topics to record. (deprecated)')
    group.add_argument('--topics', type=str, default=[], metavar='Topic', nargs='+',
                       help='Space-delimited list of topics to record.')
    p.add_argument('-a', '--all', action='store_true',
                   help='Record all topics and services (Exclude hidden topic).')
    p.add_argument('--all-topics', action='store_true',
                   help='Record all topics (Exclude hidden topic).')
    p.add_argument('--include-hidden-topics', action='store_true',
                   help='record also hidden topics.')
    p.add_argument('--use-sim-time', action='store_true',
                   help='Use simulation time for message timestamps by subscribing to /clock')
    p.add_argument('--overwrite', action='store_true',
                   help='Replace an existing bag folder (balancebot: not in rosbag2; only a '
                        'folder holding nothing but a bag is replaced).')
    p.add_argument('-d', '--max-bag-duration', type=int, default=0,
                   help='(balancebot) stop recording after this many seconds; 0: until Ctrl-C')
    p.set_defaults(verb_main=record_main)


# -- info ------------------------------------------------------------------------------------
def info_main(args):
    try:
        meta = bagfile.read_metadata(args.bag_path)
    except ValueError as e:
        return _print_error(str(e))
    if args.topic_name:
        for t in meta.get('topics_with_message_count', []):
            md = t['topic_metadata']
            if not bagfile._is_service_event_topic(md['name'], md['type']):
                print(md['name'])
        return 0
    print(bagfile.format_info(meta, bagfile.bag_size(args.bag_path)))
    return 0


# -- pure helpers of play and record ---------------------------------------------------------
def parse_remaps(remaps) -> dict[str, str]:
    """``['/a:=/b', ...]`` -> ``{'/a': '/b'}``; a malformed rule raises ValueError."""
    out = {}
    for rule in remaps or []:
        old, sep, new = rule.partition(':=')
        if not sep or not old or not new:
            raise ValueError(_print_error(f"Invalid remapping rule '{rule}' "
                                          "(expected old_topic:=new_topic)"))
        out[old] = new
    return out


def wall_offset(log_ns: int, first_ns: int, rate: float) -> float:
    """Seconds after the start of playback at which a message logged at ``log_ns`` is sent."""
    return (log_ns - first_ns) * 1e-9 / rate


def wanted_topics(graph_topics, requested, record_all: bool, include_hidden: bool):
    """The (topic, type) pairs of the graph to record: the requested ones, or every one (with
    ``-a``; hidden ones only if asked). Topics with several types are skipped, as rosbag2."""
    from bb_ros2cli.graph import is_hidden
    out = []
    for name, types in graph_topics:
        if len(types) != 1:
            continue
        if record_all:
            if include_hidden or not is_hidden(name):
                out.append((name, types[0]))
        elif name in requested:
            out.append((name, types[0]))
    return out


def offered_qos(infos) -> list[dict]:
    """rosbag2's offered_qos_profiles of a topic from its publishers' endpoint infos."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    out = []
    for info in infos:
        q = info.qos_profile
        history = {HistoryPolicy.KEEP_LAST: 'keep_last', HistoryPolicy.KEEP_ALL: 'keep_all'}
        out.append(bagfile.qos_dict(
            reliable=q.reliability == ReliabilityPolicy.RELIABLE,
            transient_local=q.durability == DurabilityPolicy.TRANSIENT_LOCAL,
            depth=q.depth, history=history.get(q.history, 'unknown')))
    return out


def adapted_qos(profiles: list[dict]):
    """The QoS to subscribe to (record) or publish with (play) for the offered profiles:
    reliable / transient local only when every publisher is (rosbag2's adaptation)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    reliable = bool(profiles) and all(p.get('reliability') == 'reliable' for p in profiles)
    latched = bool(profiles) and all(p.get('durability') == 'transient_local' for p in profiles)
    return QoSProfile(
        depth=100,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _direct_node(args, name: str):
    """A :class:`DirectNode` whose rclpy does not read the command line (``--remap a:=b``
    would otherwise be taken as a deprecated rcl remap rule)."""
    from bb_ros2cli.graph import DirectNode
    argv, sys.argv = sys.argv, sys.argv[:1]
    try:
        return DirectNode(args, node_name=name, discover=False)
    finally:
        sys.argv = argv


def _sigterm_as_interrupt() -> None:
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


# -- record ----------------------------------------------------------------------------------
def record_main(args):
    from bb_ros2cli.graph import expand_topic
    topics = [expand_topic(t) for t in (args.topics_positional or args.topics)]
    record_all = args.all or args.all_topics
    if not record_all and not topics:
        return _print_error('Need to specify at least one option out of --all, --all-topics, '
                            '--all-services, --services, --topics, --topic-types or --regex')
    if record_all and topics:
        print('[WARN] [ros2bag]: --all or --all-topics will override --topics')
    uri = args.output or datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    if os.path.isdir(uri) and not args.overwrite:
        return _print_error(f"Output folder '{uri}' already exists.")
    try:
        writer = bagfile.BagWriter(uri, overwrite=args.overwrite)
    except bagfile.BagExists as e:
        return _print_error(str(e))
    except OSError as e:
        return _print_error(f"Could not create bag folder '{uri}'. ({e})")
    _sigterm_as_interrupt()
    with writer:
        _record(args, writer, set(topics), record_all)
    return 0


def _record(args, writer, requested: set, record_all: bool) -> None:
    import rclpy
    with _direct_node(args, 'rosbag2_recorder') as direct:
        node = direct.node
        log = node.get_logger()
        clock = node.get_clock()
        subs = {}
        deadline = (time.monotonic() + args.max_bag_duration) if args.max_bag_duration else None

        def subscribe(topic: str, type_name: str) -> None:
            from bb_ros2cli.msgdefs import import_message
            infos = node.get_publishers_info_by_topic(topic)
            if not infos:
                return
            try:
                cls = import_message(type_name)
                profiles = offered_qos(infos)
                writer.add_topic(topic, type_name, profiles)
            except (ImportError, AttributeError, ValueError, FileNotFoundError) as e:
                log.warning(f"Topic '{topic}' of type '{type_name}' cannot be recorded: {e}")
                subs[topic] = None
                return

            def on_message(raw, topic=topic):
                now = clock.now().nanoseconds
                writer.write(topic, raw, now, now)
            subs[topic] = node.create_subscription(cls, topic, on_message,
                                                   adapted_qos(profiles), raw=True)
            log.info(f"Subscribed to topic '{topic}'")

        log.info('Listening for topics...')
        discovering, next_poll = True, 0.0
        while rclpy.ok():
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            if discovering and now >= next_poll:
                next_poll = now + 0.1     # rosbag2's topic polling interval
                for topic, type_name in wanted_topics(
                        node.get_topic_names_and_types(), requested, record_all,
                        args.include_hidden_topics):
                    if topic not in subs:
                        subscribe(topic, type_name)
                if not record_all and requested <= set(subs):
                    log.info('All requested topics are subscribed. Stopping discovery...')
                    discovering = False
            rclpy.spin_once(node, timeout_sec=0.05)
            writer.maybe_flush()
        log.info('Recording stopped')


# -- play ------------------------------------------------------------------------------------
def _read_messages(bag_path: str, topics):
    """(channel topic, schema name, channel metadata, log_time ns, raw bytes) in log order."""
    from mcap.reader import make_reader
    for path in bagfile.mcap_files(bag_path):
        with open(path, 'rb') as f:
            reader = make_reader(f)
            try:
                for schema, channel, message in reader.iter_messages(
                        topics=topics, log_time_order=True):
                    yield channel.topic, schema.name, channel.metadata, message.log_time, \
                        message.data
            except Exception:  # noqa: BLE001 - an unfinished file ends mid-record: stop there
                return


def play_main(args):
    try:
        remaps = parse_remaps(args.remap)
        meta = bagfile.read_metadata(args.bag_path)
    except ValueError as e:
        return str(e) if str(e).startswith('[ERROR]') else _print_error(str(e))
    types = {t['topic_metadata']['name']: t['topic_metadata']['type']
             for t in meta.get('topics_with_message_count', [])}
    qos = {t['topic_metadata']['name']: t['topic_metadata'].get('offered_qos_profiles') or []
           for t in meta.get('topics_with_message_count', [])}
    selected = [t for t in types if (not args.topics or t in args.topics)
                and not (args.clock and t == '/clock')]
    if not selected:
        return 0
    _sigterm_as_interrupt()
    import rclpy
    from bb_ros2cli.msgdefs import import_message
    with _direct_node(args, 'rosbag2_player') as direct:
        node = direct.node
        pubs = {}
        for topic in selected:
            try:
                cls = import_message(types[topic])
            except (ImportError, AttributeError, ValueError) as e:
                node.get_logger().warning(f"Ignoring topic '{topic}': {e}")
                continue
            pubs[topic] = node.create_publisher(cls, remaps.get(topic, topic),
                                                adapted_qos(qos[topic]))
        clock_pub = None
        if args.clock:
            from rosgraph_msgs.msg import Clock
            clock_pub = node.create_publisher(Clock, '/clock', 10)
        if args.wait_for_subscribers:
            if not direct.spin_until(lambda: subscribers_matched(node, pubs),
                                     args.wait_for_subscribers):
                node.get_logger().warning(
                    f'not every subscriber matched after {args.wait_for_subscribers} s: '
                    'playing anyway')
        while rclpy.ok():
            _play_once(args, meta, pubs, clock_pub)
            if not args.loop:
                break
    return 0


def subscribers_matched(node, pubs) -> bool:
    """Every played topic's publisher is matched with every subscription the graph shows,
    and at least one topic has one."""
    matched = [p.get_subscription_count() for p in pubs.values()]
    known = [node.count_subscribers(p.topic_name) for p in pubs.values()]
    return sum(matched) > 0 and all(m >= k for m, k in zip(matched, known))


def _play_once(args, meta, pubs, clock_pub) -> None:
    first_ns = int(meta['starting_time']['nanoseconds_since_epoch']) + \
        int(args.start_offset * 1e9)
    if args.delay:
        time.sleep(args.delay)
    clock_period = 1.0 / args.clock if args.clock else None
    start = time.monotonic()
    next_clock = start

    def publish_clock_until(until: float) -> None:
        nonlocal next_clock
        while True:
            now = time.monotonic()
            if clock_pub is not None and now >= next_clock:
                from rosgraph_msgs.msg import Clock
                ns = first_ns + int((now - start) * args.rate * 1e9)
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
                clock_pub.publish(msg)
                next_clock += clock_period
                if next_clock < now:
                    next_clock = now + clock_period
            if now >= until:
                return
            wake = until if clock_pub is None else min(until, next_clock)
            time.sleep(max(0.0, wake - time.monotonic()))

    for topic, _type, _md, log_ns, data in _read_messages(args.bag_path, list(pubs)):
        if log_ns < first_ns:
            continue
        publish_clock_until(start + wall_offset(log_ns, first_ns, args.rate))
        pubs[topic].publish(data)
