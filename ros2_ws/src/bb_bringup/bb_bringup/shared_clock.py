"""One ``/clock`` subscription for every node of a component container.

rclpy gives each node with ``use_sim_time`` a ``TimeSource`` of its own, with its own
``/clock`` subscription: in a container of four such nodes every ``/clock`` message is taken
(or handed over) four times, converted four times and made into four ``Time`` objects, each
period. :class:`SharedClock` takes over the nodes' time sources (:meth:`add`, once a node is
built): their own subscriptions go, and one subscription (on the first node whose time source
needs it, with rclpy's QoS for it) sets the time of every clock of every time source that has
ROS time active. Each node's ``use_sim_time`` parameter still works as before: set false, that
node's clocks follow the system time (its time source no longer takes the shared time); set
true again, they follow ``/clock`` again from its next message. Only the graph differs: the
container's nodes but the first show no ``/clock`` subscription of their own.
"""

from __future__ import annotations

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rclpy.time_source import CLOCK_TOPIC
from rosgraph_msgs.msg import Clock

#: rclpy's own QoS of a time source's /clock subscription (rclpy.time_source)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class SharedClock:
    """The time sources of several nodes of one process behind one ``/clock`` subscription."""

    def __init__(self):
        self._sources = []          # the nodes' rclpy TimeSources, in the order added
        self.subscription = None    # the one /clock subscription (on its first user's node)
        self._host = None           # the node that subscription belongs to

    def add(self, node) -> None:
        """Take ``node``'s time source over: its own /clock subscription goes, the shared
        one serves it whenever its ROS time is active (now or after a parameter change)."""
        source = node._time_source
        if source._clock_sub is not None:
            node.destroy_subscription(source._clock_sub)
            source._clock_sub = None
        # what the time source calls when its ROS time becomes active (rclpy's own method
        # would create the node's own subscription); the node by the time source's weak
        # reference, as rclpy's, not a cycle through the node
        def subscribe() -> None:
            owner = source._get_node()
            if owner is not None:
                self._subscribe(owner)

        source._subscribe_to_clock_topic = subscribe
        self._sources.append(source)
        if source.ros_time_is_active:
            self._subscribe(node)

    def remove(self, node) -> None:
        """Stop serving ``node`` (before it is destroyed)."""
        self._sources = [s for s in self._sources if s._get_node() is not node]
        if self.subscription is not None and self._host is node:
            node.destroy_subscription(self.subscription)
            self.subscription = None
            host = next((s._get_node() for s in self._sources if s.ros_time_is_active), None)
            if host is not None:
                self._subscribe(host)

    def _subscribe(self, node) -> None:
        if self.subscription is None:
            self._host = node
            self.subscription = node.create_subscription(Clock, CLOCK_TOPIC, self._on_clock,
                                                         CLOCK_QOS)

    def _on_clock(self, msg: Clock) -> None:
        """What each time source's ``clock_callback`` does, with one ``Time`` for all."""
        time = Time.from_msg(msg.clock)
        for source in self._sources:
            if source._ros_time_is_active:
                source._last_time_set = time
                for clock in source._associated_clocks:
                    clock.set_ros_time_override(time)
