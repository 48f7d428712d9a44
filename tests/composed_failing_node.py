"""A component for tests/test_composition.py: the LQR controller, whose timer raises once sim
time reaches ``FAIL_AT`` (a node that fails inside the component container)."""

from bb_control.controller_node import BalanceControllerNode

FAIL_AT = 1.0   # s of sim time


class FailingController(BalanceControllerNode):
    def __init__(self, **kwargs):
        super().__init__(mode='lqr', **kwargs)
        self._fault_timer = self.create_timer(0.02, self._fault)

    def _fault(self):
        if self.get_clock().now().nanoseconds >= FAIL_AT * 1e9:
            raise RuntimeError(f'injected fault at sim time {FAIL_AT} s')
