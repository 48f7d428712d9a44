"""An MCAP recording with ROS 2 message encoding, written as rosbag2 writes one.

Channels carry ``message_encoding='cdr'`` and a ``ros2msg`` schema holding the full definition
(:func:`bb_launch.msgdefs.full_definition`), so ``ros2 bag info/play``, Foxglove and the
``mcap-ros2-support`` / ``rosbags`` readers can decode it. Messages are the raw CDR bytes as they
came off the wire (no re-serialisation). Times are integer nanoseconds.

Use as a context manager: the file is finished (summary, index) on exit, also on an exception,
so a run interrupted by Ctrl-C leaves a readable file. The chunk in progress is closed and
written out at least every ``flush_period`` seconds (wall time), so a process killed outright
(SIGKILL) leaves a file readable up to its last flushed chunk (``bb_launch.recording.load``
reads such a file; ``mcap recover`` makes it a finished one).
"""

from __future__ import annotations

import time

from mcap.writer import CompressionType, Writer

from bb_launch.msgdefs import full_definition, full_name


class McapRecorder:
    """Write raw CDR messages of many topics into one MCAP file."""

    def __init__(self, path: str, compression: str = 'zstd', flush_period: float = 1.0):
        self.path = path
        self.flush_period = flush_period
        self._flushed_at = time.monotonic()
        self._file = open(path, 'wb')
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._file, compression=comp)
        self._writer.start(profile='ros2', library='balancebot bb_launch')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: str = '') -> None:
        """Declare a channel (idempotent). ``offered_qos`` is rosbag2's YAML QoS metadata."""
        if topic in self._channels:
            return
        type_name = full_name(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=full_definition(type_name).encode('utf-8'))
        metadata = {'offered_qos_profiles': offered_qos} if offered_qos else {}
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata=metadata)
        self._sequence[topic] = 0
        self.counts[topic] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialised message of a declared topic."""
        if self._closed:
            return
        self._sequence[topic] += 1
        self.counts[topic] += 1
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=int(log_time_ns), data=bytes(data),
            publish_time=int(publish_time_ns), sequence=self._sequence[topic])
        self.maybe_flush()

    def maybe_flush(self) -> None:
        """:meth:`flush` if the last one is older than ``flush_period``."""
        if time.monotonic() - self._flushed_at > self.flush_period:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written to the OS."""
        if not self._closed:
            self._writer.flush()
            self._flushed_at = time.monotonic()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> 'McapRecorder':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
