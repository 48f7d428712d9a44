"""The launcher's own rclpy node: it hears the whole graph, records it, and keeps the figures.

It subscribes to every topic of the contract (and, as they appear, to every other topic of the
graph such as the nodes' status topics), takes the raw CDR bytes of each message (``raw=True``)
for the recording, and decodes the few it needs for the run's figures. Sim time is the newest
``/clock`` it heard, never a header stamp (a stamp is what a publisher claims: one far off is
recorded and counted in :attr:`Monitor.strange_stamps`, nothing else); the figures use the
stamped samples (``/sim/imu``, ``/imu/data``), so they never depend on the order messages
arrive in. The figures are computed as the samples come (``summary.TiltFigures``, bounded
memory); of the samples themselves the launcher keeps the newest ``series_window`` (in
``array('d')`` columns, 8 bytes a value), so a long run's memory stays flat. It also performs the
run's scheduled controller switches (``mode`` through
``/balance_controller/set_parameters``, as ``ros2 param set`` does) and publishes an unlabelled
``[0, 0]`` on ``/wheel_pwm`` at the teardown, once the controller has left the topic (the sim
takes an unlabelled command only from a sole sender).

Nothing here blocks: the launcher spins the node's executor in its own loop.
"""

from __future__ import annotations

import struct
from array import array
from time import monotonic as _monotonic
from dataclasses import dataclass, field

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from bb_common.quaternion import imu_pitch

from bb_ros2cli.bagfile import qos_dict
from bb_ros2cli.msgdefs import full_name, import_message

# Contract topics, subscribed from the start: name -> (type, reliable?)
CONTRACT_TOPICS = {
    '/sim/imu': ('sensor_msgs/msg/Imu', False),
    '/sim/joint_states': ('sensor_msgs/msg/JointState', False),
    '/sim/tilt': ('std_msgs/msg/Float64', False),
    '/imu/data_raw': ('sensor_msgs/msg/Imu', False),
    '/joint_states': ('sensor_msgs/msg/JointState', False),
    '/tilt': ('std_msgs/msg/Float64', False),
    '/imu/data': ('sensor_msgs/msg/Imu', False),
    '/wheel_pwm': ('std_msgs/msg/Float64MultiArray', True),
    '/clock': ('rosgraph_msgs/msg/Clock', True),
}
# What the figures need (without a recording the monitor hears only these and the statuses).
FIGURE_TOPICS = frozenset({'/sim/imu', '/imu/data', '/tilt', '/wheel_pwm', '/clock'})
# Topics never recorded (ROS infrastructure).
IGNORED_TOPICS = frozenset({'/rosout', '/parameter_events'})
ESTIMATOR_TOPICS = frozenset({'/tilt', '/imu/data'})
ESTIMATES_BY = 1.0    # s of sim time by which an estimator publishes (it initialises in ~0.25 s)
REVIVE_AFTER = 2.0    # s wall of silence on a matched contract topic before re-subscribing
HISTORY_DEPTH = 500   # deep queues: the monitor never drops what it could not read yet
STAMP_TOLERANCE = 1.0  # s: a header stamp further than this from sim time is strange (counted)
MAX_TIME_NS = 2 ** 64 - 1   # MCAP times are uint64 ns


def stamp_reader(cls):
    """A function raw CDR -> header stamp [ns], or None if the type has no leading header.

    A CDR message starts with a 4-byte encapsulation header; a leading std_msgs/Header starts
    with ``int32 sec, uint32 nanosec`` (little endian in ROS 2's default CDR_LE).
    """
    fields = list(cls.get_fields_and_field_types().items())
    if not fields or fields[0][1] != 'std_msgs/Header':
        return None

    def read(raw: bytes):
        if len(raw) < 12:
            return None
        little = raw[1] == 1
        sec, nsec = struct.unpack('<iI' if little else '>iI', raw[4:12])
        return sec * 1_000_000_000 + nsec
    return read


