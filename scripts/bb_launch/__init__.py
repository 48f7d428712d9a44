"""Helpers of the balancebot launcher scripts (scripts/balance.py, scripts/plot.py).

- :mod:`bb_launch.recorder`: ``--record``'s bag folder (rosbag2's layout, written by
  ``bb_ros2cli.bagfile``, the code of ``ros2 bag record``);
- :mod:`bb_launch.processes`: node processes supervised in their own process groups;
- :mod:`bb_launch.monitor`: the launcher's rclpy node (recording, figures, switches);
- :mod:`bb_launch.summary`: the figures of a run and their one-glance text;
- :mod:`bb_launch.recording`: reading a recording back (plots, tests), finished or not;
- :mod:`bb_launch.shm`: the Fast DDS shared-memory files dead nodes left in /dev/shm.

Nothing here imports from the ROS workspace packages at import time, so ``--help`` is fast.
Message types and definitions are ``bb_ros2cli.msgdefs`` (tools/bb_ros2cli, installed by
scripts/setup.sh; found in the source tree when it is not installed).
"""

import os as _os
import sys as _sys

try:
    import bb_ros2cli as _bb_ros2cli  # noqa: F401
except ImportError:   # a full ROS 2 install: the tool is not pip-installed, use the tree's
    _sys.path.append(_os.path.join(_os.path.dirname(_os.path.abspath(__file__)),
                                   '..', '..', 'tools', 'bb_ros2cli'))
