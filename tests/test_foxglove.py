"""The live view (issue 16.3): the bridge's pose maths, the layout file, the launcher option, and
a Foxglove WebSocket client (loopback) that subscribes to the running graph through
``scripts/balance.py --foxglove PORT`` and decodes ``/tilt`` against ``/sim/tilt`` (in lockstep,
so that a loaded machine changes the pace of the run, not its outcome)."""

import bisect
import json
import math
import os
import re
import socket
import statistics
import struct
import time

import psutil
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

from bb_bringup.launcher import balance
from bb_bringup import graph_testing as bbt
from bb_bringup import live_view
from bb_ros2cli.msgdefs import full_definition
from bb_description.robot_params import load_robot_params

LAYOUT = os.path.join(ROOT, 'docs', 'foxglove', 'balancebot.json')
SUBPROTOCOL = 'foxglove.sdk.v1'   # what foxglove-sdk 0.30 accepts
MESSAGE_DATA = 0x01               # server binary opcode: op, u32 subscription, u64 log time, data


def _rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    t = (2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0]))
    return (v[0] + w * t[0] + y * t[2] - z * t[1],
            v[1] + w * t[1] + z * t[0] - x * t[2],
            v[2] + w * t[2] + x * t[1] - y * t[0])


# -- the core ------------------------------------------------------------------------------------
def test_upright_robot_at_rest_stands_on_its_wheels():
    p = load_robot_params()
    base, left, right = live_view.robot_transforms(p, 0.0, 0.0, 0.0)
    assert (base.parent, base.child) == ('world', 'base_link')
    assert base.translation == pytest.approx((0.0, 0.0, p.wheel_radius))
    assert base.rotation == pytest.approx((0.0, 0.0, 0.0, 1.0))
    assert (left.child, right.child) == ('left_wheel', 'right_wheel')
    assert left.translation == pytest.approx((0.0, p.wheel_separation / 2, 0.0))
    assert right.translation == pytest.approx((0.0, -p.wheel_separation / 2, 0.0))


def test_positive_tilt_leans_the_top_forward_and_travel_is_r_phi_plus_theta():
    p = load_robot_params()
    theta, phi = 0.2, 3.0
    base, left, right = live_view.robot_transforms(p, theta, phi, phi)
    top = _rotate(base.rotation, (0.0, 0.0, 1.0))
    assert top[0] == pytest.approx(math.sin(theta)) and top[2] == pytest.approx(math.cos(theta))
    assert base.translation[0] == pytest.approx(p.wheel_radius * (phi + theta))
    # a wheel's joint angle turns it about +y, the rolling-forward direction
    assert _rotate(left.rotation, (0.0, 0.0, 1.0))[0] == pytest.approx(math.sin(phi))
    # the two wheels average: turning on the spot does not travel
    assert live_view.robot_transforms(p, 0.0, 1.0, -1.0)[0].translation[0] == pytest.approx(0.0)


def test_wheel_angles_by_joint_name_and_a_missing_wheel_is_an_error():
    assert live_view.wheel_angles(['right_wheel_joint', 'left_wheel_joint'], [2.0, 1.0]) == (1.0, 2.0)
    with pytest.raises(ValueError, match='right_wheel_joint'):
        live_view.wheel_angles(['left_wheel_joint'], [1.0])


def test_primitives_are_the_urdf_shapes_in_the_link_frames():
    p = load_robot_params()
    shapes = live_view.robot_primitives(p)
    body = [s for s in shapes if s.frame == 'base_link']
    assert len(body) == 1 and body[0].size == pytest.approx(
        (p.body_depth, p.body_width, p.body_height))
    assert body[0].position[2] == pytest.approx(p.com_height)
    wheels = [s for s in shapes if s.kind == 'cylinder']
    assert sorted(s.frame for s in wheels) == ['left_wheel', 'right_wheel']
    for s in wheels:   # the cylinder's axis (its z) lies along y
        assert abs(_rotate(s.orientation, (0.0, 0.0, 1.0))[1]) == pytest.approx(1.0)
        assert s.size == pytest.approx((2 * p.wheel_radius, 2 * p.wheel_radius, p.wheel_width))


