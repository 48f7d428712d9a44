"""Helpers of ``scripts/bench.py``: relay baseline, real-time stand-in simulator, CPU and
latency bookkeeping, core timing, estimation and control sweeps over the batch path.

Not installed: ``scripts/bench.py`` puts ``scripts/`` on ``sys.path``.
"""
