"""The one way a balancebot node's parameters are written down: a table (no rclpy).

Each node keeps a :class:`ParamTable` near its code: one :class:`Param` per parameter (name,
type, default, range or choices, description, unit, read-only or dynamic). From the table follow

- the ``ParameterDescriptor`` of every parameter, with its range, so ``ros2 param describe``
  shows it (:mod:`bb_common.node_params`, the rclpy side);
- the validation, with the reason, of a value (:meth:`Param.problem`) and of a whole set of
  values (:meth:`ParamTable.problem`: every value, then the table's cross-check hook
  ``validate(values) -> reason | None``), used alike at start-up and on every
  ``set_parameters``;
- the check against the package's ``config/*.yaml`` (:func:`yaml_problems`): every key of the
  file is in the table and every default of the table equals the file's.

Types are ROS parameter types: ``bool``, ``int``, ``double``, ``string``, ``int[]``,
``double[]``, ``string[]``, or ``any`` (dynamically typed, e.g. an array that may be empty).
A ``double`` accepts an ``int`` in the pure check (rclpy never hands one to a double parameter).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable, Mapping

TYPES = ('bool', 'int', 'double', 'string', 'int[]', 'double[]', 'string[]', 'any')


def type_of(value) -> str | None:
    """The ROS parameter type of a Python value (``None``: an empty list, or not a parameter)."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, str):
        return 'string'
    if isinstance(value, (list, tuple)) and value:
        inner = {type_of(v) for v in value}
        if len(inner) == 1 and next(iter(inner)) in ('int', 'double', 'string'):
            return f'{inner.pop()}[]'
    return None


def plain(value):
    """A parameter value as plain Python: arrays (rclpy's ``array.array``, tuples) as lists."""
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        return value
    return list(value.tolist() if hasattr(value, 'tolist') else value)


