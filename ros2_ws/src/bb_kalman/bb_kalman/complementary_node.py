"""``ros2 run bb_kalman complementary_node``: the complementary filter as node ``tilt_estimator``.

Same interface as ``kalman_node`` (:mod:`bb_kalman.estimator_node`); the filter:
:mod:`bb_kalman.complementary`.
"""

import sys

from bb_common.node_runtime import run_node

from bb_kalman.estimator_node import EstimatorNode


class ComplementaryNode(EstimatorNode):
    def __init__(self, **kwargs):
        super().__init__('complementary', **kwargs)


def main(args=None):
    sys.exit(run_node(ComplementaryNode, args))


if __name__ == '__main__':
    main()
