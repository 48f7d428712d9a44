"""``ros2 daemon start|stop|status`` and the list verbs answering from the daemon's graph cache.

Expected texts are ros2cli's (Jazzy: ``ros2cli/verb/daemon/{start,status,stop}.py``,
``ros2topic/verb/echo.py``, ``ros2node/verb/info.py``, ``ros2param/verb/get.py``).
"""

import os

from bb_common import testing as bbt
from bb_ros2cli import daemon

LIST_RUNS = 100


def _listed(result):
    return result.stdout.splitlines() if result.returncode == 0 else None


def test_daemon_verbs_print_ros2cli_texts_and_keep_domains_apart(ros_env, ros_domain, cli):
    def say(*verb, env=ros_env):
        result = cli.run_ros2(['daemon', *verb], env)
        assert result.returncode == 0 and result.stderr == '', cli.describe(result)
        return result.stdout

    assert say('status') == 'The daemon is not running\n'
    assert say('stop') == 'The daemon is not running\n'
    assert say('start') == 'The daemon has been started\n'
    state = daemon.status(ros_env)
    assert state is not None and daemon.process_alive(state['pid'])
    assert say('start') == 'The daemon is already running\n'
    assert say('status') == 'The daemon is running\n'
    assert daemon.status(ros_env)['pid'] == state['pid']  # still the one daemon

    # Another domain, or the same domain discovered differently, is another graph.
    other_domain = dict(ros_env, ROS_DOMAIN_ID=str(ros_domain + 1 if ros_domain < 101 else 1))
    assert say('status', env=other_domain) == 'The daemon is not running\n'
    other_discovery = dict(ros_env, ROS_STATIC_PEERS='127.0.0.1')
    assert say('status', env=other_discovery) == 'The daemon is not running\n'
    assert daemon.daemon_key(other_domain) != daemon.daemon_key(ros_env)
    assert daemon.daemon_key(other_discovery) != daemon.daemon_key(ros_env)

    assert say('stop') == 'The daemon has been stopped\n'
    assert not daemon.process_alive(state['pid'])
    assert not os.path.exists(daemon.socket_path(ros_env))
    assert say('status') == 'The daemon is not running\n'


def test_first_graph_verb_starts_daemon_and_no_daemon_bypasses_it(ros_env, cli):
    with cli.start_param_node(ros_env):
        bypass = cli.run_ros2(['node', 'list', '--no-daemon', '--spin-time', '3'], ros_env)
        assert bypass.returncode == 0, cli.describe(bypass)
        assert '/bb_cli_param_node' in bypass.stdout.splitlines(), cli.describe(bypass)
        assert daemon.status(ros_env) is None, '--no-daemon started a daemon'

        first = cli.run_ros2(['node', 'list', '--spin-time', '3'], ros_env)
        assert first.returncode == 0, cli.describe(first)
        state = daemon.status(ros_env)
        assert state is not None, 'the first list verb did not start the daemon'

        # The daemon answers the next list verb (its request count grows) ...
        bbt.wait_for(lambda: '/bb_cli_param_node' in _listed(
            cli.run_ros2(['node', 'list'], ros_env)), 30.0)
        served = daemon.status(ros_env)['requests']
        assert served > state['requests']
        # ... but not one that says --no-daemon.
        bypass = cli.run_ros2(['topic', 'list', '--no-daemon'], ros_env)
        assert bypass.returncode == 0, cli.describe(bypass)
        assert daemon.status(ros_env)['requests'] == served


def test_lists_complete_in_every_run_under_load(ros_env, cli):
    with cli.fixture_graph(ros_env, load=True) as procs:
        started = cli.run_ros2(['daemon', 'start'], ros_env)
        assert started.stdout == 'The daemon has been started\n', cli.describe(started)
        # Once the daemon has seen the graph ...
        def seen_all():
            return (_listed(cli.run_ros2(['node', 'list'], ros_env)) == cli.GRAPH_NODES
                    and _listed(cli.run_ros2(['topic', 'list'], ros_env)) == cli.GRAPH_TOPICS)
        bbt.wait_for(seen_all, 60.0, processes=procs,
                     describe=lambda: cli.run_ros2(['node', 'list'], ros_env).stdout)
        # ... every list is complete (the two verbs run at the same time, one core busy).
        wrong = []
        for run in range(LIST_RUNS):
            with cli.start_ros2(['topic', 'list'], ros_env) as topics, \
                    cli.start_ros2(['node', 'list'], ros_env) as nodes:
                codes = (topics.proc.wait(timeout=60), nodes.proc.wait(timeout=60))
            got = (cli.log_text(topics).splitlines(), cli.log_text(nodes).splitlines())
            if codes != (0, 0) or got != (cli.GRAPH_TOPICS, cli.GRAPH_NODES):
                wrong.append((run, codes, got))
        assert all(p.poll() is None for p in procs)
    assert not wrong, f'{len(wrong)} of {LIST_RUNS} runs incomplete or failed: {wrong[:3]}'


