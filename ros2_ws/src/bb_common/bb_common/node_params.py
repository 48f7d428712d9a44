"""A :class:`bb_common.parameters.ParamTable` on a node: descriptors, start-up check, one callback.

``NodeParameters(node, table, apply)`` at the top of a node's ``__init__``:

- declares every parameter of the table with its ``ParameterDescriptor`` (description with the
  unit, ``read_only``, ``floating_point_range`` / ``integer_range``, the choices as
  ``additional_constraints``), so ``ros2 param describe`` shows them and rclpy itself refuses
  an out-of-range or read-only set;
- checks the start-up values with the table (each value, then its cross-check hook) and raises
  ``ValueError('<node>: <reason>')``, which :func:`bb_common.node_runtime.run_node` turns into
  exit status 2;
- registers one ``on_set_parameters`` callback (unless every parameter is read-only): a change
  is checked with the same table over the current values, then handed to
  ``apply(values, changed) -> reason | None`` (the node's own, e.g. a check that needs the
  robot or a measurement, and taking the values into use); a reason refuses the whole change
  and nothing is changed. ``values`` holds the accepted values afterwards.
"""

from __future__ import annotations

import math
from typing import Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterException

from bb_common.parameters import Param, ParamTable, plain

_ROS_TYPES = {
    'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
    'double': ParameterType.PARAMETER_DOUBLE, 'string': ParameterType.PARAMETER_STRING,
    'int[]': ParameterType.PARAMETER_INTEGER_ARRAY,
    'double[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'string[]': ParameterType.PARAMETER_STRING_ARRAY,
}


def descriptor(p: Param) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of ``p`` (ranges only where both bounds are finite)."""
    d = ParameterDescriptor(description=p.text, read_only=p.read_only)
    if p.type == 'any':
        d.dynamic_typing = True
    else:
        d.type = _ROS_TYPES[p.type]
    if p.range is not None and all(math.isfinite(b) for b in p.range):
        low, high = p.range
        if p.type == 'int':
            d.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        elif p.type == 'double':
            d.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    constraints = []
    if p.choices is not None:
        constraints.append('one of: ' + ', '.join(p.choices))
    if p.positive and (p.range is None or p.range[0] <= 0):   # what the range does not say
        constraints.append('> 0')
    if p.type.endswith('[]') and (p.length is not None or p.range is not None):
        count = f'{p.length} ' if p.length is not None else ''
        constraints.append(f'{count}elements {p.bounds()}'.strip())
    d.additional_constraints = '; '.join(constraints)
    return d


class NodeParameters:
    """The parameters of ``table`` declared on ``node`` (see the module docstring)."""

    def __init__(self, node, table: ParamTable,
                 apply: Callable[[dict, dict], str | None] | None = None):
        self.node = node
        self.table = table
        self.apply = apply
        values = {}
        for p in table:
            try:
                value = node.declare_parameter(p.name, p.default, descriptor(p)).value
            except ParameterException as exc:   # a wrong type, out of the declared range
                raise ValueError(f'{node.get_name()}: parameter {p.name}: {exc}') from exc
            values[p.name] = plain(value)
        reason = table.problem(values)
        if reason:
            raise ValueError(f'{node.get_name()}: {reason}')
        self.values = values
        if not all(p.read_only for p in table):
            node.add_on_set_parameters_callback(self._on_set)

    def __getitem__(self, name: str):
        return self.values[name]

    def _on_set(self, params) -> SetParametersResult:
        changed = {p.name: plain(p.value) for p in params if p.name in self.table}
        if not changed:
            return SetParametersResult(successful=True)
        new = {**self.values, **changed}
        reason = self.table.problem(new, changed)
        if reason is None and self.apply is not None:
            reason = self.apply(new, changed)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.values = new
        return SetParametersResult(successful=True)