def _is_number(value, integer: bool) -> bool:
    if isinstance(value, bool):
        return False
    return isinstance(value, int) if integer else isinstance(value, (int, float))


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter of a node.

    ``range`` ``(low, high)`` (inclusive; ``math.inf`` for none) bounds a number, or each
    element of a number array; ``positive`` refuses 0 and below even where the range starts at
    0; ``choices`` are the values a string may take; ``length`` is the exact length of an
    array; ``check(value) -> reason | None`` is a further rule of this one value. ``read_only``
    parameters are fixed after start-up (topics, rates, devices); the others are dynamic.
    ``yaml=False`` marks a parameter that the package's YAML leaves out on purpose (e.g. one
    chosen by the executable).
    """

    name: str
    default: object
    description: str
    unit: str = ''
    range: tuple | None = None
    choices: tuple | None = None
    read_only: bool = False
    positive: bool = False
    length: int | None = None
    check: Callable[[object], str | None] | None = None
    type: str = ''
    yaml: bool = True

    def __post_init__(self) -> None:
        kind = self.type or type_of(self.default)
        if kind not in TYPES:
            raise TypeError(f'parameter {self.name}: give the type of default {self.default!r}')
        object.__setattr__(self, 'type', kind)
        object.__setattr__(self, 'default', plain(self.default))
        problem = self.problem(self.default)
        if problem:
            raise ValueError(f'the default of {problem}')

    @property
    def text(self) -> str:
        """The description with the unit, as ``ros2 param describe`` shows it."""
        return f'{self.description} [{self.unit}]' if self.unit else self.description

    def bounds(self) -> str:
        """The allowed numbers in words: ``> 0``, ``>= 0``, ``in [0.01, 3600.0]``, or ''."""
        low, high = self.range if self.range else (-math.inf, math.inf)
        if self.positive and low <= 0 and high == math.inf:
            return '> 0'
        if high == math.inf and low > -math.inf:
            return f'>= {low}'
        if self.range:
            return f'in [{low}, {high}]'
        return ''

    def _number_problem(self, value, integer: bool) -> str | None:
        name = self.name
        if not _is_number(value, integer):
            return f'{name} must be {"an integer" if integer else "a number"}, got {value!r}'
        if not math.isfinite(value):
            return f'{name} must be finite, got {value!r}'
        if self.positive and not value > 0:
            return f'{name} must be > 0, got {value!r}'
        if self.range and not self.range[0] <= value <= self.range[1]:
            return f'{name} must be {self.bounds()}, got {value!r}'
        return None

    def problem(self, value) -> str | None:
        """Why ``value`` is refused for this parameter, or ``None`` when it is acceptable."""
        name, kind = self.name, self.type
        value = plain(value)
        if kind == 'bool' and not isinstance(value, bool):
            return f'{name} must be a bool, got {value!r}'
        if kind == 'string':
            if not isinstance(value, str):
                return f'{name} must be a string, got {value!r}'
            if self.choices is not None and value not in self.choices:
                return f'{name} must be one of {", ".join(self.choices)}, got {value!r}'
        if kind in ('int', 'double'):
            reason = self._number_problem(value, kind == 'int')
            if reason:
                return reason
        if kind.endswith('[]'):
            reason = self._array_problem(value, kind[:-2])
            if reason:
                return reason
        return self.check(value) if self.check is not None else None

    def _array_problem(self, value, inner: str) -> str | None:
        name = self.name
        if not isinstance(value, list):
            return f'{name} must be an array of {inner}, got {value!r}'
        if inner == 'string':
            ok = all(isinstance(v, str) for v in value)
        else:
            ok = all(_is_number(v, inner == 'int') and math.isfinite(v)
                     and (not self.positive or v > 0)
                     and (not self.range or self.range[0] <= v <= self.range[1])
                     for v in value)
        if ok and (self.length is None or len(value) == self.length):
            return None
        count = f'{self.length} ' if self.length is not None else ''
        what = {'string': 'strings', 'int': 'integers', 'double': 'finite numbers'}[inner]
        bounds = f' {self.bounds()}' if inner != 'string' and self.bounds() else ''
        return f'{name} must be {count}{what}{bounds}, got {value!r}'


class ParamTable:
    """The parameters of one node, in order, and the cross-check of their values together.

    ``validate(values) -> reason | None`` (optional) sees all values at once (a dict name ->
    value) after each of them passed its own check: the place for rules between parameters
    (``rearm_angle < fall_angle``) and for building a core's configuration, whose
    ``ValueError`` is the reason.
    """

    def __init__(self, params: Iterable[Param],
                 validate: Callable[[dict], str | None] | None = None):
        self.params = {}
        for p in params:
            if p.name in self.params:
                raise ValueError(f'parameter {p.name} twice in one table')
            self.params[p.name] = p
        self.validate = validate

    def __iter__(self):
        return iter(self.params.values())

    def __contains__(self, name) -> bool:
        return name in self.params

    def __getitem__(self, name) -> Param:
        return self.params[name]

    def __len__(self) -> int:
        return len(self.params)

    def names(self) -> tuple:
        return tuple(self.params)

    def defaults(self) -> dict:
        return {p.name: p.default for p in self}

    def with_defaults(self, defaults: Mapping) -> 'ParamTable':
        """The same table with other defaults (e.g. the one an executable chooses)."""
        unknown = sorted(set(defaults) - set(self.params))
        if unknown:
            raise KeyError(f'not parameters of the table: {", ".join(unknown)}')
        return ParamTable((dataclasses.replace(p, default=defaults[p.name])
                           if p.name in defaults else p for p in self), self.validate)

    def problem(self, values: Mapping, changed: Iterable[str] | None = None) -> str | None:
        """Why ``values`` (every parameter of the table) are refused, or ``None``.

        Checks the values named in ``changed`` (default: all), then the cross-check hook.
        """
        for name in (self.names() if changed is None else changed):
            reason = self.params[name].problem(values[name])
            if reason:
                return reason
        if self.validate is not None:
            return self.validate(dict(values))
        return None


def flatten(mapping: Mapping, prefix: str = '') -> dict:
    """Nested YAML mappings as ROS parameter names: ``{'lqr': {'r': 1}} -> {'lqr.r': 1}``."""
    out = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def yaml_parameters(path: str, section: str) -> dict:
    """The flattened ``ros__parameters`` of node ``section`` in the YAML file ``path``."""
    import yaml
    with open(path, encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    return flatten(doc[section]['ros__parameters'])


def yaml_problems(path: str, section: str, *tables: ParamTable) -> list:
    """What disagrees between a package's YAML defaults and the tables of the node ``section``.

    Several tables: the file serves them all (the estimator executables share one file). Empty
    when every key of the file is a parameter of some table, every table parameter not marked
    ``yaml=False`` is in the file, and each default equals the file's value, type included.
    """
    given = yaml_parameters(path, section)
    params = {}
    for table in tables:
        for p in table:
            params.setdefault(p.name, []).append(p)
    problems = [f'{name}: in {path} but not a parameter' for name in given if name not in params]
    for name, specs in params.items():
        for p in specs:
            if name not in given:
                if p.yaml:
                    problems.append(f'{name}: a parameter, missing from {path}')
                continue
            value = given[name]
            kind = type_of(value)
            if value != p.default or (kind != p.type and not (kind is None and p.default == [])
                                      and p.type != 'any'):
                problems.append(f'{name}: {path} has {value!r} ({kind}), the table '
                                f'{p.default!r} ({p.type})')
    return problems
