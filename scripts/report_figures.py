#!/usr/bin/env python3
"""Reproduce the 2017 report's figures (docs/report_figures.md). ``report_figures.py --help`` for the options.

The code is :mod:`bb_bringup.report_figures` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.report_figures import main

if __name__ == '__main__':
    sys.exit(main())
