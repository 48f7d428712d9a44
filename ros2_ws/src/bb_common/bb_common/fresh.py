"""New ROS messages at a fraction of the generated constructor's cost, for the hot callbacks.

A rosidl-generated ``__init__`` (``sensor_msgs/Imu()``: 7 us here) imports its field types,
builds every nested message through its own ``__init__`` and passes each field through its
property setter. :func:`factory` ``(cls)`` returns a function that makes the same default
message (equal to ``cls()``, field by field, of the same types) in about a third of that: it
copies a template made once by ``cls()`` into a new object's slots (nested messages made the
same way, arrays copied, immutable values shared). The result is an ordinary message of that
class: fields set, compared, published and serialised as any other.
"""

from __future__ import annotations

import array

import numpy

_IMMUTABLE = (bool, int, float, str, bytes, type(None))


def _is_message(value) -> bool:
    return hasattr(type(value), '_fields_and_field_types') and hasattr(value, '__slots__')


def factory(cls):
    """A function returning a new default ``cls`` message, equal to ``cls()``."""
    template = cls()
    env = {'new': object.__new__, 'cls': cls}
    lines = ['def make():', '    m = new(cls)']
    for i, slot in enumerate(cls.__slots__):
        value = getattr(template, slot)
        name = f'v{i}'
        env[name] = value
        if _is_message(value):
            env[name] = factory(type(value))
            expr = f'{name}()'
        elif isinstance(value, numpy.ndarray):
            expr = f'{name}.copy()'
        elif isinstance(value, array.array):
            expr = f'{name}[:]'
        elif isinstance(value, list):
            if value:
                raise TypeError(f'{cls.__name__}.{slot}: a non-empty default list')
            expr = '[]'
        elif isinstance(value, _IMMUTABLE):
            expr = name
        else:
            raise TypeError(f'{cls.__name__}.{slot}: cannot copy a {type(value).__name__}')
        lines.append(f'    m.{slot} = {expr}')
    lines.append('    return m')
    exec('\n'.join(lines), env)   # noqa: S102 - generated from the class's own slots
    make = env['make']
    make.__name__ = make.__qualname__ = f'new_{cls.__name__}'
    return make
