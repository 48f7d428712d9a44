"""``ros2 bag record`` / ``info`` / ``play``: rosbag2's bag folder and texts.

The expected ``info`` text is written by hand from rosbag2_py's ``format_bag_metadata.cpp``
(Jazzy), the metadata.yaml keys from rosbag2_storage's ``yaml.hpp`` (version 9). Bags are read
back by two readers independent of the writer: ``rosbags`` (the folder) and ``mcap_ros2``.
"""

import os
import signal
import time

import pytest
import yaml

from bb_common import testing as bbt

from bb_ros2cli import bagfile


def _float_bag(folder, values, period_ns=20_000_000, start_ns=1_700_000_000_000_000_000,
               topic='/bb_values', reliable=True):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    with bagfile.BagWriter(str(folder)) as w:
        w.add_topic(topic, 'std_msgs/msg/Float64', [bagfile.qos_dict(reliable=reliable)])
        for k, v in enumerate(values):
            t = start_ns + k * period_ns
            w.write(topic, serialize_message(Float64(data=float(v))), t, t)
    return str(folder)


def _rosbags_values(folder, topic):
    from pathlib import Path

    from rosbags.highlevel import AnyReader
    with AnyReader([Path(folder)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, reader.deserialize(raw, c.msgtype).data)
                for c, t, raw in reader.messages(connections=conns)]


