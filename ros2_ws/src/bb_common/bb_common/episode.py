"""The sim's episodes on the graph: ``/sim/episode``, a latched, stamped announcement.

Sim time never runs backwards, so a reset cannot be inferred from the stamps. Instead the sim
publishes, at its start and at each ``/sim/reset`` (or auto-reset), a
``diagnostic_msgs/DiagnosticArray`` with one status named ``sim`` on ``/sim/episode``
(reliable, transient local, keep last 1: a late joiner gets the current episode at once):

- ``header.stamp``: the stamp of the episode's first sample (sim time);
- values ``episode`` (0 at the start, +1 per reset) and ``reason`` (``start``, ``reset``,
  ``auto_reset``).

Subscribing is optional: on a real robot there is no sim and no episode, and nothing changes.
A node that subscribes (estimator, controller, sensor models) restarts as at its start when the
episode number changes, drops samples stamped before the new episode's start, and (when it has a
``~/ready``) says not-ready with the episode number, which the sim waits for
(:mod:`bb_common.readiness`).

:class:`EpisodeTracker` is the rule (no rclpy); :func:`subscribe` the node side.
"""

from __future__ import annotations

from dataclasses import dataclass

TOPIC = '/sim/episode'
STATUS_NAME = 'sim'
REASONS = ('start', 'reset', 'auto_reset')


@dataclass(frozen=True)
class Episode:
    """Episode ``number`` starting with the sample stamped ``start_ns`` [ns], for ``reason``."""

    number: int
    start_ns: int
    reason: str = 'start'


def episode_qos():
    """Reliable, transient local, keep last 1 (the same profile as ``~/ready``)."""
    from bb_common.readiness import ready_qos
    return ready_qos()


def to_message(ep: Episode):
    """``ep`` as a ``diagnostic_msgs/DiagnosticArray``."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from bb_common.stamps import to_stamp
    msg = DiagnosticArray()
    to_stamp(ep.start_ns, msg.header.stamp)
    st = DiagnosticStatus(name=STATUS_NAME, level=bytes([0]),
                          message=f'episode {ep.number} ({ep.reason}) from sim time '
                                  f'{ep.start_ns * 1e-9:.6f} s')
    st.values = [KeyValue(key='episode', value=str(ep.number)),
                 KeyValue(key='reason', value=ep.reason)]
    msg.status = [st]
    return msg


def from_message(msg) -> Episode | None:
    """The :class:`Episode` a ``/sim/episode`` message carries (None if it carries none)."""
    from bb_common.stamps import stamp_ns
    for st in msg.status:
        values = {kv.key: kv.value for kv in st.values}
        try:
            number = int(values['episode'])
        except (KeyError, ValueError):
            continue
        return Episode(number, stamp_ns(msg.header.stamp), values.get('reason', ''))
    return None


class EpisodeTracker:
    """Which episode a node is in, and whether a sample belongs to it.

    The first episode heard is adopted without a restart (the node is new to the graph, or the
    sim is). A different number afterwards is a new episode: :meth:`heard` returns True and the
    node restarts. Samples stamped before the current episode's start are from the previous
    one (in flight at the reset) and :meth:`is_old`.
    """

    def __init__(self):
        self.episode: Episode | None = None
        self.restarts = 0          # new episodes heard after the first
        self.old_samples = 0       # samples dropped by is_old

    @property
    def number(self) -> int | None:
        return None if self.episode is None else self.episode.number

    def heard(self, ep: Episode | None) -> bool:
        """Note ``ep``; True when it is a new episode the node must restart for."""
        if ep is None or (self.episode is not None and ep.number == self.episode.number):
            return False
        first = self.episode is None
        self.episode = ep
        if first:
            return False
        self.restarts += 1
        return True

    def is_old(self, stamp_ns: int) -> bool:
        """Whether a sample stamped ``stamp_ns`` is from before the current episode (counted)."""
        if self.episode is not None and stamp_ns < self.episode.start_ns:
            self.old_samples += 1
            return True
        return False


def subscribe(node, callback, topic: str = TOPIC):
    """Subscribe ``node`` to the sim's episodes: ``callback(Episode)`` for each message."""
    from diagnostic_msgs.msg import DiagnosticArray

    def on_message(msg):
        ep = from_message(msg)
        if ep is not None:
            callback(ep)
    return node.create_subscription(DiagnosticArray, topic, on_message, episode_qos())
