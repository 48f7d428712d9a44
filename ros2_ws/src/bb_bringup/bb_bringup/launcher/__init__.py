"""The balancebot launcher (``scripts/balance.py``, ``scripts/robot.py``, ``scripts/plot.py``).

- :mod:`~bb_bringup.launcher.balance`: the simulated graph, started as ``ros2 run`` would;
- :mod:`~bb_bringup.launcher.robot`: the same estimator and controller on the real robot;
- :mod:`~bb_bringup.launcher.recorder`: ``--record``'s bag folder (rosbag2's layout, written by
  ``bb_ros2cli.bagfile``, the code of ``ros2 bag record``);
- :mod:`~bb_bringup.launcher.terminal`: what both launchers share with the terminal: the stop
  flag that SIGINT/SIGTERM set, and the progress line;
- :mod:`~bb_bringup.launcher.processes`: node processes supervised in their own process groups;
- :mod:`~bb_bringup.launcher.monitor`: the launcher's rclpy node (recording, figures, switches);
- :mod:`~bb_bringup.launcher.summary`: the figures of a run and their one-glance text;
- :mod:`~bb_bringup.launcher.recording`: reading a recording back (plots, tests), finished or not;
- :mod:`~bb_bringup.launcher.plot`: the figure of a recorded run;
- :mod:`~bb_bringup.launcher.shm`: the Fast DDS shared-memory files dead nodes left in /dev/shm.

Nothing here imports rclpy or the message packages at import time, so ``--help`` is fast.
Message types and definitions are ``bb_ros2cli.msgdefs``, the bag writer ``bb_ros2cli.bagfile``
(tools/bb_ros2cli, pip-installed by scripts/setup.sh; docs/architecture.md).
"""
