"""Discovery: how long a fresh participant needs to see the graph's five nodes and their topics.

The five nodes are started as the launcher starts them (``balance.node_specs``, the launcher's
environment, one process each, real time); then a probe process makes ``tries`` fresh rclpy
participants one after the other (a new Context each, as a ``ros2 node list`` would) and times,
from just before ``rclpy.init`` (participant creation included):

- ``names``: until every node name of the graph is in ``get_node_names()``;
- ``topics``: until every topic the nodes publish (the contract's) has a publisher;
- ``seen``: when each node name and each topic was first seen (which one was late).

Each configuration (``baseline``: Fast DDS defaults, no XML profile, as before the profile;
``profile``: the workspace's profile, ``bb_bringup.launcher.processes.dds_profile_env``;
``server``: the profile, and a Fast DDS discovery server on 127.0.0.1 started before the graph,
every node its client through ``ROS_DISCOVERY_SERVER`` and the probe a super client through
``ROS_SUPER_CLIENT``, as introspection tools must be to see other nodes' topics) runs in its own
graph and its own probe process (Fast DDS reads its XML profile once per process), in
alternating blocks, idle and with one core kept busy (``bb_bringup.graph_testing.busy_core``).
The server is measured, not shipped (docs/discovery.md says why).
A try that has not seen everything after ``deadline`` counts as a miss (its time as > deadline).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time

from bb_bringup.bench import common

TRIES = 50
DEADLINE = 10.0          # s: a try that has not seen everything by then is a miss
TARGET = 0.5             # s: issue 12's target (all five nodes within 0.5 s, 99 of 100 tries)
READY_TIMEOUT = 60.0     # s: the graph must be seen whole once before the timed tries
POLL = 0.002             # s between two looks at the graph cache
CONFIGS = ('baseline', 'profile', 'server')
LOADS = ('idle', 'busy')
BLOCKS = 2               # blocks per configuration, alternating (baseline, profile, ...)
#: Topics the five nodes publish (docs/interfaces.md): the ``topics`` figure waits for each to
#: have a publisher.
TOPICS = ('/clock', '/sim/imu', '/sim/joint_states', '/sim/tilt', '/imu/data_raw',
          '/joint_states', '/tilt', '/imu/data', '/wheel_pwm')
def environment(config: str, domain_id: int, probe: bool = False) -> dict:
    """The environment of the graph (``probe``: of the probe) for ``config`` (the launcher's,
    on a domain). ``server``: the profile, and every participant a client of the discovery
    server of :func:`server_port` (the probe a super client, as introspection tools must be)."""
    from bb_bringup.launcher import balance
    from bb_bringup.launcher.processes import DDS_PROFILE_VARIABLE, dds_profile_env
    env = balance.graph_environment(domain_id)
    for name in (DDS_PROFILE_VARIABLE, 'BB_DDS_PROFILE', 'ROS_DISCOVERY_SERVER',
                 'ROS_SUPER_CLIENT'):
        env.pop(name, None)
    if config in ('profile', 'server'):
        env = dds_profile_env(env)
    elif config == 'baseline':
        env['BB_DDS_PROFILE'] = 'off'      # the documented switch (NodeGraph honours it)
    else:
        raise ValueError(f'unknown configuration {config!r}: one of {CONFIGS}')
    if config == 'server':
        env['ROS_DISCOVERY_SERVER'] = f'127.0.0.1:{server_port(domain_id)}'
        if probe:
            env['ROS_SUPER_CLIENT'] = 'TRUE'
    return env


def server_port(domain_id: int) -> int:
    """The discovery server's UDP port for a domain: the last port of the domain's own RTPS
    port block (7400 + 250 * domain + 249, 65535 for domain 232 whose block is cut short),
    which no participant of another domain uses."""
    return min(7400 + 250 * int(domain_id) + 249, 65535)


#: Fast DDS's XML namespace, and the GUID prefix of server 0 (the first, here the only, entry of
#: ROS_DISCOVERY_SERVER: its clients expect this prefix).
XML_NS = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'
SERVER_PREFIX = '44.53.00.5f.45.50.52.4f.53.49.4d.41'


def server_profile(profile_file: str, port: int) -> str:
    """The discovery server's XML profile: the workspace profile's participant (its discovery
    timings, one source) as a SERVER with the prefix of server 0, its discovery locator
    127.0.0.1:``port``, and UDPv4 on the loopback interface only (the wheels' tool binds to
    every interface otherwise)."""
    import xml.etree.ElementTree as ET
    ET.register_namespace('', XML_NS)

    def q(tag):
        return f'{{{XML_NS}}}{tag}'

    def sub(parent, tag, text=None):
        e = parent.find(q(tag))
        if e is None:
            e = ET.SubElement(parent, q(tag))
        if text is not None:
            e.text = text
        return e

    source = ET.parse(profile_file).getroot()
    participant = next(e for e in source if e.tag == q('participant')
                       and e.get('is_default_profile') == 'true')
    participant.set('profile_name', 'balancebot_discovery_server')
    root = ET.Element(q('profiles'))
    descriptor = sub(sub(root, 'transport_descriptors'), 'transport_descriptor')
    sub(descriptor, 'transport_id', 'loopback_udp')
    sub(descriptor, 'type', 'UDPv4')
    sub(sub(descriptor, 'interfaceWhiteList'), 'address', '127.0.0.1')
    root.append(participant)
    rtps = sub(participant, 'rtps')
    sub(rtps, 'prefix', SERVER_PREFIX)
    sub(sub(rtps, 'userTransports'), 'transport_id', 'loopback_udp')
    sub(rtps, 'useBuiltinTransports', 'false')
    builtin = sub(rtps, 'builtin')
    sub(sub(builtin, 'discovery_config'), 'discoveryProtocol', 'SERVER')
    udp = sub(sub(sub(builtin, 'metatrafficUnicastLocatorList'), 'locator'), 'udpv4')
    sub(udp, 'address', '127.0.0.1')
    sub(udp, 'port', str(port))
    # the rtps children in the order of Fast DDS's XSD (prefix, builtin, ..., userTransports)
    order = ['prefix', 'builtin', 'userTransports', 'useBuiltinTransports']

    def rank(e):
        tag = e.tag.split('}')[1]
        return order.index(tag) if tag in order else len(order)
    children = sorted(rtps, key=rank)
    for e in children:
        rtps.remove(e)
    rtps.extend(children)
    return ET.tostring(root, encoding='unicode', xml_declaration=True)


def server_command(xml_file: str) -> tuple[list[str], dict]:
    """Fast DDS's discovery server (the wheels' ``fast-discovery-server``) with the XML profile
    ``xml_file`` (:func:`server_profile`), and the environment it needs: the binary's run path
    misses the wheels' libraries (``$VIRTUAL_ENV/lib``, ``ros_fastrtps.libs``), which the
    wheels' start-up hook puts on this interpreter's LD_LIBRARY_PATH; named here too, so the
    server does not depend on that hook."""
    import sysconfig
    exe = os.path.join(sys.prefix, 'bin', 'fast-discovery-server')
    libs = [os.path.join(sys.prefix, 'lib'),
            os.path.join(sysconfig.get_paths()['platlib'], 'ros_fastrtps.libs')]
    old = os.environ.get('LD_LIBRARY_PATH')
    env = {'LD_LIBRARY_PATH': os.pathsep.join(libs + ([old] if old else []))}
    return [exe, '-x', xml_file], env


@contextlib.contextmanager
def discovery_server(env: dict, log_dir: str, domain_id: int):
    """The discovery server of ``domain_id`` for the ``with`` block (waits until it runs)."""
    from bb_bringup.launcher.processes import DDS_PROFILE_VARIABLE
    xml_file = os.path.join(log_dir, 'discovery_server.xml')
    with open(xml_file, 'w', encoding='utf-8') as f:
        f.write(server_profile(env[DDS_PROFILE_VARIABLE], server_port(domain_id)))
    cmd, extra = server_command(xml_file)
    log = open(os.path.join(log_dir, 'discovery_server.log'), 'w+', encoding='utf-8')
    proc = subprocess.Popen(cmd, env=dict(env, **extra), stdout=log, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + READY_TIMEOUT
        while True:
            log.seek(0)
            text = log.read()
            if 'Server is running' in text:
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f'the discovery server did not start ({cmd}): {text}')
            time.sleep(0.05)
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@contextlib.contextmanager
def start_graph(env: dict, log_dir: str):
    """The launcher's five nodes (real time, robot upright, the sim running "forever")."""
    from bb_bringup.launcher import balance
    from bb_bringup.launcher.processes import NodeGraph
    opts = balance.Options(duration=1.0e6, initial_tilt=0.0).validate()
    params = balance.write_params_file(balance.run_parameters(opts), log_dir)
    with NodeGraph(env, log_dir) as graph:
        for spec in balance.node_specs(opts, params):
            graph.start(spec)
        yield graph


