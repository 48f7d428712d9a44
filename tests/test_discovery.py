"""The workspace's Fast DDS profile (docs/discovery.md): well-formed, timings only, loaded by the
nodes as the launcher, env.sh and the tests start them, and a fresh participant sees the graph.

No timed assertions: the discovery figures are a benchmark (scripts/bench.py discovery); here
only outcomes, with generous deadlines.
"""

from __future__ import annotations

import filecmp
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

from bb_bringup import graph_testing as bbt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from bb_bringup.bench import discovery
from bb_bringup.launcher.processes import DDS_PROFILE_VARIABLE, NodeGraph, NodeSpec

PROFILE = os.path.join(ROOT, 'ros2_ws', 'src', 'bb_common', 'config', 'fastdds.xml')
NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
ENV_SH = os.path.join(ROOT, 'scripts', 'env.sh')
#: What would change where DDS talks (transports, locators, peers, discovery protocol, domain):
#: the discovery range and ROS_STATIC_PEERS decide that, never the profile.
NOT_IN_PROFILE = ('transport_descriptors', 'userTransports', 'useBuiltinTransports',
                  'initialPeersList', 'metatrafficUnicastLocatorList',
                  'metatrafficMulticastLocatorList', 'defaultUnicastLocatorList',
                  'defaultMulticastLocatorList', 'discoveryProtocol', 'discoveryServersList',
                  'interfaceWhiteList', 'domainId', 'ignoreParticipantFlags')
#: A Python process that creates one participant (rclpy node) and exits.
ONE_PARTICIPANT = ('import rclpy; rclpy.init(); n = rclpy.create_node("bb_profile_check"); '
                   'print("participant created", flush=True); n.destroy_node(); '
                   'rclpy.shutdown()')


def _seconds(element) -> float:
    return (int(element.findtext(f'{NS}sec', '0'))
            + int(element.findtext(f'{NS}nanosec', '0')) * 1e-9)


def _environ(pid: int) -> dict:
    """The environment of process ``pid``. Read once its exec is done: a vfork()ed child lets
    its parent go on before the kernel has set up the new program's environment (read empty)."""
    def read():
        with open(f'/proc/{pid}/environ', 'rb') as f:
            return f.read()
    bbt.wait_for(lambda: bool(read()), 10.0, describe=lambda: f'/proc/{pid}/environ is empty')
    return dict(i.decode(errors='replace').split('=', 1) for i in read().split(b'\0')
                if b'=' in i)


def test_profile_is_well_formed_and_sets_timings_only():
    root = ET.parse(PROFILE).getroot()
    assert root.tag == f'{NS}profiles', root.tag
    defaults = {e.tag[len(NS):]: e for e in root if e.get('is_default_profile') == 'true'}
    assert set(defaults) == {'participant', 'data_writer', 'data_reader'}, defaults
    tags = {e.tag[len(NS):] for e in root.iter()}
    assert not tags & set(NOT_IN_PROFILE), f'the profile must not set {tags & set(NOT_IN_PROFILE)}'
    disc = defaults['participant'].find(f'{NS}rtps/{NS}builtin/{NS}discovery_config')
    announce = _seconds(disc.find(f'{NS}leaseAnnouncement'))
    lease = _seconds(disc.find(f'{NS}leaseDuration'))
    initial = disc.find(f'{NS}initialAnnouncements')
    assert int(initial.findtext(f'{NS}count')) >= 1 and _seconds(initial.find(f'{NS}period')) > 0
    assert 0.0 < announce <= 0.5, f'announcement period {announce} s'
    assert lease >= 10 * announce, f'lease {lease} s: fewer than 10 announcements per lease'
    for e in root.iter():
        if e.find(f'{NS}sec') is not None or e.find(f'{NS}nanosec') is not None:
            assert 0.0 < _seconds(e) < 60.0, f'{e.tag}: {_seconds(e)} s'


def test_fast_dds_parses_the_profile_without_an_error(ros_env, tmp_path):
    """Fast DDS reads the profile a node is given and reports nothing wrong; a broken copy is
    reported (so the check can fail)."""
    def start(profile):
        env = dict(ros_env, **{DDS_PROFILE_VARIABLE: profile})
        return subprocess.run([sys.executable, '-c', ONE_PARTICIPANT], env=env,
                              capture_output=True, text=True, timeout=60)
    ok = start(bbt.graph_env(0)[DDS_PROFILE_VARIABLE])
    assert ok.returncode == 0 and 'participant created' in ok.stdout, ok.stdout + ok.stderr
    assert 'XMLPARSER' not in ok.stdout + ok.stderr, ok.stdout + ok.stderr
    broken = tmp_path / 'broken.xml'
    with open(PROFILE, encoding='utf-8') as f:
        broken.write_text(f.read().replace('<count>10</count>', '<count>ten</count>'))
    bad = start(str(broken))
    assert 'XMLPARSER' in bad.stdout + bad.stderr, \
        f'a broken profile was not reported: {bad.stdout + bad.stderr}'


