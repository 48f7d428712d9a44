"""Reading a balancebot recording back (for plots, tests and your own analysis).

Uses ``mcap_ros2.reader`` (mcap-ros2-support), a reader independent of the writer, which decodes
each message from the ``ros2msg`` schema stored in the file.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass


@dataclass
class Record:
    log_time: float       # s (sim time at which the launcher received the message)
    publish_time: float   # s (header stamp where the message has one, else log_time)
    msg: object           # the decoded message (attribute access like the ROS message)


def load(path: str, topics=None) -> dict[str, list[Record]]:
    """{topic: [Record, ...]} in log-time order."""
    from mcap_ros2.reader import read_ros2_messages
    out: dict[str, list[Record]] = defaultdict(list)
    for m in read_ros2_messages(path, topics=topics):
        out[m.channel.topic].append(Record(m.log_time_ns * 1e-9, m.publish_time_ns * 1e-9,
                                           m.ros_msg))
    return dict(out)


def channel_types(path: str) -> dict[str, str]:
    """{topic: schema name} of every channel in the file."""
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    return {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}


def stamp(msg) -> float:
    """A message's header stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
