"""``ros2 run bb_kalman kalman_node``: the report's 2-state Kalman filter as node ``tilt_estimator``.

Interface (topics, parameters): :mod:`bb_kalman.estimator_node`; the filter:
:mod:`bb_kalman.tilt_kalman`.
"""

import sys

from bb_common.node_runtime import run_node

from bb_kalman.estimator_node import EstimatorNode


class KalmanNode(EstimatorNode):
    def __init__(self, **kwargs):
        super().__init__('kalman', **kwargs)


def main(args=None):
    sys.exit(run_node(KalmanNode, args))


if __name__ == '__main__':
    main()