def flatten(msg, prefix: str = '') -> dict:
    """Numbers, strings and bools of a message as a flat dict (``a.b.c`` keys).

    ``diagnostic_msgs/KeyValue`` lists become ``key -> value`` entries (numbers converted), so a
    status of either shape reads the same.
    """
    out = {}
    if hasattr(msg, 'get_fields_and_field_types'):
        for name in msg.get_fields_and_field_types():
            value = getattr(msg, name)
            key = f'{prefix}{name}'
            if isinstance(value, (list, tuple)) and value and hasattr(value[0], 'key') \
                    and hasattr(value[0], 'value'):
                for kv in value:
                    out[f'{prefix}{kv.key}'] = _number(kv.value)
            elif hasattr(value, 'get_fields_and_field_types'):
                out.update(flatten(value, key + '.'))
            elif isinstance(value, (list, tuple)) and value and hasattr(
                    value[0], 'get_fields_and_field_types'):
                for item in value:
                    out.update(flatten(item, prefix))
            elif isinstance(value, str) and value[:1] == '{':
                out.update(_flatten_json(value, key + '.'))
            else:
                out[key] = value
    return out


def _flatten_json(text: str, prefix: str) -> dict:
    """A JSON object in a string field (``std_msgs/String`` statuses) as dotted keys."""
    import json
    try:
        obj = json.loads(text)
    except ValueError:
        return {prefix.rstrip('.'): text}
    out = {}

    def walk(o, p):
        if isinstance(o, dict):
            for k, v in o.items():
                walk(v, f'{p}{k}.')
        else:
            out[p.rstrip('.')] = o
    walk(obj, prefix)
    return out