def probe_command(tries: int, deadline: float) -> list[str]:
    """The probe process."""
    return [sys.executable, '-m', 'bb_bringup.bench.discovery', '--probe', str(tries), str(deadline)]


def measure(config: str, load: str, tries: int, domain_id: int,
            deadline: float = DEADLINE) -> dict:
    """One block: a graph in ``config``, ``tries`` fresh participants; the times in s."""
    env = environment(config, domain_id)
    with tempfile.TemporaryDirectory(prefix='bb-discovery-') as log_dir, \
            (discovery_server(env, log_dir, domain_id) if config == 'server'
             else contextlib.nullcontext()), \
            start_graph(env, log_dir) as graph:
        proc = subprocess.run(probe_command(tries, deadline),
                              env=environment(config, domain_id, probe=True),
                              capture_output=True, text=True,
                              timeout=READY_TIMEOUT + tries * (deadline + 5.0))
        dead = [p.name for p in graph.unexpected_exits()]
        if proc.returncode != 0 or dead:
            logs = '\n'.join(f'--- {p.name}:\n{p.log_tail(8)}' for p in graph.processes)
            raise RuntimeError(f'discovery probe ({config}, {load}) failed with '
                               f'{proc.returncode}, nodes exited: {dead}\n{proc.stderr[-2000:]}'
                               f'\n{logs}')
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out.update(config=config, load=load)
    return out


