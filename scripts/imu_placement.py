#!/usr/bin/env python3
"""The IMU height sweep of docs/imu_placement.md. ``imu_placement.py --help`` for the options.

The code is :mod:`bb_bringup.imu_placement` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.imu_placement import main

if __name__ == '__main__':
    sys.exit(main())
