#!/usr/bin/env python3
"""Episode returns of a random policy and of the LQR (docs/gym.md). ``gym_demo.py --help`` for the options.

The code is :mod:`bb_bringup.gym_demo` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.gym_demo import main

if __name__ == '__main__':
    sys.exit(main())
