"""The graph's readiness handshake: "ready" is a latched, stamped diagnostic status.

A node that the robot must wait for (the estimator until its start-up is over, the controller
until it has valid inputs) publishes ``~/ready``: a ``diagnostic_msgs/DiagnosticArray`` with one
status, on a reliable, transient-local, keep-last-1 topic, each time its readiness changes.
``header.stamp`` is the sample stamp at which it changed (sim time with the sim), the level is
``OK`` when ready and ``WARN`` while not, and the message says what it waits for. A late joiner
(the sim, ``ros2 topic echo``) gets the newest state at once.

The sim holds the body until every topic it is told to wait for says ``OK``, then for
``release_time`` more (see :class:`bb_sim.episode.ReleaseGate`). A node that follows the sim's
episodes (:mod:`bb_common.episode`) adds the value ``episode``: the sim counts its readiness only
for the episode it names, so a node still ready from before a reset cannot release the body.

The same message is also sent
on ``/diagnostics`` so that a diagnostics aggregator sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

READY_SUFFIX = 'ready'
OK, WARN = 0, 1          # diagnostic_msgs/DiagnosticStatus levels (bytes in the message)


@dataclass(frozen=True)
class Readiness:
    """One node's readiness: ``ready`` since the sample stamped ``stamp_ns``, or why not."""

    ready: bool
    stamp_ns: int
    message: str
    episode: int | None = None      # the sim episode it is about (None: the node does not know)


def ready_qos():
    """Reliable, transient-local, keep last 1: a late subscriber gets the newest state."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def to_message(name: str, state: Readiness):
    """``state`` as a ``DiagnosticArray`` (one status named ``name``)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from bb_common.stamps import to_stamp
    status = DiagnosticStatus(name=name, message=state.message,
                              level=bytes([OK if state.ready else WARN]))
    status.values = [KeyValue(key='ready', value=str(state.ready).lower())]
    if state.episode is not None:
        status.values.append(KeyValue(key='episode', value=str(state.episode)))
    msg = DiagnosticArray()
    to_stamp(state.stamp_ns, msg.header.stamp)
    msg.status = [status]
    return msg


def from_message(msg) -> Readiness:
    """The :class:`Readiness` a ``~/ready`` message carries (not ready if it has no status)."""
    from bb_common.stamps import stamp_ns
    if not msg.status:
        return Readiness(False, stamp_ns(msg.header.stamp), 'no status')
    st = msg.status[0]
    level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
    episode = None
    for kv in st.values:
        if kv.key == 'episode':
            try:
                episode = int(kv.value)
            except ValueError:
                pass
    return Readiness(level == OK, stamp_ns(msg.header.stamp), st.message, episode)


class ReadyPublisher:
    """Publishes a node's ``~/ready`` (and ``/diagnostics``) when its readiness changes."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        self._node = node
        self._pub = node.create_publisher(DiagnosticArray, f'~/{READY_SUFFIX}', ready_qos())
        self._diag = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.state: Readiness | None = None
        self.episode: int | None = None   # set by the node when it hears a sim episode

    def update(self, ready: bool, stamp_ns: int, message: str) -> None:
        """Say ``ready`` (or not, with ``message``) as of the sample ``stamp_ns``, if it changed
        (or the episode did)."""
        old = self.state
        if old is not None and old.ready == ready and (ready or old.message == message) \
                and old.episode == self.episode:
            return
        self.state = Readiness(ready, int(stamp_ns), message, self.episode)
        msg = to_message(self._node.get_fully_qualified_name(), self.state)
        self._pub.publish(msg)
        self._diag.publish(msg)
        text = f'{message} (sample {stamp_ns * 1e-9:.3f} s)'
        # one call site per severity: rclpy refuses a call site whose severity changes
        if ready:
            self._node.get_logger().info(f'ready: {text}')
        else:
            self._node.get_logger().warning(f'not ready: {text}')
