#!/usr/bin/env python3
"""A grid or Monte-Carlo sweep of batch runs (docs/sweeps.md). ``sweep.py --help`` for the options.

The code is :mod:`bb_bringup.sweep_cli` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.sweep_cli import main

if __name__ == '__main__':
    sys.exit(main())
