"""rosbag2's MCAP bag layout: writing and reading a bag folder (``metadata.yaml`` + ``.mcap``).

Shared by ``ros2 bag record/info/play`` and the launcher's ``--record`` (``ros2_ws/src/bb_bringup/bb_bringup/launcher``).
A bag is a folder holding one MCAP file and rosbag2's ``metadata.yaml`` (version 9, Jazzy).

- :class:`McapWriter`: one MCAP file with ROS 2 (cdr) message encoding, as rosbag2's MCAP
  storage writes one: a ``ros2msg`` schema with the full definition
  (:func:`bb_ros2cli.msgdefs.full_definition`), channel metadata ``offered_qos_profiles`` and
  ``topic_type_hash``, raw CDR bytes as they came off the wire, integer nanoseconds. The chunk
  in progress is written out at least every ``flush_period`` seconds (wall time), so a process
  killed outright leaves a file readable up to its last flushed chunk.
- :class:`BagWriter`: the folder: refuses one that exists (unless ``overwrite``), writes
  ``metadata.yaml`` at the start, every ``METADATA_PERIOD`` s and on close, so a recording cut
  by Ctrl-C or SIGTERM (closed by its context manager) is a finished bag, and even a killed
  one is a bag that ``ros2 bag info`` reads (its counts up to the last rewrite).
- :func:`read_metadata`, :func:`format_info`: ``ros2 bag info``'s text (rosbag2_py's
  ``format_bag_metadata.cpp``).

No rclpy here: QoS profiles are plain dicts (:func:`qos_dict`).
"""

from __future__ import annotations

import os
import time

import yaml
from mcap.writer import CompressionType, Writer

from bb_ros2cli.msgdefs import full_definition, full_name, type_hash

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9          # rosbag2 Jazzy
STORAGE_ID = 'mcap'
ROS_DISTRO = 'jazzy'
METADATA_PERIOD = 5.0         # s between rewrites of metadata.yaml while recording
INFINITE = {'sec': 9223372036, 'nsec': 854775807}   # rosbag2 v9's "infinite" duration


class BagExists(RuntimeError):
    """The output folder exists (rosbag2: ``Output folder '...' already exists.``)."""


def qos_dict(reliable: bool = True, transient_local: bool = False, depth: int = 0,
             history: str = 'unknown') -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) stores it."""
    return {'history': history, 'depth': int(depth),
            'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient_local else 'volatile',
            'deadline': dict(INFINITE), 'lifespan': dict(INFINITE), 'liveliness': 'automatic',
            'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


class _Dumper(yaml.SafeDumper):
    """yaml-cpp's block style as rosbag2 writes it: sequences indented under their key,
    empty strings as ``""``, null as ``~``."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


_Dumper.add_representer(type(None),
                        lambda d, _: d.represent_scalar('tag:yaml.org,2002:null', '~'))
_Dumper.add_representer(str, lambda d, s: d.represent_scalar(
    'tag:yaml.org,2002:str', s, style='"' if s == '' else None))


def to_yaml(data) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     width=1 << 16)


class McapWriter:
    """Write raw CDR messages of many topics into one MCAP file (see the module docstring)."""

    def __init__(self, path: str, compression: str = 'zstd', flush_period: float = 1.0):
        self.path = path
        self.flush_period = flush_period
        self._flushed_at = time.monotonic()
        self._file = open(path, 'wb')
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._file, compression=comp)
        self._writer.start(profile='ros2', library='balancebot bb_ros2cli')
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self.types: dict[str, str] = {}
        self.qos: dict[str, list] = {}
        self.counts: dict[str, int] = {}
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self._closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos=None) -> None:
        """Declare a channel (idempotent). ``offered_qos``: a list of :func:`qos_dict`
        (one per publisher), or rosbag2's YAML text of it."""
        if topic in self._channels:
            return
        type_name = full_name(type_name)
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=full_definition(type_name).encode('utf-8'))
        if isinstance(offered_qos, str):
            offered_qos = yaml.safe_load(offered_qos) or []
        self.qos[topic] = list(offered_qos or [])
        metadata = {'offered_qos_profiles': to_yaml(self.qos[topic]) if self.qos[topic] else '',
                    'topic_type_hash': type_hash(type_name)}
        self._channels[topic] = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata=metadata)
        self._sequence[topic] = 0
        self.types[topic] = type_name
        self.counts[topic] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialised message of a declared topic."""
        if self._closed:
            return
        log_time_ns = int(log_time_ns)
        self._sequence[topic] += 1
        self.counts[topic] += 1
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns, log_time_ns)
        self.last_ns = log_time_ns if self.last_ns is None else max(self.last_ns, log_time_ns)
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=log_time_ns, data=bytes(data),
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
            self._file.flush()
            self._flushed_at = time.monotonic()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def metadata(files: list[str], types: dict, qos: dict, counts: dict, first_ns, last_ns) -> dict:
    """rosbag2's ``metadata.yaml`` content (version 9) of one-file MCAP bag."""
    start = int(first_ns or 0)
    duration = int((last_ns or 0) - start) if first_ns is not None else 0
    total = sum(counts.values())
    topics = [{'topic_metadata': {'name': t, 'type': types[t], 'serialization_format': 'cdr',
                                  'offered_qos_profiles': qos.get(t, []),
                                  'type_description_hash': type_hash(types[t])},
               'message_count': counts.get(t, 0)} for t in types]
    return {'rosbag2_bagfile_information': {
        'version': METADATA_VERSION, 'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total, 'topics_with_message_count': topics,
        'compression_format': '', 'compression_mode': '',
        'relative_file_paths': list(files),
        'files': [{'path': f, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}
                  for f in files],
        'custom_data': None, 'ros_distro': ROS_DISTRO}}


