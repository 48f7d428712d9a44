"""Live operation, counted: what a user runs by hand, many times, idle and with a core busy.

- ``recipe``: the README's shell recipe (``bb_bringup.graph_testing.run_readme_recipe``), stayed up;
- ``launcher``: ``scripts/balance.py`` with its real-time defaults, exit 0;
- ``cli``: the launcher in real time for a while with ``ros2`` commands run against the graph
  all along (``param get``/``set``, ``node info``, ``topic echo --once``): the controller's
  stale-estimate cuts and watchdog cuts, beside the same run without the commands.

Outcomes are counted, not timed; each figure is a count out of the runs made in this run.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

from bb_bringup.bench import common

CLI_COMMANDS = (
    ['param', 'get', '/balance_controller', 'mode'],
    ['param', 'set', '/balance_controller', 'fall_angle', '0.785'],
    ['node', 'info', '/tilt_estimator'],
    ['topic', 'echo', '/tilt', '--once'],
    ['node', 'list'],
)


def _launcher(domain_id: int, duration: float, extra=()) -> dict:
    from bb_bringup import graph_testing as bbt
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, 'summary.json')
        out = subprocess.run([sys.executable, *common.BALANCE, '--duration', f'{duration:g}',
                              '--domain-id', str(domain_id), '--summary-json', path, *extra],
                             env=bbt.graph_env(domain_id), capture_output=True, text=True,
                             timeout=duration * 5 + 120)
        figures = {}
        if os.path.isfile(path):
            with open(path, encoding='utf-8') as f:
                figures = json.load(f)
    figures['exit_code'] = out.returncode
    return figures


def _counter(figures: dict, name: str) -> int:
    st = figures.get('status', {}).get('/balance_controller/status', {})
    return int(st.get(f'data.counters.{name}', 0) or 0)


def run_counts(domain_id: int, runs: int, progress=print, loads=(0, 1)) -> dict:
    """Stayed-up counts of the recipe and the launcher default, idle (load 0) and one core busy."""
    from bb_bringup import graph_testing as bbt
    out = {}
    for load in loads:
        for kind in ('recipe', 'launcher'):
            ok = 0
            for i in range(runs):
                with bbt.busy_core(load):
                    if kind == 'recipe':
                        up = bbt.run_readme_recipe(domain_id)['stayed_up']
                    else:
                        up = _launcher(domain_id, 5.0, ('--seed', str(i)))['exit_code'] == 0
                ok += bool(up)
                progress(f'live: {kind}, {load} core(s) busy, run {i + 1}/{runs}: '
                         f'{"up" if up else "FELL"}')
            out[(kind, load)] = (ok, runs)
    return out


def _cli_loop(domain_id: int, stop: threading.Event, counts: dict) -> None:
    from bb_bringup import graph_testing as bbt
    ros2 = shutil.which('ros2')
    env = bbt.graph_env(domain_id)
    while not stop.is_set():
        for cmd in CLI_COMMANDS:
            if stop.is_set():
                return
            try:
                ok = subprocess.run([ros2, *cmd], env=env, capture_output=True,
                                    timeout=30).returncode == 0
            except subprocess.TimeoutExpired:   # e.g. the last `echo --once` outlived the graph
                ok = False
            counts['commands'] += 1
            counts['failed'] += not ok


def run_cli(domain_id: int, seconds: float, progress=print) -> dict:
    """Stale-estimate and watchdog cuts in a live run, without and with CLI commands."""
    out = {}
    for with_cli in (False, True):
        stop = threading.Event()
        counts = {'commands': 0, 'failed': 0}
        th = threading.Thread(target=_cli_loop, args=(domain_id, stop, counts), daemon=True)
        if with_cli:
            th.start()
        t0 = time.monotonic()
        fig = _launcher(domain_id, seconds)
        stop.set()
        if with_cli:
            th.join(timeout=60)
        out['with CLI' if with_cli else 'quiet'] = dict(
            stayed_up=bool(fig.get('stayed_up')), exit_code=fig['exit_code'],
            stale=_counter(fig, 'zero_stale_estimate'), watchdog=_counter(fig, 'watchdog_cuts'),
            wall=time.monotonic() - t0, **counts)
        progress(f'live cli: {"with" if with_cli else "without"} commands: '
                 f'{out["with CLI" if with_cli else "quiet"]}')
    return out


def report(counts: dict, cli: dict) -> str:
    lines = ['| run | idle | one core busy |', '|---|---|---|']
    for kind, label in (('recipe', 'README shell recipe, stayed up'),
                        ('launcher', 'launcher real-time default, exit 0')):
        cells = [f'{counts[(kind, load)][0]} / {counts[(kind, load)][1]}'
                 if (kind, load) in counts else 'not run' for load in (0, 1)]
        lines.append(f'| {label} | {cells[0]} | {cells[1]} |')
    lines += ['', '| live run | stayed up | stale-estimate cuts | watchdog cuts | CLI commands |',
              '|---|---|---|---|---|']
    for k, v in cli.items():
        lines.append(f"| {k} | {v['stayed_up']} | {v['stale']} | {v['watchdog']} | "
                     f"{v['commands']} ({v['failed']} failed) |")
    return '\n'.join(lines)
