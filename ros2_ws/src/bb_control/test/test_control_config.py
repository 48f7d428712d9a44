"""config/controller.yaml holds exactly the code defaults of the node."""

import os

from bb_common.parameters import yaml_parameters, yaml_problems
from bb_control import controller_node

HERE = os.path.dirname(os.path.abspath(__file__))


def test_yaml_equals_code_defaults():
    config = os.path.join(HERE, '..', 'config', 'controller.yaml')
    assert yaml_problems(config, 'balance_controller', controller_node.PARAMS) == []
    # chosen by the executable, so not in the file (it would override that choice)
    assert 'mode' not in yaml_parameters(config, 'balance_controller')


def test_the_table_refuses_what_the_controller_cannot_run():
    table, good = controller_node.PARAMS, controller_node.PARAMS.defaults()
    assert table.problem(good) is None
    for change, reason in [({'rearm_angle': 0.9}, 'smaller'),
                           ({'mode': 'mpc'}, 'mode must be one of lqr, pid'),
                           ({'lqr.q_diag': [1.0, 1.0]}, '4 finite'),
                           ({'lqr_gain': [1.0, 2.0]}, 'lqr_gain must be empty or 4'),
                           ({'speed_source': 'gps'}, 'speed_source must be one of')]:
        problem = table.problem({**good, **change})
        assert problem and reason in problem, (change, problem)

