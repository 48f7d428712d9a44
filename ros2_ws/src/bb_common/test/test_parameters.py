"""The parameter table: checks with reasons, the YAML check, and the table declared on a node."""

import math
import re

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from bb_common.node_params import NodeParameters, descriptor
from bb_common.parameters import Param, ParamTable, yaml_problems


def _order(values):
    return None if values['low'] < values['high'] else \
        f'low ({values["low"]}) must be smaller than high ({values["high"]})'


TABLE = ParamTable((
    Param('gain', 2.0, 'a gain', 'V/rad', range=(0.0, 10.0), positive=True),
    Param('count', 3, 'a count', range=(1, 100)),
    Param('mode', 'a', 'a mode', choices=('a', 'b'), read_only=True),
    Param('enabled', False, 'a switch'),
    Param('weights', [1.0, 1.0], 'two weights', range=(0.0, math.inf), length=2),
    Param('low', 0.1, 'lower bound', 'rad', range=(0.0, 1.5)),
    Param('high', 0.5, 'upper bound', 'rad', range=(0.0, 1.5)),
    Param('gain_override', [], 'empty or 2 numbers', type='any',
          check=lambda v: None if len(v) in (0, 2) else 'gain_override must be empty or 2 numbers',
          yaml=False),
), validate=_order)


@pytest.mark.parametrize('name,value,reason', [
    ('gain', 0.0, 'gain must be > 0, got 0.0'),
    ('gain', math.nan, 'gain must be finite, got nan'),
    ('gain', 11.0, 'gain must be in [0.0, 10.0], got 11.0'),
    ('gain', 'x', 'gain must be a number'),
    ('gain', True, 'gain must be a number'),
    ('count', 2.5, 'count must be an integer'),
    ('count', 0, 'count must be in [1, 100], got 0'),
    ('mode', 'c', 'mode must be one of a, b, got'),
    ('mode', 1, 'mode must be a string'),
    ('enabled', 1, 'enabled must be a bool'),
    ('weights', [1.0], 'weights must be 2 finite numbers >= 0.0'),
    ('weights', [1.0, -1.0], 'weights must be 2 finite numbers >= 0.0'),
    ('weights', [1.0, math.inf], 'weights must be 2 finite numbers'),
    ('gain_override', [1.0], 'gain_override must be empty or 2 numbers'),
])
def test_a_refused_value_says_why(name, value, reason):
    problem = TABLE[name].problem(value)
    assert problem is not None and reason in problem, problem


def test_good_values_and_the_cross_check():
    assert TABLE.problem(TABLE.defaults()) is None
    assert TABLE['gain'].problem(10) is None           # an int where a double is expected
    assert TABLE['gain_override'].problem([1.0, 2.0]) is None
    bad = dict(TABLE.defaults(), low=0.6)
    assert TABLE.problem(bad) == 'low (0.6) must be smaller than high (0.5)'
    # each value is checked before the cross-check (whose own rule then would not hold)
    assert 'must be in' in TABLE.problem(dict(bad, high=2.0))


def test_with_defaults_keeps_the_rules():
    table = TABLE.with_defaults({'mode': 'b'})
    assert table['mode'].default == 'b' and table['mode'].choices == ('a', 'b')
    assert table.validate is TABLE.validate and TABLE['mode'].default == 'a'
    with pytest.raises(ValueError, match='mode must be one of a, b'):
        TABLE.with_defaults({'mode': 'c'})
    with pytest.raises(KeyError):
        TABLE.with_defaults({'nothing': 1})


def test_a_bad_default_or_a_name_twice_is_a_programming_error():
    with pytest.raises(ValueError, match='the default of x must be'):
        Param('x', -1.0, 'x', range=(0.0, 1.0))
    with pytest.raises(TypeError, match='give the type'):
        Param('x', [], 'an empty array of unknown type')
    with pytest.raises(ValueError, match='twice'):
        ParamTable((Param('x', 1, 'x'), Param('x', 2, 'x')))