def _env_sh(*lines: str, **env) -> str:
    base = {k: v for k, v in os.environ.items()
            if k not in (DDS_PROFILE_VARIABLE, 'BB_DDS_PROFILE')}
    script = '\n'.join(lines)
    return subprocess.run(['bash', '-c', script], env=dict(base, **env), capture_output=True,
                          text=True, check=True).stdout.strip()


def test_env_sh_sets_the_profile_unless_chosen_or_switched_off(tmp_path):
    echo = f'echo "${{{DDS_PROFILE_VARIABLE}:-}}"'
    path = _env_sh(f'source {ENV_SH}', echo)
    assert os.path.isfile(path) and path.endswith('bb_common/config/fastdds.xml'), path
    assert filecmp.cmp(path, PROFILE, shallow=False), f'{path} is not the workspace profile'
    own = str(tmp_path / 'mine.xml')
    assert _env_sh(f'source {ENV_SH}', echo, **{DDS_PROFILE_VARIABLE: own}) == own
    assert _env_sh(f'source {ENV_SH}', echo, BB_DDS_PROFILE='off') == ''
    # switched off after a first sourcing: the second one takes it away again
    assert _env_sh(f'source {ENV_SH}', f'BB_DDS_PROFILE=off source {ENV_SH}', echo) == ''
    # the user's discovery range stays (README "Across machines")
    assert _env_sh(f'source {ENV_SH}', 'echo $ROS_AUTOMATIC_DISCOVERY_RANGE',
                   ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET') == 'SUBNET'


def test_launcher_and_test_nodes_see_the_profile(ros_domain, tmp_path):
    """A node started by the launcher's NodeGraph (from the launcher's environment, with and
    without the switch) and by the tests' graph_env has the profile in its environment."""
    from bb_bringup.launcher import balance
    node = [bbt.find_executable('bb_imu', 'imu_node')]
    env = {k: v for k, v in balance.graph_environment(ros_domain).items()
           if k not in (DDS_PROFILE_VARIABLE, 'BB_DDS_PROFILE')}
    own = str(tmp_path / 'mine.xml')      # a user's own profile (a copy of ours)
    shutil.copy(PROFILE, own)
    cases = {'default': ({}, bbt.graph_env(ros_domain)[DDS_PROFILE_VARIABLE]),
             'off': ({'BB_DDS_PROFILE': 'off'}, None),
             'own': ({DDS_PROFILE_VARIABLE: own}, own)}
    for name, (extra, expected) in cases.items():
        log_dir = tmp_path / name
        log_dir.mkdir()
        with NodeGraph(dict(env, **extra), str(log_dir)) as graph:
            proc = graph.start(NodeSpec('imu', node))
            seen = _environ(proc.pid).get(DDS_PROFILE_VARIABLE)
        assert seen == expected, f'{name}: the node saw {DDS_PROFILE_VARIABLE}={seen!r}'
    expected = cases['default'][1]
    assert filecmp.cmp(expected, PROFILE, shallow=False), f'{expected} is not {PROFILE}'
    with bbt.start_node('bb_imu', 'imu_node', bbt.graph_env(ros_domain)) as proc:
        assert _environ(proc.proc.pid).get(DDS_PROFILE_VARIABLE) == expected
    assert os.environ.get(DDS_PROFILE_VARIABLE) == expected, 'the test process has no profile'


@pytest.mark.timeout(180)
def test_a_fresh_participant_sees_the_five_nodes_and_their_topics(ros_domain, tmp_path):
    """The launcher's five nodes, with the profile; a participant created afterwards sees every
    node name and a publisher on every topic they publish (a generous deadline, no timing)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from bb_bringup.launcher import balance
    env = bbt.graph_env(ros_domain)
    with discovery.start_graph(env, str(tmp_path)) as graph:
        for p in graph.processes:
            assert _environ(p.pid).get(DDS_PROFILE_VARIABLE) == env[DDS_PROFILE_VARIABLE], p.name
        ctx = Context()
        rclpy.init(context=ctx, domain_id=ros_domain)
        try:
            probe = Node('bb_fresh_probe', context=ctx)

            def missing():
                names = set(balance.NODE_NAMES) - set(probe.get_node_names())
                return names | {t for t in discovery.TOPICS if not probe.count_publishers(t)}

            bbt.wait_for(lambda: not missing(), 60.0,
                         describe=lambda: f'not seen: {sorted(missing())}; nodes exited: '
                                          f'{[p.name for p in graph.unexpected_exits()]}')
            assert not graph.unexpected_exits(), [p.log_tail() for p in graph.unexpected_exits()]
            probe.destroy_node()
        finally:
            ctx.try_shutdown()


# ------------------------------------------- the benchmark's discovery-server configuration
def test_server_configuration_is_on_loopback_and_introspection_is_a_super_client():
    """bench discovery's ``server``: every participant a client of a server on 127.0.0.1, in
    a port of the domain's own RTPS block; only the probe (an introspection tool) a super
    client; the profile's timings kept; the other configurations untouched."""
    for domain in (0, 1, 101, 231, 232):
        port = discovery.server_port(domain)
        block = 7400 + 250 * domain
        assert block + 10 + 2 * 62 < port < block + 250 and port <= 65535, (domain, port)
        graph = discovery.environment('server', domain)
        probe = discovery.environment('server', domain, probe=True)
        assert graph['ROS_DISCOVERY_SERVER'] == probe['ROS_DISCOVERY_SERVER'] == \
            f'127.0.0.1:{port}'
        assert 'ROS_SUPER_CLIENT' not in graph and probe['ROS_SUPER_CLIENT'] == 'TRUE'
        assert graph[DDS_PROFILE_VARIABLE] == discovery.environment('profile', domain)[
            DDS_PROFILE_VARIABLE]
        assert graph['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        for config in ('baseline', 'profile'):
            env = discovery.environment(config, domain, probe=True)
            assert not {'ROS_DISCOVERY_SERVER', 'ROS_SUPER_CLIENT'} & set(env), config
    root = ET.fromstring(discovery.server_profile(PROFILE, 7649))
    server = next(e for e in root if e.tag == f'{NS}participant')
    disc = server.find(f'{NS}rtps/{NS}builtin/{NS}discovery_config')
    assert disc.findtext(f'{NS}discoveryProtocol') == 'SERVER'
    ours = ET.parse(PROFILE).getroot().find(f'{NS}participant/{NS}rtps/{NS}builtin/'
                                            f'{NS}discovery_config')
    for e in ours:      # the workspace profile's timings, not a copy of them
        assert _seconds(disc.find(e.tag)) == _seconds(e), e.tag
    locators = [(u.findtext(f'{NS}address'), u.findtext(f'{NS}port')) for u in root.iter(
        f'{NS}udpv4')]
    assert locators == [('127.0.0.1', '7649')], locators
    assert [a.text for a in root.iter(f'{NS}address')] == ['127.0.0.1', '127.0.0.1']
    assert server.findtext(f'{NS}rtps/{NS}useBuiltinTransports') == 'false'
    with pytest.raises(ValueError):
        discovery.environment('nonsense', 0)


def _udp_sockets(port: int) -> list[str]:
    """Local addresses of the UDP sockets bound to ``port`` (/proc/net/udp, hex)."""
    with open('/proc/net/udp', encoding='ascii') as f:
        rows = [line.split()[1] for line in f.readlines()[1:]]
    return [r for r in rows if int(r.split(':')[1], 16) == port]


def test_the_wheels_discovery_server_starts_and_listens_on_loopback_only(ros_domain, tmp_path):
    """The server the benchmark starts runs from the wheels (their libraries found) and its
    discovery port is bound to 127.0.0.1 and nothing else; it is gone after the block."""
    port = discovery.server_port(ros_domain)
    env = discovery.environment('server', ros_domain)
    with discovery.discovery_server(env, str(tmp_path), ros_domain) as proc:
        assert proc.poll() is None
        bound = _udp_sockets(port)
        assert bound == ['0100007F:%04X' % port], f'port {port} bound as {bound}'
        log = (tmp_path / 'discovery_server.log').read_text()
        assert 'SERVER' in log and f'127.0.0.1]:{port}' in log, log
    assert proc.poll() is not None and not _udp_sockets(port)