def test_missing_node_and_topic_reported_by_the_warm_daemon(ros_env, cli):
    # A daemon that has had its discovery time (1 s here) reports a missing target at once:
    # the commands' own wait for a fresh participant (made 10 min here) is not spent.
    patient = dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='600')
    with cli.start_param_node(ros_env) as proc:
        started = cli.run_ros2(['daemon', 'start'], dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1'))
        assert started.returncode == 0, cli.describe(started)
        bbt.wait_for(lambda: '/bb_cli_param_node' in _listed(
            cli.run_ros2(['node', 'list'], ros_env)), 30.0, processes=[proc])
        bbt.wait_for(lambda: daemon.status(ros_env)['age_s'] > 1.0, 10.0)

        param = cli.run_ros2(['param', 'get', '/bb_absent', 'mode'], patient, timeout=60)
        assert (param.returncode, param.stdout, param.stderr) == (1, '', 'Node not found\n'), \
            cli.describe(param)
        info = cli.run_ros2(['node', 'info', '/bb_absent'], patient, timeout=60)
        assert (info.returncode, info.stdout, info.stderr) == (
            1, '', "Unable to find node '/bb_absent'\n"), cli.describe(info)
        topic = cli.run_ros2(['topic', 'info', '/bb_absent'], patient, timeout=60)
        assert (topic.returncode, topic.stderr) == (1, "Unknown topic '/bb_absent'\n"), \
            cli.describe(topic)
        # Jazzy's echo of an unknown topic: the warning (stdout), then the error, exit 1.
        echo = cli.run_ros2(['topic', 'echo', '/bb_absent'], patient, timeout=60)
        assert (echo.returncode, echo.stdout, echo.stderr) == (
            1, 'WARNING: topic [/bb_absent] does not appear to be published yet\n',
            'Could not determine the type for the passed topic\n'), cli.describe(echo)
        # A node that is there is found through the same daemon.
        got = cli.run_ros2(['param', 'get', '/bb_cli_param_node', 'mode'], patient, timeout=60)
        assert (got.returncode, got.stdout) == (0, 'String value is: lqr\n'), cli.describe(got)


def test_echo_of_missing_topic_without_daemon_fails_as_jazzy(ros_env, cli):
    quick = dict(ros_env, BB_ROS2CLI_DISCOVERY_WAIT='1.0')
    echo = cli.run_ros2(['topic', 'echo', '/bb_absent', '--no-daemon'], quick)
    assert (echo.returncode, echo.stdout, echo.stderr) == (
        1, 'WARNING: topic [/bb_absent] does not appear to be published yet\n',
        'Could not determine the type for the passed topic\n'), cli.describe(echo)
    assert daemon.status(ros_env) is None


def test_killed_daemon_is_replaced(ros_env, cli):
    """A daemon killed without cleaning up (its socket file left behind) does not block."""
    import signal
    assert cli.run_ros2(['daemon', 'start'], ros_env).returncode == 0
    pid = daemon.status(ros_env)['pid']
    os.kill(pid, signal.SIGKILL)
    bbt.wait_for(lambda: not daemon.process_alive(pid), 10.0)
    assert os.path.exists(daemon.socket_path(ros_env))
    status = cli.run_ros2(['daemon', 'status'], ros_env)
    assert status.stdout == 'The daemon is not running\n', cli.describe(status)
    start = cli.run_ros2(['daemon', 'start'], ros_env)
    assert start.stdout == 'The daemon has been started\n', cli.describe(start)
    assert daemon.status(ros_env)['pid'] != pid


def test_idle_daemon_exits_after_its_timeout(ros_env, cli):
    # As ros2cli's (two hours by default): BB_ROS2CLI_DAEMON_TIMEOUT shortens it.
    idle = dict(ros_env, BB_ROS2CLI_DAEMON_TIMEOUT='1')
    assert cli.run_ros2(['daemon', 'start'], idle).stdout == 'The daemon has been started\n'
    pid = daemon.status(ros_env)['pid']
    bbt.wait_for(lambda: not daemon.process_alive(pid), 30.0)
    assert cli.run_ros2(['daemon', 'status'], ros_env).stdout == 'The daemon is not running\n'
