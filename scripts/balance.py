#!/usr/bin/env python3
"""Run the balancebot node graph (simulator, sensors, estimator, controller). ``balance.py --help`` for the options.

The code is :mod:`bb_bringup.launcher.balance` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.launcher.balance import main

if __name__ == '__main__':
    sys.exit(main())
