import sys

from bb_ros2cli.cli import main

sys.exit(main())
