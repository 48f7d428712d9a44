"""Benchmark of the ros2 daemon: list completeness and missing-target latency, with and without.

    python tools/bb_ros2cli/test/bench_cli_daemon.py [--runs N] [--no-load]

Against the five-process fixture graph of the tests (``fixture_graph`` of conftest.py), with one
core kept busy, in a ROS_DOMAIN_ID of its own: ``ros2 topic list`` / ``ros2 node list`` run
N times each with ``--no-daemon`` (a fresh participant, 0.5 s spin time) and N times through a
daemon that has seen the graph; then ``ros2 param get /bb_absent x`` and ``ros2 topic echo
/bb_absent`` are timed both ways. Prints a Markdown table.
"""

import argparse
import statistics
import sys
import time

from bb_common import testing as bbt

# The tests' helpers, from the conftest.py beside this script (Python puts a script's own
# directory first on the module path).
import conftest as cli

DEFAULT_RUNS = 50


def _complete(args, env, expected, runs):
    ok, seconds = 0, []
    for _ in range(runs):
        t0 = time.monotonic()
        result = cli.run_ros2(args, env, timeout=60)
        seconds.append(time.monotonic() - t0)
        ok += result.returncode == 0 and result.stdout.splitlines() == expected
    return ok, seconds


def _timed(args, env, runs=5):
    seconds, codes = [], set()
    for _ in range(runs):
        t0 = time.monotonic()
        codes.add(cli.run_ros2(args, env, timeout=60).returncode)
        seconds.append(time.monotonic() - t0)
    return seconds, codes


def run(runs: int = DEFAULT_RUNS, load: bool = True) -> list[tuple]:
    lease = bbt.allocate_domain()
    env = bbt.graph_env(lease.domain_id)
    rows = []
    try:
        with cli.fixture_graph(env, load=load):
            bbt.wait_for(lambda: cli.run_ros2(['node', 'list', '--no-daemon', '--spin-time', '5'],
                                              env).stdout.splitlines() == cli.GRAPH_NODES, 60.0)
            for verb, expected in (('topic', cli.GRAPH_TOPICS), ('node', cli.GRAPH_NODES)):
                ok, s = _complete([verb, 'list', '--no-daemon'], env, expected, runs)
                rows.append((f'ros2 {verb} list', 'no daemon', f'{ok}/{runs}', s))
            assert cli.run_ros2(['daemon', 'start'], env).returncode == 0
            bbt.wait_for(lambda: cli.run_ros2(['node', 'list'], env).stdout.splitlines()
                         == cli.GRAPH_NODES, 60.0)
            for verb, expected in (('topic', cli.GRAPH_TOPICS), ('node', cli.GRAPH_NODES)):
                ok, s = _complete([verb, 'list'], env, expected, runs)
                rows.append((f'ros2 {verb} list', 'daemon', f'{ok}/{runs}', s))
            bbt.wait_for(lambda: 'Node not found' in cli.run_ros2(
                ['param', 'get', '/bb_absent', 'x'], env).stderr, 30.0)  # daemon settled
            for how, extra in (('daemon', []), ('no daemon', ['--no-daemon'])):
                for cmd in (['param', 'get', '/bb_absent', 'x'], ['node', 'info', '/bb_absent'],
                            ['topic', 'echo', '/bb_absent']):
                    s, codes = _timed(cmd + extra, env)
                    rows.append(('ros2 ' + ' '.join(cmd), how, f'exit {sorted(codes)}', s))
    finally:
        cli.stop_daemon(env)
        lease.release()
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=DEFAULT_RUNS,
                        help=f'runs of each list verb each way (default {DEFAULT_RUNS})')
    parser.add_argument('--no-load', action='store_true', help='no busy core')
    args = parser.parse_args(argv)
    rows = run(runs=args.runs, load=not args.no_load)
    print('| command | graph from | complete / outcome | median s | max s |')
    print('|---|---|---|---|---|')
    for cmd, how, outcome, s in rows:
        print(f'| `{cmd}` | {how} | {outcome} | {statistics.median(s):.2f} | {max(s):.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