# -- the layout and the launcher option ---------------------------------------------------------
def _layout_topics(obj):
    """Every topic a layout's panels name (message paths start with a topic)."""
    found = set()
    if isinstance(obj, dict):
        for key, value in obj.items():
            if key in ('value', 'topic', 'topicPath', 'path') and isinstance(value, str) \
                    and value.startswith('/'):
                found.add(value.split('.', 1)[0])
            else:
                found |= _layout_topics(value)
    elif isinstance(obj, list):
        for value in obj:
            found |= _layout_topics(value)
    return found


def test_layout_plots_tilt_duty_travel_and_mode_from_served_topics():
    with open(LAYOUT, encoding='utf-8') as f:
        layout = json.load(f)
    topics = _layout_topics(layout['configById'])
    for needed in ('/sim/tilt', '/tilt', '/live/accel_tilt', '/wheel_pwm', '/live/wheel_travel',
                   '/live/controller'):
        assert needed in topics, f'the layout shows no {needed}: {sorted(topics)}'
    kinds = {key.split('!')[0] for key in layout['configById']}
    assert {'Plot', '3D'} <= kinds, kinds


# A layout is Foxglove's layout JSON (what *Import from file* reads): ``configById`` maps panel
# ids ``<Kind>!<id>`` to their configs, ``layout`` is the panel tree (a panel id, or a split
# ``{direction: row|column, first, second, splitPercentage}``). Each panel names data by
# message paths: ``/topic.field.field[i]``.
PANEL_PATHS = {   # panel kind -> its message paths (and what a path must end in)
    'Plot': lambda c: [(p['value'], 'number') for p in c.get('paths', [])],
    'StateTransitions': lambda c: [(p['value'], 'primitive') for p in c.get('paths', [])],
    'RawMessages': lambda c: [(c['topicPath'], 'any')],
    '3D': lambda c: [(t, 'topic') for t in c.get('topics', {})],
}
_PRIMITIVE_NUMBERS = {'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                      'int32', 'uint32', 'int64', 'uint64', 'bool'}
_PATH = re.compile(r'^(/[A-Za-z0-9_/]+)((?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?)*)$')


def _ros2msg_fields(definition: str, root: str) -> dict:
    """{'pkg/Name': {field: (type, is_array)}} of a full ros2msg definition (rosbag2's text)."""
    blocks = definition.split('=' * 80 + '\n')
    types = {}
    for i, block in enumerate(blocks):
        lines = block.splitlines()
        name = root if i == 0 else lines.pop(0).removeprefix('MSG: ')
        pkg = name.split('/')[0]
        fields = {}
        for line in lines:
            words = line.split('#')[0].split()
            if len(words) < 2 or '=' in ''.join(words[1:]):
                continue   # blank, comment or constant
            base = words[0].split('[')[0].split('<=')[0]
            if base not in _PRIMITIVE_NUMBERS | {'string', 'wstring'} and '/' not in base:
                base = f'{pkg}/{base}'
            fields[words[1]] = (base, '[' in words[0])
        types[name] = fields
    return types


def _resolve(path: str, wanted: str, channels: dict) -> str | None:
    """Why ``path`` names nothing the channels carry (None if it resolves)."""
    m = _PATH.match(path)
    if not m:
        return f'{path!r}: not a message path /topic.field[i]...'
    topic, rest = m.group(1), m.group(2)
    if topic not in channels:
        return f'{path!r}: no channel {topic}'
    steps = [s for s in rest.split('.') if s]
    if wanted == 'topic' or (wanted == 'any' and not steps):
        return None
    encoding, schema = channels[topic]
    leaf = None
    if encoding == 'ros2msg':
        root = schema['name'].replace('/msg/', '/')
        types, current = _ros2msg_fields(schema['text'], root), root
        for step in steps:
            name, _, index = step.partition('[')
            if current not in types or name not in types[current]:
                return f'{path!r}: {current} has no field {name!r}'
            current, is_array = types[current][name]
            if bool(index) != is_array:
                return f'{path!r}: {name} is {"" if is_array else "not "}an array'
        leaf = current if current not in types else 'message'
    elif encoding == 'jsonschema':
        node = schema
        for step in steps:
            if '[' in step or step not in node.get('properties', {}):
                return f'{path!r}: the JSON schema of {topic} has no {step!r}'
            node = node['properties'][step]
        kinds = node.get('type')
        kinds = set(kinds if isinstance(kinds, list) else [kinds]) - {'null'}
        leaf = ('float64' if kinds <= {'number', 'integer'} else 'bool' if kinds == {'boolean'}
                else 'string' if kinds == {'string'} else 'message')
    else:
        return f'{path!r}: {topic} is a {schema} channel, whose fields this test does not know'
    if wanted == 'number' and leaf not in _PRIMITIVE_NUMBERS:
        return f'{path!r}: a plot needs a number, this is {leaf}'
    if wanted == 'primitive' and leaf == 'message':
        return f'{path!r}: ends in a message, not a value'
    return None


def _tree_leaves(node) -> list:
    if isinstance(node, str):
        return [node]
    assert node['direction'] in ('row', 'column'), node
    assert 0 < node.get('splitPercentage', 50) < 100, node
    return _tree_leaves(node['first']) + _tree_leaves(node['second'])


def layout_problems(layout: dict, channels: dict) -> list[str]:
    """Everything in a layout that names no served channel or field. ``channels``: {topic:
    ('ros2msg', {'name': 'pkg/msg/Name', 'text': full definition}) | ('jsonschema', schema) |
    ('foxglove', schema name)}."""
    problems = []
    leaves = _tree_leaves(layout['layout'])
    if sorted(leaves) != sorted(layout['configById']):
        problems.append(f'the tree shows {sorted(leaves)}, the configs are '
                        f'{sorted(layout["configById"])}')
    for panel_id, config in layout['configById'].items():
        kind, sep, _ = panel_id.partition('!')
        if not sep or kind not in PANEL_PATHS:
            problems.append(f'{panel_id}: not a <Kind>!<id> of a panel this test checks')
            continue
        for path, wanted in PANEL_PATHS[kind](config):
            why = _resolve(path, wanted, channels)
            if why:
                problems.append(f'{panel_id}: {why}')
    frames = {'world'} | {t.child for t in live_view.robot_transforms(load_robot_params(), 0, 0, 0)}
    for panel_id, config in layout['configById'].items():
        if panel_id.startswith('3D!'):
            for frame in [config.get('followTf')] + [
                    layer.get('frameId') for layer in config.get('layers', {}).values()]:
                if frame is not None and frame not in frames:
                    problems.append(f'{panel_id}: frame {frame!r} is not one of {sorted(frames)}')
    return problems


def documented_topics() -> dict:
    """{topic: 'pkg/msg/Name'} of docs/interfaces.md's topic tables."""
    found = {}
    with open(os.path.join(ROOT, 'docs', 'interfaces.md'), encoding='utf-8') as f:
        for line in f:
            cells = [c.strip() for c in line.split('|')]
            if len(cells) > 3 and re.fullmatch(r'[a-z_]+/[A-Za-z0-9]+', cells[2]):
                for topic in re.findall(r'`(/[A-Za-z0-9_/]+)`', cells[1]):
                    found[topic] = cells[2].replace('/', '/msg/')
    return found


def served_channels() -> dict:
    """What the bridge serves for the documented graph: each topic's ros2msg definition, and
    its own channels (bb_bringup.foxglove_bridge)."""
    from bb_bringup import foxglove_bridge as fb
    channels = {topic: ('ros2msg', {'name': t, 'text': full_definition(t)})
                for topic, t in documented_topics().items()}
    channels[fb.ROBOT_DESCRIPTION] = ('ros2msg', {'name': 'std_msgs/msg/String',
                                                  'text': full_definition('std_msgs/msg/String')})
    channels.update({t: ('jsonschema', schema) for t, schema in fb.JSON_SCHEMAS.items()})
    channels.update({t: ('foxglove', name) for t, name in fb.FOXGLOVE_SCHEMAS.items()})
    return channels


def test_every_layout_path_names_a_served_topic_and_field():
    with open(LAYOUT, encoding='utf-8') as f:
        layout = json.load(f)
    channels = served_channels()
    assert {'/sim/tilt', '/tilt', '/wheel_pwm', '/imu/data_raw'} <= set(channels), channels
    assert layout_problems(layout, channels) == []


def test_the_layout_check_catches_renames_and_wrong_fields():
    with open(LAYOUT, encoding='utf-8') as f:
        text = f.read()
    channels = served_channels()
    for old, new, expected in (
            ('"/tilt.data"', '"/tilt_estimate.data"', 'no channel /tilt_estimate'),
            ('"/wheel_pwm.data[0]"', '"/wheel_pwm.data"', 'data is an array'),
            ('"/sim/tilt.data"', '"/sim/tilt.value"', "has no field 'value'"),
            ('"/live/wheel_travel.truth"', '"/live/wheel_travel.true"', "has no 'true'"),
            ('"/wheel_pwm.data[1]"', '"/wheel_pwm.layout"', 'a plot needs a number'),
            ('"followTf": "base_link"', '"followTf": "body"', "frame 'body'"),
            ('"Plot!duty"', '"Plot!dutyX"', 'the tree shows')):
        assert text.count(old) >= 1, old
        problems = layout_problems(json.loads(text.replace(old, new, 1)), channels)
        assert any(expected in p for p in problems), (old, new, problems)
    renamed = dict(channels)
    renamed['/live/controller_status'] = renamed.pop('/live/controller')
    problems = layout_problems(json.loads(text), renamed)
    assert any('no channel /live/controller' in p for p in problems), problems


def test_foxglove_option_adds_a_supervised_bridge_before_the_sim(tmp_path):
    opts = balance.Options(foxglove=9001).validate()
    specs = balance.node_specs(opts, str(tmp_path / 'params.yaml'))
    assert [s.name for s in specs][-2:] == ['foxglove_bridge', 'sim']
    cmd = specs[-2].cmd
    assert 'port:=9001' in cmd and 'address:=127.0.0.1' in cmd, cmd
    other = balance.Options(foxglove=9001, foxglove_address='0.0.0.0').validate()
    assert 'address:=0.0.0.0' in balance.node_specs(other, 'p.yaml')[-2].cmd
    assert 'foxglove_bridge' not in [s.name for s in balance.node_specs(
        balance.Options().validate(), 'p.yaml')]
    args = balance.build_parser().parse_args(['--foxglove'])
    assert (args.foxglove, args.foxglove_address) == (balance.FOXGLOVE_PORT, '127.0.0.1')
    with pytest.raises(balance.UsageError):
        balance.Options(foxglove=70000).validate()


# -- over the wire --------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _connect(port: int, proc, timeout: float):
    from websockets.sync.client import connect
    deadline = time.monotonic() + timeout
    while True:
        try:
            return connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                           max_size=None, open_timeout=5)
        except OSError:
            assert proc.poll() is None, f'the launcher ended:\n{proc.output()[-3000:]}'
            assert time.monotonic() < deadline, f'no server on port {port} in {timeout} s'
            time.sleep(0.2)


