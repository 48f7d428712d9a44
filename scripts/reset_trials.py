#!/usr/bin/env python3
"""Count recoveries after /sim/reset (docs/reliability.md). ``reset_trials.py --help`` for the options.

The code is :mod:`bb_bringup.reset_trials` (installed by scripts/setup.sh; source scripts/env.sh first).
"""

import sys

from bb_bringup.reset_trials import main

if __name__ == '__main__':
    sys.exit(main())
