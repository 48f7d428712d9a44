"""Messages <-> text, producing the same text as ros2cli (rosidl_runtime_py is not installed).

- :func:`get_message` imports a message class from ``pkg/msg/Name`` or ``pkg/Name``;
- :func:`message_to_yaml` / :func:`message_to_csv`: what ``ros2 topic echo`` prints
  (block-style YAML from PyYAML, fields in .msg order, arrays as ``- item`` lists);
- :func:`set_message_fields`: fills a message from a YAML dictionary like ``ros2 topic pub``,
  including ``header: auto`` and ``stamp: now``.
"""

from __future__ import annotations

import array
import importlib
import sys
from collections import OrderedDict
from functools import partial
from typing import Any, Callable

import numpy
import yaml

try:  # the rosidl definition types name the field types (for --no-arr)
    from rosidl_parser import definition as _rosidl_def
except ImportError:  # pragma: no cover - rosidl_parser ships with the ROS wheels
    _rosidl_def = None


# ---------------------------------------------------------------------------------------------
# Interface import
# ---------------------------------------------------------------------------------------------

def split_interface_type(type_name: str, kind: str = 'msg') -> tuple[str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> ``(pkg, Name)``; ValueError when malformed."""
    parts = type_name.split('/')
    if len(parts) == 2:
        pkg, name = parts
    elif len(parts) == 3 and parts[1] == kind:
        pkg, _, name = parts
    else:
        raise ValueError(f"Invalid type '{type_name}'")
    if not pkg or not name:
        raise ValueError(f"Invalid type '{type_name}'")
    return pkg, name


def get_message(type_name: str):
    """The message class of ``type_name`` (AttributeError/ModuleNotFoundError/ValueError)."""
    pkg, name = split_interface_type(type_name, 'msg')
    module = importlib.import_module(f'{pkg}.msg')
    return getattr(module, name)


def _message_class_of(namespaced_type):
    module = importlib.import_module('.'.join(namespaced_type.namespaces))
    return getattr(module, namespaced_type.name)


def _fields(msg) -> list[tuple[str, Any]]:
    """(field name, rosidl field type) in .msg order."""
    names = list(msg.get_fields_and_field_types().keys())
    types = list(getattr(msg, 'SLOT_TYPES', [None] * len(names)))
    return list(zip(names, types))


# ---------------------------------------------------------------------------------------------
# Message -> ordered mapping -> YAML / CSV
# ---------------------------------------------------------------------------------------------

def _type_label(value_type) -> str:
    d = _rosidl_def
    if d is None:
        return 'unknown'
    if isinstance(value_type, d.BasicType):
        return value_type.typename
    if isinstance(value_type, d.AbstractWString):
        return 'wstring'
    if isinstance(value_type, d.AbstractString):
        return 'string'
    if isinstance(value_type, d.NamedType):
        return value_type.name
    if isinstance(value_type, d.NamespacedType):
        return '/'.join(value_type.namespaced_name())
    return 'unknown'


def _array_summary(value, field_type) -> str:
    """The ``--no-arr`` placeholder of an array/sequence field."""
    d = _rosidl_def
    if d is None:
        return 'unknown'
    label = _type_label(field_type.value_type)
    if isinstance(field_type, d.Array):
        return f'<array type: {label}[{field_type.size}]>'
    if isinstance(field_type, d.BoundedSequence):
        return f'<sequence type: {label}[{field_type.maximum_size}], length: {len(value)}>'
    if isinstance(field_type, d.UnboundedSequence):
        return f'<sequence type: {label}, length: {len(value)}>'
    return 'unknown'


_SEQUENCE_TYPES = (list, tuple, array.array, numpy.ndarray)


def _plain(value, field_type=None, truncate_length=None, no_arr=False, no_str=False):
    """A message field value as plain Python data (lists, str, numbers, OrderedDict)."""
    if isinstance(value, bytes):
        chars = value if truncate_length is None else value[:truncate_length]
        text = ''.join(chr(c) for c in chars)
        if truncate_length is not None and len(value) > truncate_length:
            text += '...'
        return text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, _SEQUENCE_TYPES):
        kind = tuple if isinstance(value, tuple) else list
        if no_arr and field_type is not None:
            return _array_summary(value, field_type)
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        out = [_plain(v, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
               for v in items]
        if cut:
            out.append('...')
        return kind(out)
    if isinstance(value, dict):
        mapping = OrderedDict() if isinstance(value, OrderedDict) else {}
        for k, v in value.items():
            mapping[_plain(k)] = _plain(v, truncate_length=truncate_length,
                                        no_arr=no_arr, no_str=no_str)
        return mapping
    if isinstance(value, numpy.generic):
        return value.item()
    if isinstance(value, (bool, int, float)):
        return value
    # Anything else is a nested message.
    return message_to_ordereddict(value, truncate_length=truncate_length,
                                  no_arr=no_arr, no_str=no_str)


def message_to_ordereddict(msg, *, truncate_length=None, no_arr=False, no_str=False) -> OrderedDict:
    """The fields of ``msg`` in .msg order, values converted to plain data."""
    out = OrderedDict()
    for name, field_type in _fields(msg):
        out[name] = _plain(getattr(msg, name, None), field_type,
                           truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
    return out


class _EchoDumper(yaml.Dumper):
    """PyYAML's dumper with ordered mappings kept in insertion order."""


def _represent_ordered(dumper, data):
    pairs = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.nodes.MappingNode('tag:yaml.org,2002:map', pairs)


_EchoDumper.add_representer(OrderedDict, _represent_ordered)


def message_to_yaml(msg, *, truncate_length=None, no_arr=False, no_str=False,
                    flow_style=False) -> str:
    """YAML text of a message as ``ros2 topic echo`` prints it (without the ``---``)."""
    return yaml.dump(
        message_to_ordereddict(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str),
        Dumper=_EchoDumper, allow_unicode=True, width=sys.maxsize, default_flow_style=flow_style)


def message_to_csv(msg, *, truncate_length=None, no_arr=False, no_str=False) -> str:
    """All fields, recursively, separated by commas (``ros2 topic echo --csv``)."""

    def text(value, field_type=None) -> str:
        if isinstance(value, _SEQUENCE_TYPES):
            if no_arr and field_type is not None:
                return _array_summary(value, field_type)
            parts = []
            for i, v in enumerate(value):
                if truncate_length is not None and i >= truncate_length:
                    parts.append('...')
                    break
                parts.append(text(v))
            return ','.join(parts)
        if isinstance(value, (bool, bytes, float, int, str, numpy.number)):
            if no_str and isinstance(value, str):
                value = f'<string length: <{len(value)}>>'
            elif isinstance(value, (bytes, str)):
                if truncate_length is not None and len(value) > truncate_length:
                    value = value[:truncate_length] + (b'...' if isinstance(value, bytes) else '...')
            return str(value)
        return message_to_csv(value, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)

    return ','.join(text(getattr(msg, name), ftype) for name, ftype in _fields(msg))


# ---------------------------------------------------------------------------------------------
# YAML dictionary -> message
# ---------------------------------------------------------------------------------------------

def _qualified(cls) -> str:
    return f'{cls.__module__}.{cls.__name__}'


def set_message_fields(msg, values, expand_header_auto: bool = False,
                       expand_time_now: bool = False) -> list[Callable]:
    """Fill ``msg`` from the mapping ``values`` (nested mappings for nested messages).

    With ``expand_header_auto``, ``header: auto`` leaves an empty header whose stamp is to be
    set at each publication; with ``expand_time_now``, a ``builtin_interfaces/Time`` field given
    as ``now`` likewise. Returns the setters of those stamps (call them with a Time message).
    Raises AttributeError for an unknown field, TypeError/ValueError for a value that does not
    fit its field.
    """
    setters: list[Callable] = []
    _fill(msg, values, setters, expand_header_auto, expand_time_now)
    return setters


def _fill(msg, values, setters, header_auto, time_now) -> None:
    if not hasattr(values, 'items'):
        raise TypeError(
            f"Value '{values}' is expected to be a dictionary but is a {type(values).__name__}")
    slot_types = dict(_fields(msg))
    for name, given in values.items():
        if name not in slot_types:
            raise AttributeError(
                f"'{type(msg).__name__}' object has no attribute '{name}'")
        current = getattr(msg, name)
        cls = type(current)
        qualified = _qualified(cls)
        if cls is array.array:
            value = array.array(current.typecode, given)
        elif cls is numpy.ndarray:
            value = numpy.array(given, dtype=current.dtype)
        elif type(given) is cls:
            value = given
        elif qualified == 'std_msgs.msg._header.Header' and given == 'auto' and header_auto:
            setters.append(partial(setattr, current, 'stamp'))
            continue
        elif qualified == 'builtin_interfaces.msg._time.Time' and given == 'now' and time_now:
            setters.append(partial(setattr, msg, name))
            continue
        else:
            try:
                value = cls(given)
            except TypeError:
                value = cls()
                _fill(value, given, setters, header_auto, time_now)
        field_type = slot_types[name]
        d = _rosidl_def
        if (d is not None and isinstance(field_type, d.AbstractNestedType)
                and isinstance(field_type.value_type, d.NamespacedType)):
            element_cls = _message_class_of(field_type.value_type)
            for i in range(len(value)):
                element = element_cls()
                _fill(element, value[i], setters, header_auto, time_now)
                value[i] = element
        setattr(msg, name, value)