def prepare_folder(folder: str, overwrite: bool = False) -> None:
    """Create ``folder`` for a new bag. An existing one is refused (:class:`BagExists`) unless
    ``overwrite``, and then only if it holds nothing but a bag (metadata.yaml, ``*.mcap``):
    overwriting never deletes anything else."""
    reason = refusal(folder, overwrite)
    if reason:
        raise BagExists(reason)
    if os.path.isdir(folder):
        for name in os.listdir(folder):
            os.remove(os.path.join(folder, name))
    os.makedirs(folder, exist_ok=True)


def refusal(folder: str, overwrite: bool = False) -> str | None:
    """Why ``folder`` cannot become a new bag (see :func:`prepare_folder`), or None."""
    if os.path.isdir(folder):
        if not overwrite:
            return f"Output folder '{folder}' already exists."
        others = [n for n in os.listdir(folder)
                  if n != METADATA_FILE and not (n.endswith('.mcap') or n.endswith('.tmp'))
                  or not os.path.isfile(os.path.join(folder, n))]
        if others:
            return (f"Output folder '{folder}' already exists and is not a bag "
                    f"(it holds {others[0]!r}); not overwritten.")
    elif os.path.exists(folder):
        return f"Output folder '{folder}' already exists."
    return None


class BagWriter(McapWriter):
    """A bag folder: ``folder/<file_name>`` (default ``<folder name>_0.mcap``, as rosbag2) and
    ``folder/metadata.yaml``, written at the start, rewritten at the first flush after every
    ``metadata_period`` seconds (PyYAML costs ~18 ms for 16 topics here) and on close."""

    def __init__(self, folder: str, file_name: str | None = None, overwrite: bool = False,
                 compression: str = 'zstd', flush_period: float = 1.0,
                 metadata_period: float = METADATA_PERIOD):
        folder = os.path.normpath(folder)
        prepare_folder(folder, overwrite)
        self.folder = folder
        self.file_name = file_name or f'{os.path.basename(os.path.abspath(folder))}_0.mcap'
        super().__init__(os.path.join(folder, self.file_name), compression, flush_period)
        self.metadata_period = metadata_period
        self.write_metadata()

    def write_metadata(self) -> None:
        self._metadata_at = time.monotonic()
        text = to_yaml(metadata([self.file_name], self.types, self.qos, self.counts,
                                self.first_ns, self.last_ns))
        tmp = os.path.join(self.folder, METADATA_FILE + '.tmp')
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(text)
        os.replace(tmp, os.path.join(self.folder, METADATA_FILE))

    def flush(self) -> None:
        if not self._closed:
            super().flush()
            if time.monotonic() - self._metadata_at >= self.metadata_period:
                self.write_metadata()

    def close(self) -> None:
        if not self._closed:
            try:
                super().close()
            finally:
                self.write_metadata()


# -- reading ------------------------------------------------------------------------------------
def mcap_files(bag_path: str) -> list[str]:
    """The MCAP file(s) of a bag: the folder's (from metadata.yaml, else ``*.mcap``), or the
    path itself if it is a file."""
    if os.path.isfile(bag_path):
        return [bag_path]
    meta_path = os.path.join(bag_path, METADATA_FILE)
    if os.path.isfile(meta_path):
        with open(meta_path, encoding='utf-8') as f:
            info = (yaml.safe_load(f) or {}).get('rosbag2_bagfile_information', {})
        files = [os.path.join(bag_path, p) for p in info.get('relative_file_paths', [])]
        if files:
            return files
    return sorted(os.path.join(bag_path, n) for n in os.listdir(bag_path) if n.endswith('.mcap'))


