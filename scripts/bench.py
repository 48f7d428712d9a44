#!/usr/bin/env python3
"""Benchmarks of the balancebot testbed, each beside its baseline (docs/benchmarks.md). ``bench.py --help`` for the options.

The code is :mod:`bb_bringup.bench.cli` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.bench.cli import main

if __name__ == '__main__':
    sys.exit(main())
