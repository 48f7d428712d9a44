"""Put on PYTHONPATH to make ``import pybullet`` fail, as on a robot without the simulator."""

import sys


class _NoPybullet:
    """A meta-path finder that refuses the simulator's modules."""

    def find_spec(self, name, path=None, target=None):  # noqa: ARG002 - finder protocol
        if name == 'pybullet' or name.startswith(('pybullet.', 'pybullet_')) or name == 'bb_sim' \
                or name.startswith('bb_sim.'):
            raise ImportError(f'{name} is not installed on this robot (tests/no_pybullet)')
        return None


sys.meta_path.insert(0, _NoPybullet())
