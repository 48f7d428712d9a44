#!/usr/bin/env python3
"""Design the LQR gain from the linear model (docs/control.md). ``design.py --help`` for the options.

The code is :mod:`bb_bringup.design` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.design import main

if __name__ == '__main__':
    sys.exit(main())
