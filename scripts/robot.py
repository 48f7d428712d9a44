#!/usr/bin/env python3
"""Run the estimator and controller on the real robot (bb_hardware nodes). ``robot.py --help`` for the options.

The code is :mod:`bb_bringup.launcher.robot` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.launcher.robot import main

if __name__ == '__main__':
    sys.exit(main())