def test_descriptor_carries_the_range_unit_and_constraints():
    d = descriptor(TABLE['gain'])
    assert d.description == 'a gain [V/rad]' and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0, 10)
    assert '> 0' in d.additional_constraints
    d = descriptor(TABLE['count'])
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 100)
    d = descriptor(TABLE['mode'])
    assert d.read_only and d.additional_constraints == 'one of: a, b'
    assert descriptor(TABLE['gain_override']).dynamic_typing
    assert not descriptor(TABLE['weights']).floating_point_range   # only on scalars


def _write(tmp_path, body):
    path = tmp_path / 'node.yaml'
    path.write_text('node:\n  ros__parameters:\n' + body, encoding='utf-8')
    return str(path)


GOOD = ('    gain: 2.0\n    count: 3\n    mode: a\n    enabled: false\n    weights: [1.0, 1.0]\n'
        '    low: 0.1\n    high: 0.5\n')


def test_the_yaml_check_finds_every_disagreement(tmp_path):
    assert yaml_problems(_write(tmp_path, GOOD), 'node', TABLE) == []
    problems = yaml_problems(_write(tmp_path, GOOD.replace('gain: 2.0', 'gain: 2.5')
                                    + '    extra: 1\n'), 'node', TABLE)
    assert any(p.startswith('gain:') for p in problems), problems
    assert any(p.startswith('extra: in') for p in problems), problems
    problems = yaml_problems(_write(tmp_path, GOOD.replace('count: 3', 'count: 3.0')),
                             'node', TABLE)
    assert problems and 'count' in problems[0], problems             # a double, not an int
    problems = yaml_problems(_write(tmp_path, GOOD.replace('    enabled: false\n', '')),
                             'node', TABLE)
    assert problems == [f'enabled: a parameter, missing from {tmp_path / "node.yaml"}'], problems
    nested = ParamTable((Param('lqr.r', 1.0, 'r'),))
    assert yaml_problems(_write(tmp_path, '    lqr:\n      r: 1.0\n'), 'node', nested) == []


@pytest.fixture
def node_context(ros_domain):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    ctx.try_shutdown()


def _node(ctx, **overrides):
    return rclpy.create_node('node', context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


def test_on_a_node_start_up_values_are_checked_and_refused_with_the_reason(node_context):
    node = _node(node_context, gain=3.0)
    try:
        params = NodeParameters(node, TABLE)
        assert params['gain'] == 3.0 and params['weights'] == [1.0, 1.0]
        assert node.describe_parameter('gain').floating_point_range[0].to_value == 10.0
    finally:
        node.destroy_node()
    for overrides, reason in [({'low': 0.9}, 'node: low (0.9) must be smaller'),
                              ({'gain': 0.0}, 'node: gain must be > 0'),
                              ({'gain': 20.0}, 'node: parameter gain: '),     # rclpy's range
                              ({'count': 'x'}, 'node: parameter count: ')]:
        node = _node(node_context, **overrides)
        try:
            with pytest.raises(ValueError, match=re.escape(reason)):
                NodeParameters(node, TABLE)
        finally:
            node.destroy_node()


def test_on_a_node_one_callback_checks_then_applies(node_context):
    node = _node(node_context)
    applied = []

    def apply(values, changed):
        if changed.get('count') == 13:
            return 'count 13 is unlucky'
        applied.append(dict(changed))
        return None

    try:
        params = NodeParameters(node, TABLE, apply)
        results = node.set_parameters([Parameter('gain', value=5.0)])
        assert results[0].successful and params['gain'] == 5.0
        assert applied == [{'gain': 5.0}]
        for name, value, reason in [('gain', 0.0, 'gain must be > 0'),
                                    ('low', 0.7, 'must be smaller than high'),
                                    ('count', 13, 'unlucky'),
                                    ('mode', 'b', 'read-only'),
                                    ('gain', 11.0, 'out of range')]:
            res = node.set_parameters([Parameter(name, value=value)])[0]
            assert not res.successful and reason in res.reason, (name, res.reason)
        # an atomic change of two values is checked together
        res = node.set_parameters_atomically([Parameter('low', value=0.7),
                                              Parameter('high', value=0.8)])
        assert res.successful, res.reason
        assert (params['low'], params['high']) == (0.7, 0.8)
        assert node.get_parameter('gain').value == 5.0 and len(applied) == 2
    finally:
        node.destroy_node()