def _number(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        pass
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


class Samples:
    """A sequence of float tuples of one width, stored as ``array('d')`` columns.

    Reads like a list of tuples (``len``, iteration, ``s[i]``, ``s[-1]``, slices) at 8 bytes a
    value instead of about 140 bytes a tuple of two Python floats in a list. With ``maxlen`` it
    keeps only the newest ``maxlen`` to ``2 maxlen`` samples (the oldest are dropped in blocks),
    so a long run's memory stays bounded; :attr:`total` counts every sample ever appended and
    :meth:`since` reads from such an absolute index on.
    """

    def __init__(self, width: int, maxlen: int | None = None):
        self._cols = tuple(array('d') for _ in range(width))
        self.maxlen = maxlen
        self.total = 0

    def append(self, item) -> None:
        for col, value in zip(self._cols, item):
            col.append(value)
        self.total += 1
        if self.maxlen is not None and len(self._cols[0]) >= 2 * self.maxlen:
            for col in self._cols:
                del col[:self.maxlen]

    def since(self, index: int):
        """The samples of absolute index ``index`` on (those still held)."""
        start = max(0, index - (self.total - len(self)))
        return zip(*(col[start:] for col in self._cols))

    def __len__(self) -> int:
        return len(self._cols[0])

    def __iter__(self):
        return zip(*self._cols)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [tuple(c[j] for c in self._cols) for j in range(*i.indices(len(self)))]
        return tuple(c[i] for c in self._cols)

    def __repr__(self) -> str:
        return f'Samples({list(self)!r})'


class _Values(array):
    """``array('d')`` of the newest ``maxlen`` to ``2 maxlen`` values (all without maxlen)."""

    def __new__(cls, maxlen: int | None = None):
        obj = super().__new__(cls, 'd')
        obj.maxlen = maxlen
        return obj

    def append(self, value) -> None:
        super().append(value)
        if self.maxlen is not None and len(self) >= 2 * self.maxlen:
            del self[:self.maxlen]


@dataclass
class Series:
    """What the monitor keeps of the samples (sim time [s] per sample): with ``window``, the
    newest ``window`` samples of each kind at least (the figures come from
    :class:`bb_bringup.launcher.summary.TiltFigures`, fed as the samples come)."""
    window: int | None = None
    true_tilt: Samples = None   # (stamp, rad) /sim/imu
    est_tilt: Samples = None    # (stamp, rad) /imu/data
    sim_tilt_values: array = None   # every /sim/tilt
    tilt_values: array = None       # every /tilt
    pwm: Samples = None          # (t, left, right) /wheel_pwm
    status: dict = field(default_factory=dict)      # topic -> newest flattened message
    status_text: dict = field(default_factory=dict)  # topic -> newest message as decoded
    diagnostics: dict = field(default_factory=dict)  # /diagnostics status name -> flattened

    def __post_init__(self):
        w = self.window
        self.true_tilt = Samples(2, w) if self.true_tilt is None else self.true_tilt
        self.est_tilt = Samples(2, w) if self.est_tilt is None else self.est_tilt
        self.sim_tilt_values = _Values(w) if self.sim_tilt_values is None \
            else self.sim_tilt_values
        self.tilt_values = _Values(w) if self.tilt_values is None else self.tilt_values
        self.pwm = Samples(3, w) if self.pwm is None else self.pwm


class Monitor:
    """The launcher's node (in its own context), see the module docstring."""

    def __init__(self, context, recorder=None, node_name: str = 'balance_launcher',
                 figures=None, series_window: int | None = None):
        self.node = Node(node_name, context=context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.recorder = recorder
        self.series = Series(window=series_window)
        self.figures = figures   # summary.TiltFigures fed with every sample, or None
        self.sim_time = 0.0            # newest /clock [s]
        self.clock_received = False
        self.last_command = None       # (sender label, data) of the newest /wheel_pwm heard
        self.counts: dict[str, int] = {}
        self.strange_stamps: dict[str, int] = {}   # topic -> stamps off sim time (counted)
        self.switch_results: list[dict] = []
        self.push_results: list[dict] = []
        self._subs = {}
        self._specs = {}
        self._stamp = {}
        self._last_rx: dict[str, float] = {}
        self._created: dict[str, float] = {}
        self._revived: dict[str, float] = {}
        self._sim_seen = 0.0          # sim time at the last advance, and when (wall)
        self._sim_advanced = -1.0e9
        self._zero_pub = self.node.create_publisher(
            import_message('std_msgs/msg/Float64MultiArray'), '/wheel_pwm',
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
        from rcl_interfaces.srv import SetParameters
        self._set_params = self.node.create_client(
            SetParameters, '/balance_controller/set_parameters')
        self._push_client = None
        for topic, (type_name, reliable) in CONTRACT_TOPICS.items():
            if topic != '/clock' and (recorder is not None or topic in FIGURE_TOPICS):
                self.subscribe(topic, type_name, reliable)
        # /clock last: when several messages are ready at once, the executor serves the others
        # first, so each sample is tagged with the sim time it was published at.
        self.subscribe('/clock', *CONTRACT_TOPICS['/clock'])

    # -- subscriptions -------------------------------------------------------------------
    def subscribe(self, topic: str, type_name: str, reliable: bool) -> None:
        if topic in self._subs:
            return
        cls = import_message(type_name)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=HISTORY_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        self._stamp[topic] = stamp_reader(cls)
        self.counts[topic] = 0
        self._created[topic] = _monotonic()
        if self.recorder is not None:
            self.recorder.add_topic(topic, type_name, [qos_dict(reliable=reliable)])
        handler = self._handler(topic, cls)
        self._specs[topic] = (cls, handler, qos)
        self._subs[topic] = self.node.create_subscription(cls, topic, handler, qos, raw=True)

    def revive(self, silent_for: float = REVIVE_AFTER) -> list[str]:
        """Re-create the subscriptions of contract topics that hear nothing although matched.

        Seen here under load: a subscription matched with its publisher (DDS says so) that
        receives nothing, for seconds or for the whole run, while the graph runs. A new reader
        gets matched afresh. Only while other topics flow (the graph is running). Returns the
        topics re-created.
        """
        import time as _time
        now = _time.monotonic()
        if now - self._sim_advanced > 0.5:
            return []   # the graph is not stepping (lockstep wait, start, end): silence is normal
        revived = []
        for topic in CONTRACT_TOPICS:
            sub = self._subs.get(topic)
            if sub is None or sub.get_publisher_count() < 1:
                continue
            if topic in ESTIMATOR_TOPICS and self.sim_time < ESTIMATES_BY:
                continue   # /tilt is silent while the estimator initialises
            since = max(self._last_rx.get(topic, self._created.get(topic, now)),
                        self._revived.get(topic, -1.0e9))
            if now - since > silent_for:
                cls, handler, qos = self._specs[topic]
                self.node.destroy_subscription(sub)
                self._subs[topic] = self.node.create_subscription(cls, topic, handler, qos,
                                                                  raw=True)
                self._revived[topic] = now
                revived.append(topic)
        return revived

    def unmatched(self, wanted: dict) -> list[str]:
        """Topics of ``wanted`` (topic -> publishers) whose subscription has fewer matches."""
        return [t for t, n in wanted.items()
                if t in self._subs and self._subs[t].get_publisher_count() < n]

    def discover(self) -> None:
        """Subscribe to topics that appeared in the graph since the last call (not to the
        contract topics the constructor left out: without a recording the launcher hears only
        the figures' topics, and the graph's 200 Hz traffic does not flow to it too)."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subs or topic in IGNORED_TOPICS or len(types) != 1 or \
                    topic in CONTRACT_TOPICS:
                continue
            try:
                import_message(types[0])
            except (ImportError, AttributeError, ValueError):
                continue
            pubs = self.node.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
            try:
                self.subscribe(topic, full_name(types[0]), reliable)
            except FileNotFoundError:
                continue

    def _handler(self, topic: str, cls):
        stamp = self._stamp[topic]
        series = self.series
        if topic == '/clock':
            def on_clock(raw):
                msg = deserialize_message(raw, cls)
                self.sim_time = max(self.sim_time, msg.clock.sec + msg.clock.nanosec * 1e-9)
                self.clock_received = True
                self._record(topic, raw, None)
            return on_clock
        if topic in ('/sim/imu', '/imu/data'):
            # The tilt of a sample at the sample's own stamp: pitch of the orientation (equal to
            # /sim/tilt and /tilt to 1e-10 rad), so pairs never depend on arrival order. An
            # /imu/data without one (REP-145 covariance -1: no estimate of that sample) is
            # recorded, not a figure.
            out = series.true_tilt if topic == '/sim/imu' else series.est_tilt
            feed = None if self.figures is None else (
                self.figures.add_truth if topic == '/sim/imu' else self.figures.add_estimate)

            def on_oriented(raw):
                msg = deserialize_message(raw, cls)
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                th = imu_pitch(msg)
                if th is not None:
                    out.append((t, th))
                    if feed is not None:
                        feed(t, th)
                self._record(topic, raw, int(msg.header.stamp.sec) * 1_000_000_000
                             + int(msg.header.stamp.nanosec))
            return on_oriented
        if topic in ('/sim/tilt', '/tilt'):
            out_values = series.sim_tilt_values if topic == '/sim/tilt' else series.tilt_values

            def on_value(raw):
                out_values.append(deserialize_message(raw, cls).data)
                self._record(topic, raw, None)
            return on_value
        if topic == '/wheel_pwm':
            def on_pwm(raw):
                msg = deserialize_message(raw, cls)
                data = list(msg.data)
                self.last_command = (msg.layout.dim[0].label if msg.layout.dim else '', data)
                if len(data) >= 2:
                    series.pwm.append((self.sim_time, float(data[0]), float(data[1])))
                    if self.figures is not None:
                        self.figures.add_duty(self.sim_time, float(data[0]), float(data[1]))
                self._record(topic, raw, None)
            return on_pwm
        if topic in CONTRACT_TOPICS:
            def on_plain(raw):
                self._record(topic, raw, stamp(raw) if stamp else None)
            return on_plain

        def on_other(raw):  # status topics and anything else: keep the newest, decoded
            msg = deserialize_message(raw, cls)
            series.status_text[topic] = msg
            try:
                series.status[topic] = flatten(msg)
                if topic == '/diagnostics':   # one entry per reporting node (status name)
                    for st in getattr(msg, 'status', ()):
                        series.diagnostics[st.name] = flatten(st)
            except Exception:  # noqa: BLE001 - a status we cannot flatten is still recorded
                pass
            self._record(topic, raw, stamp(raw) if stamp else None)
        return on_other

    def _record(self, topic: str, raw: bytes, stamp_ns) -> None:
        self.counts[topic] += 1
        now = _monotonic()
        self._last_rx[topic] = now
        if self.sim_time != self._sim_seen:
            self._sim_seen = self.sim_time
            self._sim_advanced = now
        log_ns = int(round(self.sim_time * 1e9))
        if stamp_ns is not None and (stamp_ns < 0 or stamp_ns > MAX_TIME_NS or
                                     abs(stamp_ns - log_ns) > STAMP_TOLERANCE * 1e9):
            # A stamp far from sim time (a clock jump, a bug, a foreign publisher): recorded
            # as it came, counted; an MCAP publish_time cannot be negative, so log time then.
            self.strange_stamps[topic] = self.strange_stamps.get(topic, 0) + 1
            if not 0 <= stamp_ns <= MAX_TIME_NS:
                stamp_ns = None
        if self.recorder is not None:
            self.recorder.write(topic, raw, log_ns, stamp_ns if stamp_ns is not None else log_ns)

    # -- actions -------------------------------------------------------------------------
    def publish_zero(self) -> None:
        """Motors off: ``[0, 0]`` on /wheel_pwm."""
        msg = import_message('std_msgs/msg/Float64MultiArray')()
        msg.data = [0.0, 0.0]
        self._zero_pub.publish(msg)

    def command_senders(self) -> int:
        """Publishers on /wheel_pwm the launcher sees, its own included (1: only itself)."""
        sub = self._subs.get('/wheel_pwm')
        return sub.get_publisher_count() if sub is not None else 1

    def sim_connected(self) -> bool:
        """The launcher hears the sim's samples and the sim hears the launcher's /wheel_pwm."""
        subs = [self._subs.get(t) for t in ('/clock', '/sim/imu')]
        return all(s is not None and s.get_publisher_count() >= 1 for s in subs) and \
            self._zero_pub.get_subscription_count() >= 1

    def set_sim_parameter(self, name: str, value: float, timeout: float = 5.0,
                          spin=None) -> bool:
        """Set a double parameter of the sim; waits for the answer (spinning with ``spin``)."""
        import time as _time

        from rcl_interfaces.msg import Parameter as ParamMsg, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        client = self.node.create_client(SetParameters, '/sim/set_parameters')
        try:
            deadline = _time.monotonic() + timeout
            while not client.service_is_ready():
                if _time.monotonic() > deadline:
                    return False
                spin(0.02)
            req = SetParameters.Request()
            req.parameters = [ParamMsg(name=name, value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))]
            future = client.call_async(req)
            while not future.done():
                if _time.monotonic() > deadline:
                    return False
                spin(0.02)
            return bool(future.result().results[0].successful)
        finally:
            self.node.destroy_client(client)

    def set_mode(self, mode: str, at: float) -> None:
        """Ask the controller to switch ``mode`` (asynchronously; the result is kept)."""
        from rcl_interfaces.msg import Parameter as ParamMsg, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        entry = {'time': at, 'mode': mode, 'ok': None, 'reason': ''}
        self.switch_results.append(entry)
        if not self._set_params.service_is_ready():
            entry.update(ok=False, reason='/balance_controller/set_parameters not available')
            return
        req = SetParameters.Request()
        req.parameters = [ParamMsg(name='mode', value=ParameterValue(
            type=ParameterType.PARAMETER_STRING, string_value=mode))]
        future = self._set_params.call_async(req)

        def done(fut):
            try:
                res = fut.result().results[0]
                entry.update(ok=bool(res.successful), reason=res.reason)
            except Exception as exc:  # noqa: BLE001
                entry.update(ok=False, reason=str(exc))
        future.add_done_callback(done)

    def push(self, impulse: float, height: float) -> bool:
        """Push the body now through the sim's ``/sim/push`` service (False if unavailable).

        The sim's push parameters (``push_impulse``, ``push_height``) are set first through
        ``/sim/set_parameters``, then ``/sim/push`` applies them.
        """
        from rcl_interfaces.msg import Parameter as ParamMsg, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        types = dict(self.node.get_service_names_and_types()).get('/sim/push')
        if not types:
            return False
        if self._push_client is None:
            from bb_ros2cli.msgdefs import split_type
            pkg, name = split_type(types[0].replace('/srv/', '/msg/'))
            import importlib
            srv = getattr(importlib.import_module(f'{pkg}.srv'), name)
            self._push_client = (srv, self.node.create_client(srv, '/sim/push'),
                                 self.node.create_client(SetParameters, '/sim/set_parameters'))
        srv, client, set_client = self._push_client
        req = SetParameters.Request()
        req.parameters = [
            ParamMsg(name='push_impulse', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=float(impulse))),
            ParamMsg(name='push_height', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=float(height)))]
        entry = {'impulse': impulse, 'height': height, 'ok': None}
        self.push_results.append(entry)

        def after_params(_fut):
            fut = client.call_async(srv.Request())
            fut.add_done_callback(lambda f: entry.update(ok=f.exception() is None))
        set_client.call_async(req).add_done_callback(after_params)
        return True

    def status_value(self, *keys, default=None):
        """The newest value of the first of ``keys`` found in any status topic."""
        for key in keys:
            for values in self.series.status.values():
                for k, v in values.items():
                    if k == key or k.endswith('.' + key):
                        return v
        return default

    def close(self) -> None:
        self.node.destroy_node()