def _metadata_from_mcap(path: str) -> dict:
    """metadata.yaml's content computed from an MCAP file's summary (rosbag2 does this for a
    bag without metadata.yaml, or a single file)."""
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    if summary is None or summary.statistics is None:
        raise ValueError(f"'{path}' is not a finished MCAP file (no summary)")
    st = summary.statistics
    types, qos, counts = {}, {}, {}
    for cid, ch in sorted(summary.channels.items()):
        types[ch.topic] = summary.schemas[ch.schema_id].name
        qos[ch.topic] = yaml.safe_load(ch.metadata.get('offered_qos_profiles', '') or '') or []
        counts[ch.topic] = st.channel_message_counts.get(cid, 0)
    first = st.message_start_time if st.message_count else None
    return metadata([os.path.basename(path)], types, qos, counts, first, st.message_end_time)


def read_metadata(bag_path: str) -> dict:
    """The ``rosbag2_bagfile_information`` of a bag folder (its metadata.yaml, else computed
    from its MCAP file) or of one MCAP file. Raises ``ValueError`` for anything else."""
    meta_path = os.path.join(bag_path, METADATA_FILE)
    if os.path.isdir(bag_path) and os.path.isfile(meta_path):
        with open(meta_path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
        if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
            raise ValueError(f"'{meta_path}' is not a rosbag2 metadata file")
        return data['rosbag2_bagfile_information']
    files = mcap_files(bag_path) if os.path.isdir(bag_path) else [bag_path]
    if not files or not files[0].endswith('.mcap'):
        raise ValueError(f"No storage could be initialized from the inputs: '{bag_path}' "
                         'is neither a bag folder nor an MCAP file.')
    try:
        return _metadata_from_mcap(files[0])['rosbag2_bagfile_information']
    except Exception as e:  # noqa: BLE001 - mcap raises several kinds for a bad file
        raise ValueError(f"Could not read '{files[0]}': {e}") from e


def bag_size(bag_path: str) -> int:
    if os.path.isfile(bag_path):
        return os.path.getsize(bag_path)
    return sum(os.path.getsize(os.path.join(bag_path, n)) for n in os.listdir(bag_path)
               if os.path.isfile(os.path.join(bag_path, n)))


def format_file_size(size: int) -> str:
    """rosbag2's: B, KiB, MiB, ... (no decimal for bytes, one otherwise)."""
    units = ('B', 'KiB', 'MiB', 'GiB', 'TiB')
    value, index = float(size), 0
    while value >= 1024 and index < 4:
        value /= 1024
        index += 1
    return f'{value:.0f} {units[index]}' if index == 0 else f'{value:.1f} {units[index]}'


def _time_in_sec(ns: int) -> str:
    return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def format_time_point(ns: int) -> str:
    """``Dec 15 2026 01:02:03.123456789 (1765760523.123456789)``, local time as rosbag2."""
    tm = time.localtime(ns // 1_000_000_000)
    return (f"{time.strftime('%b %e %Y', tm)} {time.strftime('%H:%M:%S', tm)}."
            f'{ns % 1_000_000_000:09d} ({_time_in_sec(ns)})')


def _is_service_event_topic(name: str, type_name: str) -> bool:
    return '/srv/' in type_name and type_name.endswith('_Event') and \
        name.endswith('/_service_event')


def format_info(info: dict, size: int) -> str:
    """``ros2 bag info``'s text (what it prints, its final newline left to print())."""
    indent = ' ' * 19
    start = int(info['starting_time']['nanoseconds_since_epoch'])
    duration = int(info['duration']['nanoseconds'])
    topics = [t for t in info.get('topics_with_message_count', [])
              if not _is_service_event_topic(t['topic_metadata']['name'],
                                             t['topic_metadata']['type'])]
    services = [t for t in info.get('topics_with_message_count', []) if t not in topics]
    files = info.get('relative_file_paths', [])
    service_events = sum(s['message_count'] for s in services)
    lines = ['', 'Files:             ' + ('\n' + indent).join(files),
             f'Bag size:          {format_file_size(size)}',
             f"Storage id:        {info.get('storage_identifier', '')}",
             f"ROS Distro:        {info.get('ros_distro') or 'unknown'}",
             f'Duration:          {_time_in_sec(duration)}s',
             f'Start:             {format_time_point(start)}',
             f'End:               {format_time_point(start + duration)}',
             f"Messages:          {info['message_count'] - service_events}"]
    rows = [f"Topic: {t['topic_metadata']['name']} | Type: {t['topic_metadata']['type']} | "
            f"Count: {t['message_count']} | Serialization Format: "
            f"{t['topic_metadata']['serialization_format']}" for t in topics]
    lines.append('Topic information: ' + ('\n' + indent).join(rows))
    lines.append(f'Service:           {len(services)}')
    text = '\n'.join(lines) + '\nService information: '
    if services:
        srows = [f"Service: {s['topic_metadata']['name'][:-len('/_service_event')]} | Type: "
                 f"{s['topic_metadata']['type'][:-len('_Event')]} | Event Count: "
                 f"{s['message_count']} | Serialization Format: "
                 f"{s['topic_metadata']['serialization_format']}" for s in services]
        text += ('\n' + ' ' * 21).join(srows) + '\n'
    return text
