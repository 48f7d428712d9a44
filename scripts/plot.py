#!/usr/bin/env python3
"""Plot a recorded run. ``plot.py --help`` for the options.

The code is :mod:`bb_bringup.launcher.plot` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.launcher.plot import main

if __name__ == '__main__':
    sys.exit(main())
