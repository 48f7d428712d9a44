"""balancebot's ``ros2`` command for pip installs (a faithful subset of ros2cli).

Where the real ros2cli is importable, :func:`bb_ros2cli.cli.main` hands over to it and
does nothing else.
"""

__version__ = '0.1.0'
