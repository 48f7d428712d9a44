#!/usr/bin/env python3
"""Replay a recorded run's sensor data into each estimator (docs/bags.md). ``replay_estimators.py --help`` for the options.

The code is :mod:`bb_bringup.replay_estimators` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.replay_estimators import main

if __name__ == '__main__':
    sys.exit(main())
