"""``ros2 run bb_kalman model_kalman_node``: the full-state model Kalman filter as ``tilt_estimator``.

Same interface as ``kalman_node`` (:mod:`bb_kalman.estimator_node`), plus the subscriptions to
``joint_states`` and ``wheel_pwm`` and the ``robot.*`` parameters; the filter:
:mod:`bb_kalman.model_kalman`.
"""

import sys

from bb_common.node_runtime import run_node

from bb_kalman.estimator_node import EstimatorNode


class ModelKalmanNode(EstimatorNode):
    def __init__(self, **kwargs):
        super().__init__('model', **kwargs)


def main(args=None):
    sys.exit(run_node(ModelKalmanNode, args))


if __name__ == '__main__':
    main()
