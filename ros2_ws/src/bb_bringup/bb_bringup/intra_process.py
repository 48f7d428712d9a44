"""Intra-process delivery for a component container: rclcpp's rule, in rclpy.

In one process, a message from one node to another need not go through DDS (serialised,
handed to Fast DDS, taken, deserialised into a new Python object): per period the graph's
ten messages cost about 300 us of CPU that way, more than its filter and controller together
(docs/benchmarks.md, "Composition"). :class:`IntraProcess` installs itself on the nodes of one
process (:meth:`install`, before they are built); then, for a topic that only subscriptions of
this process hear, ``publish`` hands the message object itself to each of them: it is queued
for the subscription (its QoS depth), and a task of the executor (one drains all queues)
calls the subscription's own callback with it, in the executor's thread, in publication
order. When any
subscription outside the process is matched too (``ros2 topic echo``, a recorder), the message
goes over DDS as usual, to all of them: every message goes one way, never both, so none is
delivered twice. A message nobody subscribes to is not sent at all (a volatile topic keeps
nothing for a later subscriber). Topics, types, QoS, node names and graph queries are
unchanged: the publishers and subscriptions exist in DDS as before, only the local traffic
skips it.

As with rclcpp's intra-process messages, a published message belongs to its subscribers: the
publisher must not change it afterwards, and a callback must not change what it receives.

Which subscriptions take part (:func:`delivers`): a message callback (not ``raw``, not one that
takes the message info), of the publisher's type, with a QoS DDS would match with the
publisher's (reliability and durability; a transient-local publisher always uses DDS, for the
late joiners it keeps messages for).
"""

from __future__ import annotations

import collections
import threading

from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.task import Future


def compatible(pub_qos, sub_qos) -> bool:
    """True if DDS would match a reader of ``sub_qos`` with a writer of ``pub_qos`` (the
    request-offered rule for reliability and durability)."""
    if sub_qos.reliability == ReliabilityPolicy.RELIABLE and \
            pub_qos.reliability != ReliabilityPolicy.RELIABLE:
        return False
    if sub_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and \
            pub_qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        return False
    return True


def delivers(pub_type, pub_qos, sub) -> bool:
    """True if a local subscription ``sub`` takes this publisher's messages without DDS."""
    return sub.msg_type is pub_type and compatible(pub_qos, sub.qos_profile)


class _Inbox:
    """One subscription's queue of local messages (its QoS depth: the oldest goes, as in DDS)."""

    __slots__ = ('sub', 'context', 'queue')

    def __init__(self, sub, context):
        self.sub = sub
        self.context = context
        qos = sub.qos_profile
        depth = qos.depth if qos.history == HistoryPolicy.KEEP_LAST and qos.depth > 0 else None
        self.queue = collections.deque(maxlen=depth)


