"""``ros2 topic pub``: ros2cli's printout, and the message reaches a subscriber."""

from bb_common import testing as bbt


def test_pub_times_prints_loop_and_delivers(ros_env, test_node, cli):
    from std_msgs.msg import Float64
    node, executor = test_node
    received = []
    node.create_subscription(Float64, '/bb_cmd', lambda m: received.append(m.data), 10)
    with cli.start_ros2(['topic', 'pub', '/bb_cmd', 'std_msgs/Float64', '{data: 0.5}',
                         '-r', '20', '--times', '3', '--keep-alive', '3'], ros_env) as pub:
        bbt.wait_for(lambda: pub.poll() is not None and len(received) >= 3, 20.0,
                     executor=executor, describe=lambda: f'{received} {pub.output()}')
    assert pub.proc.returncode == 0, cli.log_text(pub)
    assert received == [0.5, 0.5, 0.5]
    # ros2cli repeats the waiting line once a second while no subscription has matched.
    text = cli.log_text(pub)
    waiting = 'Waiting for at least 1 matching subscription(s)...\n'
    repeats = text.count(waiting)
    assert repeats >= 1 and text.startswith(waiting * repeats), text
    assert text[len(waiting) * repeats:] == (
        'publisher: beginning loop\n'
        + ''.join(f'publishing #{i}: std_msgs.msg.Float64(data=0.5)\n\n' for i in (1, 2, 3))), text