# -- the bag folder ----------------------------------------------------------------------------
def test_writer_makes_rosbag2s_folder_read_by_rosbags_and_mcap_ros2(tmp_path):
    folder = _float_bag(tmp_path / 'b', range(10))
    assert sorted(os.listdir(folder)) == ['b_0.mcap', 'metadata.yaml']
    with open(os.path.join(folder, 'metadata.yaml')) as f:
        info = yaml.safe_load(f)['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['b_0.mcap'] and info['message_count'] == 10
    assert info['duration'] == {'nanoseconds': 9 * 20_000_000}
    assert info['starting_time'] == {'nanoseconds_since_epoch': 1_700_000_000_000_000_000}
    (topic,) = info['topics_with_message_count']
    assert topic['message_count'] == 10
    md = topic['topic_metadata']
    assert (md['name'], md['type'], md['serialization_format']) == \
        ('/bb_values', 'std_msgs/msg/Float64', 'cdr')
    assert md['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert md['type_description_hash'].startswith('RIHS01_')
    assert [v for _, v in _rosbags_values(folder, '/bb_values')] == [float(v) for v in range(10)]
    from mcap_ros2.reader import read_ros2_messages
    assert [m.ros_msg.data for m in read_ros2_messages(os.path.join(folder, 'b_0.mcap'))] == \
        [float(v) for v in range(10)]


def test_metadata_yaml_has_yaml_cpps_layout(tmp_path):
    folder = _float_bag(tmp_path / 'b', [1.0])
    with open(os.path.join(folder, 'metadata.yaml')) as f:
        text = f.read()
    assert text.startswith('rosbag2_bagfile_information:\n  version: 9\n'
                           '  storage_identifier: mcap\n  duration:\n    nanoseconds: 0\n')
    assert '  topics_with_message_count:\n    - topic_metadata:\n        name: /bb_values\n' in text
    assert '  compression_format: ""\n  compression_mode: ""\n' in text
    assert '  relative_file_paths:\n    - b_0.mcap\n' in text
    assert text.endswith('  custom_data: ~\n  ros_distro: jazzy\n')


def test_an_existing_folder_is_refused_and_overwrite_replaces_only_a_bag(tmp_path):
    folder = _float_bag(tmp_path / 'b', [1.0, 2.0])
    with pytest.raises(bagfile.BagExists, match=r"Output folder '.*b' already exists\."):
        bagfile.BagWriter(folder)
    _float_bag_over = bagfile.BagWriter(folder, overwrite=True)
    _float_bag_over.close()
    assert bagfile.read_metadata(folder)['message_count'] == 0
    other = tmp_path / 'notabag'
    other.mkdir()
    (other / 'notes.txt').write_text('mine')
    with pytest.raises(bagfile.BagExists, match='not a bag'):
        bagfile.BagWriter(str(other), overwrite=True)
    assert (other / 'notes.txt').read_text() == 'mine'


def test_a_killed_writer_leaves_metadata_up_to_its_last_flush(tmp_path):
    import shutil

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    folder, copy = str(tmp_path / 'b'), str(tmp_path / 'killed')
    with bagfile.BagWriter(folder, flush_period=1e9, metadata_period=0.0) as w:
        w.add_topic('/x', 'std_msgs/msg/Float64', [bagfile.qos_dict()])
        for i in range(30):
            w.write('/x', serialize_message(Float64(data=float(i))), i * 1000 + 1, i * 1000 + 1)
        w.flush()
        w.write('/x', serialize_message(Float64(data=99.0)), 10**6, 10**6)
        shutil.copytree(folder, copy)   # what a SIGKILL now would leave
    assert bagfile.read_metadata(copy)['message_count'] == 30
    assert bagfile.read_metadata(folder)['message_count'] == 31


# -- ros2 bag info -----------------------------------------------------------------------------
def test_format_file_size_as_rosbag2():
    assert [bagfile.format_file_size(n) for n in (0, 1023, 1024, 18944, 5 * 2**20, 3 * 2**30)] \
        == ['0 B', '1023 B', '1.0 KiB', '18.5 KiB', '5.0 MiB', '3.0 GiB']


def test_info_prints_rosbag2s_summary(tmp_path, ros_env, cli):
    folder = _float_bag(tmp_path / 'b', range(5), start_ns=1_700_000_000_123_456_789)
    size = sum(os.path.getsize(os.path.join(folder, n)) for n in os.listdir(folder))
    env = dict(ros_env, TZ='UTC')
    result = cli.run_ros2(['bag', 'info', folder], env)
    assert result.returncode == 0, cli.describe(result)
    assert result.stdout == (
        '\n'
        'Files:             b_0.mcap\n'
        f'Bag size:          {bagfile.format_file_size(size)}\n'
        'Storage id:        mcap\n'
        'ROS Distro:        jazzy\n'
        'Duration:          0.080000000s\n'
        'Start:             Nov 14 2023 22:13:20.123456789 (1700000000.123456789)\n'
        'End:               Nov 14 2023 22:13:20.203456789 (1700000000.203456789)\n'
        'Messages:          5\n'
        'Topic information: Topic: /bb_values | Type: std_msgs/msg/Float64 | Count: 5 | '
        'Serialization Format: cdr\n'
        'Service:           0\n'
        'Service information: \n'), cli.describe(result)
    names = cli.run_ros2(['bag', 'info', '-t', folder], env)
    assert names.stdout == '/bb_values\n', cli.describe(names)
    # the MCAP file alone: the same figures, computed from its summary
    alone = cli.run_ros2(['bag', 'info', os.path.join(folder, 'b_0.mcap')], env)
    assert 'Messages:          5\n' in alone.stdout and \
        'Duration:          0.080000000s\n' in alone.stdout, cli.describe(alone)


def test_bad_bag_paths_fail_as_ros2bag(tmp_path, ros_env, cli):
    missing = cli.run_ros2(['bag', 'info', str(tmp_path / 'nope')], ros_env)
    assert missing.returncode == 2, cli.describe(missing)
    assert f"Bag path '{tmp_path / 'nope'}' does not exist!" in missing.stderr
    (tmp_path / 'x.txt').write_text('not a bag')
    for verb in ('info', 'play'):
        bad = cli.run_ros2(['bag', verb, str(tmp_path / 'x.txt')], ros_env)
        assert bad.returncode == 1 and bad.stdout == '', cli.describe(bad)
        assert bad.stderr.startswith('[ERROR] [ros2bag]: '), cli.describe(bad)
    folder = _float_bag(tmp_path / 'b', [1.0])
    before = sorted(os.listdir(folder)), os.path.getmtime(os.path.join(folder, 'b_0.mcap'))
    again = cli.run_ros2(['bag', 'record', '-o', folder, '/bb_values'], ros_env)
    assert again.returncode == 1, cli.describe(again)
    assert again.stderr == f"[ERROR] [ros2bag]: Output folder '{folder}' already exists.\n"
    assert (sorted(os.listdir(folder)), os.path.getmtime(os.path.join(folder, 'b_0.mcap'))) \
        == before
    none = cli.run_ros2(['bag', 'record', '-o', str(tmp_path / 'c')], ros_env)
    assert none.returncode == 1 and 'Need to specify at least one option' in none.stderr
    assert not os.path.exists(tmp_path / 'c')


# -- record and play on a live graph -----------------------------------------------------------
def _wait_log(proc, text, timeout=60.0):
    bbt.wait_for(lambda: text in proc.output(), timeout, processes=[proc],
                 describe=proc.output)


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM])
def test_record_of_a_live_talker_cut_by_a_signal_is_a_readable_bag(tmp_path, ros_env, stop, cli):
    folder = str(tmp_path / 'rec')
    with cli.start_talker(ros_env, '/bb_live', 'std_msgs/msg/Float64', '{data: 2.5}', 50,
                          'best_effort'):
        with cli.start_ros2(['bag', 'record', '-o', folder, '/bb_live'], ros_env) as rec:
            _wait_log(rec, "Subscribed to topic '/bb_live'")
            bbt.wait_for(lambda: _count(folder) >= 20, 60.0, processes=[rec],
                         describe=rec.output)
            os.killpg(rec.proc.pid, stop)
            rec.proc.wait(20)
    assert rec.proc.returncode == 0, rec.output()
    values = _rosbags_values(folder, '/bb_live')
    info = bagfile.read_metadata(folder)
    assert len(values) == info['message_count'] >= 20
    assert {v for _, v in values} == {2.5}
    (topic,) = info['topics_with_message_count']
    assert topic['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'best_effort'


def _count(folder, topic=None):
    """Messages in a bag being recorded, as its metadata.yaml (rewritten every 5 s) says."""
    try:
        info = bagfile.read_metadata(folder)
    except (ValueError, OSError, KeyError):
        return 0
    if topic is None:
        return info['message_count']
    return sum(t['message_count'] for t in info['topics_with_message_count']
               if t['topic_metadata']['name'] == topic)


def _span_s(values):
    return (values[-1][0] - values[0][0]) * 1e-9


@pytest.mark.parametrize('rate', [1.0, 2.0])
# A recorder discovers a played topic only once the player publishes it; on a loaded
# machine its first samples can be lost in that race: tried at most twice.
@pytest.mark.flaky(reruns=1)
def test_round_trip_play_remap_record_keeps_every_message_at_the_recorded_pace(
        tmp_path, ros_env, rate, cli):
    values = [0.5 * k for k in range(50)]          # 1 s of messages, 20 ms apart
    source = _float_bag(tmp_path / 'src', values)
    folder = str(tmp_path / 'copy')
    with cli.start_ros2(['bag', 'record', '-o', folder, '/bb_copy', '/clock'], ros_env) as rec:
        _wait_log(rec, 'Listening for topics')
        play = cli.run_ros2(['bag', 'play', source, '--remap', '/bb_values:=/bb_copy',
                             '--rate', str(rate), '--clock', '50',
                             '--wait-for-subscribers', '30'], ros_env, timeout=90)
        assert play.returncode == 0, cli.describe(play)
        bbt.wait_for(lambda: _count(folder) >= len(values), 30.0, processes=[rec],
                     describe=rec.output)
    got = _rosbags_values(folder, '/bb_copy')
    assert [v for _, v in got] == values
    # never faster than asked (load can only make it slower): 49 periods of 20 ms / rate
    assert _span_s(got) >= 0.9 * 0.98 / rate, f'played in {_span_s(got):.3f} s'
    clock = bagfile.read_metadata(folder)['topics_with_message_count']
    assert any(t['topic_metadata']['name'] == '/clock' and t['message_count'] > 0
               for t in clock), clock
    # the copy's info names both topics
    info = cli.run_ros2(['bag', 'info', '-t', folder], ros_env)
    assert sorted(info.stdout.split()) == ['/bb_copy', '/clock'], cli.describe(info)


# A recorder discovers a played topic only once the player publishes it; on a loaded
# machine its first samples can be lost in that race: tried at most twice.
@pytest.mark.flaky(reruns=1)
def test_play_topics_selects_what_is_played(tmp_path, ros_env, cli):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    source = str(tmp_path / 'two')
    with bagfile.BagWriter(source) as w:
        for topic in ('/bb_one', '/bb_two'):
            w.add_topic(topic, 'std_msgs/msg/Float64', [bagfile.qos_dict()])
        for k in range(10):
            for topic in ('/bb_one', '/bb_two'):
                w.write(topic, serialize_message(Float64(data=float(k))), k * 10**7, k * 10**7)
    folder = str(tmp_path / 'copy')
    with cli.start_ros2(['bag', 'record', '-o', folder, '--all'], ros_env) as rec:
        _wait_log(rec, 'Listening for topics')
        play = cli.run_ros2(['bag', 'play', source, '--topics', '/bb_two',
                             '--wait-for-subscribers', '30'], ros_env, timeout=90)
        assert play.returncode == 0, cli.describe(play)
        bbt.wait_for(lambda: _count(folder, '/bb_two') >= 10, 30.0, processes=[rec],
                     describe=rec.output)
    names = {t['topic_metadata']['name']
             for t in bagfile.read_metadata(folder)['topics_with_message_count']}
    assert '/bb_two' in names and '/bb_one' not in names
    assert [v for _, v in _rosbags_values(folder, '/bb_two')] == [float(k) for k in range(10)]
