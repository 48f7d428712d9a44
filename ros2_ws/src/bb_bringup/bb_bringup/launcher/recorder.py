"""The launcher's ``--record``: a rosbag2 bag folder, written by ``bb_ros2cli.bagfile`` (the
same code as ``ros2 bag record``).

The rule for the path given to ``--record`` (:func:`bag_location`):

- ``out/run.mcap`` (ends in ``.mcap``): the bag folder ``out/run/`` holding ``run.mcap`` and
  ``metadata.yaml``; the contract's ``--record FILE.mcap`` thus names the MCAP file's stem;
- ``out/run`` (anything else): the bag folder ``out/run/`` holding ``run_0.mcap`` (rosbag2's
  file name) and ``metadata.yaml``.

A folder that exists is replaced only if it holds nothing but a bag (re-running a command line
replaces its recording; nothing else is ever deleted).
"""

from __future__ import annotations

import os

from bb_ros2cli.bagfile import BagWriter, McapWriter

McapRecorder = McapWriter   # one MCAP file without the folder (tests, tools)


def bag_location(record: str) -> tuple[str, str | None]:
    """``(bag folder, MCAP file name or None for rosbag2's default)`` of a ``--record`` path."""
    path = os.path.normpath(record)
    if path.endswith('.mcap'):
        return path[:-len('.mcap')], os.path.basename(path)
    return path, None


def mcap_path(record: str) -> str:
    """The MCAP file that ``--record record`` writes."""
    folder, name = bag_location(record)
    return os.path.join(folder, name or f'{os.path.basename(os.path.abspath(folder))}_0.mcap')


def refusal(record: str) -> str | None:
    """Why ``--record record`` cannot be written (a folder that is not a bag), or None."""
    from bb_ros2cli.bagfile import refusal as folder_refusal
    return folder_refusal(bag_location(record)[0], overwrite=True)


def open_bag(record: str) -> BagWriter:
    """The launcher's recorder for ``--record record`` (see the module docstring)."""
    folder, name = bag_location(record)
    return BagWriter(folder, file_name=name, overwrite=True)
