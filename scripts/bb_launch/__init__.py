"""Helpers of the balancebot launcher scripts (scripts/balance.py, scripts/plot.py).

- :mod:`bb_launch.msgdefs`: ROS 2 message types and their full ``ros2msg`` definitions;
- :mod:`bb_launch.recorder`: an MCAP writer with ROS 2 (cdr) message encoding;
- :mod:`bb_launch.processes`: node processes supervised in their own process groups;
- :mod:`bb_launch.monitor`: the launcher's rclpy node (recording, figures, switches);
- :mod:`bb_launch.summary`: the figures of a run and their one-glance text;
- :mod:`bb_launch.recording`: reading a recording back (plots, tests), finished or not;
- :mod:`bb_launch.shm`: the Fast DDS shared-memory files dead nodes left in /dev/shm.

Nothing here imports from the ROS workspace packages at import time, so ``--help`` is fast.
"""
