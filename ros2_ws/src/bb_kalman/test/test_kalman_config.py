"""config/estimator.yaml holds exactly the code defaults of the three estimator nodes."""

import os

import pytest

from bb_common.parameters import yaml_problems
from bb_kalman.settings import NODE_NAME, PARAMS

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config', 'estimator.yaml')


def test_yaml_defaults_equal_code_defaults():
    assert yaml_problems(CONFIG, NODE_NAME, *PARAMS.values()) == []


@pytest.mark.parametrize('kind', sorted(PARAMS))
def test_validation_refuses_nonsense(kind):
    table = PARAMS[kind]
    assert table.problem(table.defaults()) is None
    for spec in table:
        if isinstance(spec.default, bool):     # a switch: only a bool
            assert spec.problem(True) is None and spec.problem(False) is None
            assert spec.problem(1.5) is not None
            continue
        assert spec.problem(float('nan') if isinstance(spec.default, float) else 1.5) is not None
        if spec.positive:
            assert 'must be > 0' in spec.problem(0 * spec.default)
            assert spec.problem(-1 * spec.default) is not None
        else:       # the drive train's figures: 0 is the ideal drive, below 0 is nonsense
            assert spec.problem(0.0) is None and spec.problem(-0.01) is not None
        assert spec.problem('x') is not None
        assert spec.problem(spec.range[1] * 2 + 1) is not None