def run(tries: int = TRIES, loads=LOADS, configs=CONFIGS, blocks: int = BLOCKS,
        domain: int | None = None, deadline: float = DEADLINE, progress=print) -> dict:
    """Every configuration under every load, in alternating blocks; the merged tries."""
    from bb_bringup import graph_testing as bbt      # the tests' load generator (one core kept busy)
    blocks = max(1, min(blocks, tries // 5))
    sizes = [tries // blocks + (1 if i < tries % blocks else 0) for i in range(blocks)]
    results = {}
    with common.Domain(domain) as dom:
        for load in loads:
            with (bbt.busy_core(1) if load == 'busy' else contextlib.nullcontext()):
                for size in sizes:
                    for config in configs:
                        progress(f'discovery: {config}, {load}, {size} tries ...')
                        r = measure(config, load, size, dom.domain_id, deadline)
                        merged = results.setdefault((config, load), {
                            'config': config, 'load': load, 'names': [], 'topics': [],
                            'init': [], 'seen': [], 'profile_file': r['profile_file']})
                        for k in ('names', 'topics', 'init', 'seen'):
                            merged[k] += r[k]
    return {'tries': tries, 'deadline': deadline, 'target': TARGET,
            'runs': [figures(r, deadline) for r in results.values()]}


def figures(r: dict, deadline: float) -> dict:
    """Percentiles of one configuration's tries (a miss counts as ``inf``)."""
    out = dict(r)
    for k in ('names', 'topics'):
        xs = [math.inf if x is None else x for x in r[k]]
        finite = [x for x in xs if math.isfinite(x)]
        s = common.summary(finite + [deadline] * (len(xs) - len(finite)))
        s.update(missed=len(xs) - len(finite), within=sum(x <= TARGET for x in xs), n=len(xs))
        out[k + '_summary'] = s
    return out


def report(res: dict) -> str:
    from bb_bringup.bench.common import table
    rows = []
    by = {}
    for r in res['runs']:
        by[(r['config'], r['load'])] = r
        for k in ('names', 'topics'):
            s = r[k + '_summary']
            miss = f" ({s['missed']} > {res['deadline']:g} s)" if s['missed'] else ''

            def ms(x, s=s):
                return ('>' if s['missed'] and x >= res['deadline'] else '') + f'{x * 1e3:.0f}'
            rows.append([r['config'], r['load'], k, ms(s['p50']), ms(s['p90']), ms(s['p99']),
                         ms(s['max']), f"{s['within']}/{s['n']}{miss}"])
    lines = [table(rows, ['config', 'load', 'seen', 'median ms', 'p90 ms', 'p99 ms', 'max ms',
                          f'within {TARGET:g} s'])]
    lines.append('(from just before rclpy.init of a fresh participant; names: every node name '
                 'in the graph; topics: every published topic with a publisher)')
    for r in res['runs']:
        if r['config'] == 'profile':
            lines.append(f"profile: {r['profile_file']}")
            break
    for r in res['runs']:
        s = r['names_summary']
        ok = s['within'] >= math.ceil(0.99 * s['n'])
        lines.append(f'{"MET   " if ok else "MISSED"} {r["config"]}, {r["load"]}: all five nodes '
                     f'seen within {TARGET:g} s in {s["within"]} of {s["n"]} tries (target: 99 %)')
    return '\n'.join(lines)


# -------------------------------------------------------------------------- the probe process
def probe(tries: int, deadline: float) -> dict:
    """``tries`` fresh participants, one after the other, in this process (run with the
    configuration's environment). The first, untimed, waits until the graph is whole."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from bb_bringup.launcher import balance
    nodes = set(balance.NODE_NAMES)

    def one(timeout: float):
        """(init s, names s, topics s, {node or topic: first seen s}); None: not seen."""
        t0 = time.perf_counter()
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = Node('bb_discovery_probe', context=ctx)
            t_init = time.perf_counter() - t0
            seen = {}
            while len(seen) < len(nodes) + len(TOPICS):
                now = time.perf_counter() - t0
                if now > timeout:
                    break
                for name in nodes.intersection(node.get_node_names()).difference(seen):
                    seen[name] = now
                for topic in TOPICS:
                    if topic not in seen and node.count_publishers(topic):
                        seen[topic] = now
                time.sleep(POLL)
            node.destroy_node()
            t_names = max(seen[n] for n in nodes) if nodes <= set(seen) else None
            t_topics = max(seen[t] for t in TOPICS) if set(TOPICS) <= set(seen) else None
            return t_init, t_names, t_topics, seen
        finally:
            ctx.try_shutdown()

    _, n, t, _ = one(READY_TIMEOUT)
    if n is None or t is None:
        raise RuntimeError(f'the graph was not seen whole within {READY_TIMEOUT:g} s')
    out = {'names': [], 'topics': [], 'init': [], 'seen': [],
           'profile_file': os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE')}
    for _ in range(tries):
        i, n, t, seen = one(deadline)
        out['seen'].append(seen)
        out['init'].append(i)
        out['names'].append(n)
        out['topics'].append(t)
    return out


if __name__ == '__main__':
    if len(sys.argv) == 4 and sys.argv[1] == '--probe':
        print(json.dumps(probe(int(sys.argv[2]), float(sys.argv[3]))))
    else:
        sys.exit('usage: python -m bb_bringup.bench.discovery --probe TRIES DEADLINE '
                 '(run by scripts/bench.py)')
