"""config/estimator.yaml holds exactly the code defaults of both estimator nodes."""

import os

import pytest
import yaml

from bb_kalman.settings import NODE_NAME, PARAMS, validate

CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config', 'estimator.yaml')


def _yaml_params():
    with open(CONFIG, encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    return doc[NODE_NAME]['ros__parameters']


def test_yaml_defaults_equal_code_defaults():
    params = _yaml_params()
    specs = {s.name: s for kind in PARAMS.values() for s in kind}
    assert set(params) == set(specs), f'yaml {sorted(params)} vs code {sorted(specs)}'
    for name, spec in specs.items():
        assert type(params[name]) is type(spec.default), f'{name}: type differs'
        assert params[name] == spec.default, \
            f'{name}: yaml {params[name]!r}, code {spec.default!r}'
        assert validate(spec, spec.default) is None


@pytest.mark.parametrize('kind', sorted(PARAMS))
def test_validation_refuses_nonsense(kind):
    for spec in PARAMS[kind]:
        assert validate(spec, float('nan') if isinstance(spec.default, float) else 1.5) is not None
        assert 'must be > 0' in validate(spec, 0 * spec.default)
        assert validate(spec, -1 * spec.default) is not None
        assert validate(spec, 'x') is not None
        assert validate(spec, spec.high * 2 + 1) is not None
