#!/usr/bin/env python3
"""Reproduce the 2017 report's figures (docs/seed_figures.md). ``seed_figures.py --help`` for the options.

The code is :mod:`bb_bringup.seed_figures` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.seed_figures import main

if __name__ == '__main__':
    sys.exit(main())
