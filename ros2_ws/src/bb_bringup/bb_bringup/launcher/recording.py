"""Reading a balancebot recording back (for plots, tests and your own analysis).

A recording is a bag folder (``--record out/run.mcap`` writes ``out/run/``, see
:mod:`bb_bringup.launcher.recorder`); every function here takes the folder, the MCAP file in it, or the
path given to ``--record`` (:func:`resolve`).

Uses ``mcap_ros2.reader`` (mcap-ros2-support), a reader independent of the writer, which decodes
each message from the ``ros2msg`` schema stored in the file.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass


def resolve(path: str) -> str:
    """The MCAP file of a recording named by its bag folder, its MCAP file, or the path that
    was given to ``--record``."""
    import os
    from bb_bringup.launcher.recorder import mcap_path
    from bb_ros2cli.bagfile import mcap_files
    if os.path.isdir(path):
        files = mcap_files(path)
        if not files:
            raise FileNotFoundError(f'{path}: a folder without an MCAP file')
        return files[0]
    if not os.path.exists(path) and os.path.exists(mcap_path(path)):
        return mcap_path(path)
    return path


@dataclass
class Record:
    log_time: float       # s (sim time at which the launcher received the message)
    publish_time: float   # s (header stamp where the message has one, else log_time)
    msg: object           # the decoded message (attribute access like the ROS message)


def load(path: str, topics=None) -> dict[str, list[Record]]:
    """{topic: [Record, ...]} in log-time order.

    A file that was never finished (its writer was killed) has no summary and no index: it is
    then read from the start up to its last complete chunk (:func:`load_unfinished`).
    """
    from mcap.exceptions import McapError
    from mcap_ros2.reader import read_ros2_messages
    path = resolve(path)
    out: dict[str, list[Record]] = defaultdict(list)
    try:
        for m in read_ros2_messages(path, topics=topics):
            out[m.channel.topic].append(Record(m.log_time_ns * 1e-9, m.publish_time_ns * 1e-9,
                                               m.ros_msg))
    except (McapError, EOFError, ValueError):
        return load_unfinished(path, topics)
    return dict(out)


def load_unfinished(path: str, topics=None) -> dict[str, list[Record]]:
    """Every message of the complete chunks of an MCAP file read as a stream (in file order,
    each topic sorted by log time), stopping quietly where the file ends mid-record."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory
    out: dict[str, list[Record]] = defaultdict(list)
    with open(resolve(path), 'rb') as f:
        reader = NonSeekingReader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        try:
            for _schema, channel, message, msg in reader.iter_decoded_messages(
                    topics=topics, log_time_order=False):
                out[channel.topic].append(Record(message.log_time * 1e-9,
                                                 message.publish_time * 1e-9, msg))
        except (McapError, EOFError, ValueError):
            pass   # the unfinished tail
    for records in out.values():
        records.sort(key=lambda r: r.log_time)
    return dict(out)


def is_finished(path: str) -> bool:
    """True if the file has its footer and summary (closed by its writer)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    try:
        with open(resolve(path), 'rb') as f:
            return make_reader(f).get_summary() is not None
    except (McapError, EOFError, ValueError):
        return False


def channel_types(path: str) -> dict[str, str]:
    """{topic: schema name} of every channel in the file."""
    from mcap.reader import make_reader
    with open(resolve(path), 'rb') as f:
        summary = make_reader(f).get_summary()
    return {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}


def stamp(msg) -> float:
    """A message's header stamp in seconds."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
