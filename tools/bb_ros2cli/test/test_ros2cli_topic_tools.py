"""``ros2 topic type|find|bw`` (ros2topic's texts, Jazzy) and bw's statistics."""

import re

from bb_common import testing as bbt
from bb_ros2cli.topic import BandwidthMeter


def test_bandwidth_meter_statistics_and_units():
    meter = BandwidthMeter(window_size=3)
    assert meter.report(0) is None
    for i, size in enumerate((100, 200, 300, 400)):  # the window keeps the last three
        meter.add(size, i * 1_000_000_000)
    # 900 B over 2 s (first kept sample at t = 1 s, now = 3 s): 450 B/s.
    assert meter.report(3_000_000_000) == (
        '450 B/s from 3 messages\n\tMessage size mean: 300 B min: 200 B max: 400 B')
    big = BandwidthMeter()
    big.add(1_500_000, 0)
    big.add(1_500_000, 500_000_000)
    assert big.report(1_000_000_000) == (
        '3.00 MB/s from 2 messages\n\tMessage size mean: 1.50 MB min: 1.50 MB max: 1.50 MB')
    kilo = BandwidthMeter()
    kilo.add(1200, 0)
    kilo.add(1200, 1_000_000_000)
    assert kilo.report(2_000_000_000).startswith('1.20 KB/s from 2 messages\n')


def test_topic_type_find_and_bw(ros_env, cli):
    with cli.start_talker(ros_env, '/bb_bw', 'std_msgs/msg/Float64', '{data: 1.0}', 20,
                          'best_effort') as talker:
        bbt.wait_for(lambda: '/bb_bw' in cli.run_ros2(['topic', 'list'],
                                                      ros_env).stdout.splitlines(),
                     30.0, processes=[talker])
        typed = cli.run_ros2(['topic', 'type', '/bb_bw'], ros_env)
        found = cli.run_ros2(['topic', 'find', 'std_msgs/msg/Float64'], ros_env)
        counted = cli.run_ros2(['topic', 'find', '-c', 'rcl_interfaces/msg/Log'], ros_env)
        nothing = cli.run_ros2(['topic', 'find', 'std_msgs/msg/String'], ros_env)
        unknown = cli.run_ros2(['topic', 'type', '/bb_absent'], ros_env)
        with cli.start_ros2(['topic', 'bw', '/bb_bw'], ros_env) as bw:
            bbt.wait_for(lambda: len(re.findall('from', bw.output())) >= 2, 30.0,
                         describe=bw.output, processes=[bw])
        text = cli.log_text(bw)
    assert (typed.returncode, typed.stdout) == (0, 'std_msgs/msg/Float64\n'), cli.describe(typed)
    assert found.stdout == '/bb_bw\n', cli.describe(found)
    assert counted.stdout == '1\n', cli.describe(counted)
    assert (nothing.returncode, nothing.stdout) == (0, ''), cli.describe(nothing)
    # As ros2cli: an unknown topic's type is exit status 1 and no output.
    assert (unknown.returncode, unknown.stdout) == (1, ''), cli.describe(unknown)
    lines = text.splitlines()
    assert lines[0] == 'Subscribed to [/bb_bw]', text
    # A std_msgs/Float64 is 12 bytes serialized (4-byte encapsulation header + 8).
    assert re.fullmatch(r'\d+ B/s from \d+ messages', lines[1]), text
    assert lines[2] == '\tMessage size mean: 12 B min: 12 B max: 12 B', text