class IntraProcess:
    """The local subscriptions of one process, by topic; see the module docstring."""

    def __init__(self):
        self._lock = threading.Lock()
        self._inboxes: dict[str, list[_Inbox]] = collections.defaultdict(list)
        self.counters = collections.Counter()   # ('local' | 'dds' | 'none', topic): messages
        self.executor = None       # until attach(): every message over DDS
        self.failed = Future()     # a subscription callback's exception (spin on it)
        self._pending = collections.deque()   # inboxes, once per message put, in order
        self._scheduled = False    # a drain task is on its way (one at a time)

    def attach(self, executor) -> None:
        """Deliver locally from now on, with ``executor``'s tasks (None: stop)."""
        self.executor = executor

    def fail(self, exc: BaseException) -> None:
        if not self.failed.done():
            self.failed.set_exception(exc)

    # -- delivery (one executor task drains every inbox, in the order of the messages) ------
    def _put(self, boxes, msg, executor) -> None:
        pending = self._pending
        for box in boxes:
            box.queue.append(msg)
            pending.append(box)
        if not self._scheduled:
            self._scheduled = True
            executor.create_task(self._drain)

    def _drain(self) -> None:
        pending = self._pending
        try:
            while pending:
                box = pending.popleft()
                if box.queue:            # (empty: its depth dropped that message)
                    box.sub.callback(box.queue.popleft())
        except Exception as exc:  # noqa: BLE001 - to the spin loop (a task must not raise:
            self.fail(exc)           # the Jazzy EventsExecutor crashes on it)
            return
        finally:
            self._scheduled = False
        if pending and not self._scheduled and self.executor is not None:
            self._scheduled = True   # put by another thread as the loop ended
            self.executor.create_task(self._drain)

    def summary(self) -> str:
        """One line: messages published per topic, handed over locally / sent over DDS /
        not sent (nobody subscribed)."""
        c = self.counters
        topics = sorted({topic for _, topic in c})
        local = sum(n for (way, _), n in c.items() if way == 'local')
        parts = [f'{t} {c["local", t]}/{c["dds", t]}/{c["none", t]}' for t in topics]
        return (f'intra-process: {local} of {sum(c.values())} messages handed over locally '
                f'(per topic local/DDS/to nobody: {", ".join(parts) or "none"})')

    # -- registry ----------------------------------------------------------------------------
    def add_subscription(self, node, sub) -> None:
        if sub.raw or sub._callback_type is not Subscription.CallbackType.MessageOnly:
            return
        inbox = _Inbox(sub, node.context)
        with self._lock:
            self._inboxes[sub.topic_name] = [*self._inboxes[sub.topic_name], inbox]

    def remove_subscription(self, sub) -> None:
        with self._lock:
            for topic, boxes in self._inboxes.items():
                if any(b.sub is sub for b in boxes):
                    for b in boxes:
                        if b.sub is sub:
                            b.queue.clear()   # what it had not taken yet is not delivered
                    self._inboxes[topic] = [b for b in boxes if b.sub is not sub]

    def local(self, topic: str) -> list:
        """The inboxes of ``topic``'s local subscriptions (a list that is never changed)."""
        return self._inboxes.get(topic, ())

    # -- publishing ----------------------------------------------------------------------------
    def wrap_publisher(self, node, pub) -> None:
        """Give ``pub`` (an rclpy Publisher of ``node``) the intra-process ``publish``."""
        dds_publish, topic, msg_type = pub.publish, pub.topic_name, pub.msg_type
        qos = pub.qos_profile
        if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            return
        counters, local, registry, context = self.counters, self.local, self, node.context
        seen = [None, []]    # the topic's inboxes last seen, and those that take from pub
        local_key, dds_key, none_key = ('local', topic), ('dds', topic), ('none', topic)

        def publish(msg) -> None:
            boxes = local(topic)
            if boxes is not seen[0]:
                seen[:] = boxes, [b for b in boxes if b.context is context
                                  and delivers(msg_type, qos, b.sub)]
            takers = seen[1]
            executor = registry.executor
            if executor is not None and type(msg) is msg_type:
                matched = pub.get_subscription_count()
                if takers and matched <= len(takers):
                    # every matched reader is local: hand the message over, no DDS
                    counters[local_key] += 1
                    registry._put(takers, msg, executor)
                    return
                if not matched and not takers:
                    counters[none_key] += 1       # nobody listens: DDS would deliver nothing
                    return
            counters[dds_key] += 1
            dds_publish(msg)

        pub.publish = publish

    # -- installation ----------------------------------------------------------------------------
    def install(self):
        """Route every rclpy Node's new publishers and subscriptions in this process through
        this registry; returns a function that undoes it."""
        from rclpy.node import Node
        originals = (Node.create_publisher, Node.create_subscription,
                     Node.destroy_subscription, Node.destroy_node)
        create_pub, create_sub, destroy_sub, destroy_node = originals
        registry = self

        def create_publisher(node, *args, **kwargs):
            pub = create_pub(node, *args, **kwargs)
            registry.wrap_publisher(node, pub)
            return pub

        def create_subscription(node, *args, **kwargs):
            sub = create_sub(node, *args, **kwargs)
            registry.add_subscription(node, sub)
            return sub

        def destroy_subscription(node, sub):
            registry.remove_subscription(sub)
            return destroy_sub(node, sub)

        def destroy(node):
            for sub in list(node.subscriptions):
                registry.remove_subscription(sub)
            return destroy_node(node)

        (Node.create_publisher, Node.create_subscription,
         Node.destroy_subscription, Node.destroy_node) = (
            create_publisher, create_subscription, destroy_subscription, destroy)

        def uninstall():
            (Node.create_publisher, Node.create_subscription,
             Node.destroy_subscription, Node.destroy_node) = originals
        return uninstall
