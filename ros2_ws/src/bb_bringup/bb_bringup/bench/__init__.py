"""The benchmarks of ``scripts/bench.py`` (:mod:`~bb_bringup.bench.cli`): relay baseline,
real-time stand-in simulator, CPU and latency bookkeeping, core timing, estimation and control
sweeps over the batch path, live counts, discovery, soak."""
