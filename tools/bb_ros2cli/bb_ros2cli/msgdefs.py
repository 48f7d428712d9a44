"""ROS 2 message classes and their full text definitions, as rosbag2 stores them in MCAP.

Shared by ``ros2 bag`` and the launcher's recorder (``ros2_ws/src/bb_bringup/bb_bringup/launcher``).

A ``ros2msg`` schema is the message's own ``.msg`` text followed by the text of every message it
depends on (recursively, each once, in order of first use), each dependency introduced by a line
of 80 ``=`` and a line ``MSG: pkg/Name``. The ``.msg`` files come from the ament index
(``<prefix>/share/<pkg>/msg/<Name>.msg``), which is where rosbag2 reads them too.
"""

from __future__ import annotations

import functools
import importlib
import os
import re

SEPARATOR = '=' * 80
PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'})


def split_type(type_name: str) -> tuple[str, str]:
    """``'sensor_msgs/msg/Imu'`` or ``'sensor_msgs/Imu'`` -> ``('sensor_msgs', 'Imu')``."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f'not a ROS 2 message type name: {type_name!r} (expected pkg/msg/Name)')


def full_name(type_name: str) -> str:
    """Canonical ``pkg/msg/Name``."""
    pkg, name = split_type(type_name)
    return f'{pkg}/msg/{name}'


def import_message(type_name: str):
    """The Python class of a message type (``'std_msgs/msg/Float64'`` -> ``Float64``)."""
    pkg, name = split_type(type_name)
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _prefixes() -> list[str]:
    return [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]


@functools.lru_cache(maxsize=None)
def msg_file_text(pkg: str, name: str) -> str:
    """The text of ``share/<pkg>/msg/<name>.msg`` from the first prefix that has it."""
    for prefix in _prefixes():
        path = os.path.join(prefix, 'share', pkg, 'msg', f'{name}.msg')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                return f.read()
    raise FileNotFoundError(
        f'{pkg}/msg/{name}.msg not found under AMENT_PREFIX_PATH (source scripts/env.sh)')


def field_types(pkg: str, text: str) -> list[tuple[str, str]]:
    """The (pkg, Name) of every non-primitive field type in a ``.msg`` text, in order."""
    deps = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]  # constants (``uint8 FOO=1``) are primitive: skipped below
        base = re.sub(r'\[.*\]$', '', token)        # float64[9], Foo[], Foo[<=3]
        base = re.sub(r'<=\d+$', '', base)           # string<=10
        if base in PRIMITIVES:
            continue
        if '/' in base:
            dpkg, dname = split_type(base)
        else:
            dpkg, dname = pkg, base
        deps.append((dpkg, dname))
    return deps


@functools.lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The concatenated definition of ``type_name`` with all its dependencies (rosbag2 format)."""
    pkg, name = split_type(type_name)
    root = msg_file_text(pkg, name)
    seen = {(pkg, name)}
    order = []
    queue = field_types(pkg, root)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        order.append(dep)
        queue.extend(field_types(dep[0], msg_file_text(*dep)))
    parts = [root]
    for dpkg, dname in order:
        text = msg_file_text(dpkg, dname)
        parts.append(f'{SEPARATOR}\nMSG: {dpkg}/{dname}\n{text}')
    return '\n'.join(parts)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The type's ``RIHS01_...`` hash (rosidl's ``share/<pkg>/msg/<Name>.json``), or ``''``."""
    import json
    pkg, name = split_type(type_name)
    for prefix in _prefixes():
        path = os.path.join(prefix, 'share', pkg, 'msg', f'{name}.json')
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                hashes = json.load(f).get('type_hashes', [])
            for entry in hashes:
                if entry.get('type_name') == f'{pkg}/msg/{name}':
                    return entry.get('hash_string', '')
    return ''