def _listening_addresses(port: int) -> set[str]:
    return {c.laddr.ip for c in psutil.net_connections(kind='tcp')
            if c.status == psutil.CONN_LISTEN and c.laddr.port == port}


@pytest.mark.timeout(240)
def test_a_websocket_client_decodes_tilt_against_the_true_tilt(ros_domain, tmp_path):
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64

    with open(LAYOUT, encoding='utf-8') as f:
        layout = json.load(f)
    layout_topics = {path.split('.', 1)[0] for panel_id, config in layout['configById'].items()
                     for path, _ in PANEL_PATHS[panel_id.split('!')[0]](config)}
    assert {'/live/tf', '/live/robot', '/wheel_pwm'} <= layout_topics, layout_topics
    port = _free_port()
    cmd = bbt.python_command(os.path.join(ROOT, 'scripts', 'balance.py'), '--duration', '12', '--lockstep',
                             '--initial-tilt', '0.15', '--foxglove', str(port),
                             '--domain-id', str(ros_domain), '--log-dir', str(tmp_path / 'logs'))
    with bbt.start_process(cmd, bbt.graph_env(ros_domain), name='balance') as proc:
        with _connect(port, proc, timeout=90) as ws:
            assert _listening_addresses(port) == {'127.0.0.1'}, _listening_addresses(port)
            channels, subscribed = {}, {}
            samples = {'/tilt': [], '/sim/tilt': []}
            deadline = time.monotonic() + 90
            advertised = set()
            while min(len(v) for v in samples.values()) < 400 or not layout_topics <= advertised:
                assert time.monotonic() < deadline, (
                    f'samples {[(k, len(v)) for k, v in samples.items()]}, channels '
                    f'{sorted(c["topic"] for c in channels.values())}\n{proc.output()[-2000:]}')
                frame = ws.recv(timeout=30)
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg['op'] != 'advertise':
                        continue
                    for ch in msg['channels']:
                        channels[ch['id']] = ch
                        advertised.add(ch['topic'])
                        if ch['topic'] in samples and ch['id'] not in subscribed:
                            subscribed[ch['id']] = ch['topic']
                            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                {'id': ch['id'], 'channelId': ch['id']}]}))
                elif frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    value = deserialize_message(frame[13:], Float64).data
                    samples[subscribed[sub]].append((log_time, value))
        topics = {ch['topic']: ch for ch in channels.values()}
    for topic in ('/tilt', '/sim/tilt'):
        ch = topics[topic]
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == (
            'cdr', 'ros2msg', 'std_msgs/msg/Float64'), ch
        assert ch['schema'] == full_definition('std_msgs/msg/Float64')
    imu = topics['/imu/data_raw']
    assert imu['schemaName'] == 'sensor_msgs/msg/Imu'
    assert imu['schema'] == full_definition('sensor_msgs/msg/Imu')
    for topic, schema in (('/live/tf', 'foxglove.FrameTransforms'),
                          ('/live/robot', 'foxglove.SceneUpdate'),
                          ('/robot_description', 'std_msgs/msg/String')):
        assert topics[topic]['schemaName'] == schema, topics.get(topic)

    # The layout against what the running graph's bridge advertised (not the docs).
    served = {}
    for topic, ch in topics.items():
        if ch['schemaEncoding'] == 'ros2msg':
            served[topic] = ('ros2msg', {'name': ch['schemaName'], 'text': ch['schema']})
        elif ch['schemaEncoding'] == 'jsonschema':
            served[topic] = ('jsonschema', json.loads(ch['schema']))
        else:
            served[topic] = ('foxglove', ch['schemaName'])
    assert layout_problems(layout, served) == []

    # Each estimate against the truth nearest in (sim) log time.
    truth = sorted(samples['/sim/tilt'])
    times = [t for t, _ in truth]
    errors = []
    for t, est in samples['/tilt']:
        i = bisect.bisect_left(times, t)
        near = min((j for j in (i - 1, i) if 0 <= j < len(truth)), key=lambda j: abs(times[j] - t))
        errors.append(abs(est - truth[near][1]))
    span = max(v for _, v in truth) - min(v for _, v in truth)
    median = math.degrees(statistics.median(errors))
    print(f'{len(errors)} estimates, median |/tilt - /sim/tilt| {median:.3f} deg, '
          f'truth spans {math.degrees(span):.2f} deg')
    assert math.degrees(span) > 2.0, f'the true tilt hardly moved: {math.degrees(span):.2f} deg'
    assert median < 1.0, (f'median |/tilt - /sim/tilt| {median:.2f} deg over {len(errors)} '
                          f'pairs (truth spans {math.degrees(span):.1f} deg)')
    arrived = [t for t, _ in samples['/sim/tilt']]
    assert all(b >= a for a, b in zip(arrived, arrived[1:])), 'sim log times go back'


@pytest.mark.timeout(120)
def test_the_standalone_bridge_serves_and_a_port_in_use_is_refused(ros_domain):
    port = _free_port()
    env = bbt.graph_env(ros_domain)
    cmd = bbt.node_command('bb_bringup', 'foxglove_bridge', params={'port': port})
    with bbt.start_process(cmd, env, name='bridge') as bridge:
        with _connect(port, bridge, timeout=60) as ws:
            topics = set()
            deadline = time.monotonic() + 30
            while not {'/live/tf', '/robot_description', '/rosout'} <= topics:
                assert time.monotonic() < deadline, sorted(topics)
                frame = ws.recv(timeout=30)
                if isinstance(frame, str) and json.loads(frame)['op'] == 'advertise':
                    topics |= {c['topic'] for c in json.loads(frame)['channels']}
        with bbt.start_process(cmd, env, name='second') as second:
            deadline = time.monotonic() + 60
            while second.poll() is None:
                assert time.monotonic() < deadline, 'a second bridge on the same port kept running'
                time.sleep(0.1)
            assert second.poll() == 2, second.output()
            assert f'cannot serve Foxglove on 127.0.0.1:{port}' in second.output()
        assert bridge.poll() is None, 'the first bridge died'
