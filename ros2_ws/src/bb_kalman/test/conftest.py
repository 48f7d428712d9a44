"""Makes this directory's test helper (bb_kalman_testing) importable by the node tests."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
