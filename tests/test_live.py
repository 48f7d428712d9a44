"""Live operation: what a user runs by hand balances in real time, idle and with a core busy.

- the README's "A ROS 2 shell" recipe, started as written (five ``ros2 run`` commands, the sim
  last, all on sim time, the sim in real time): the body is held until the graph is ready,
  released, and stays up;
- the launcher's default, ``scripts/balance.py --duration 5``: exit 0 (stayed up).

Each with the machine idle and with one core kept busy by a spinning process the test starts.
The outcome is asserted (released, stayed up, what was counted), never a timing. The 20-run
figures are `scripts/bench.py live` (docs/benchmarks.md). A live run depends on the machine's
load of the moment, which a test cannot control: each test is tried at most twice (a second
failure fails it); the benchmark counts every run.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest

from bb_bringup import graph_testing as bbt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BALANCE = os.path.join(ROOT, 'scripts', 'balance.py')
UP_FOR = 5.0          # sim s after the release
LOADS = {'idle': 0, 'one core busy': 1}


def test_the_readme_recipe_is_what_this_test_runs():
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    nodes = ' '.join(f'"{pkg} {exe}"' for pkg, exe in bbt.README_NODES)
    assert f'for exe in {nodes}; do' in readme
    assert '  ros2 run $exe --ros-args -p use_sim_time:=true &' in readme
    assert f'ros2 run {" ".join(bbt.README_SIM)} &' in readme


@pytest.mark.flaky(reruns=1)
@pytest.mark.timeout(180)
@pytest.mark.parametrize('load', list(LOADS))
def test_readme_shell_recipe_balances_live(load, ros_domain):
    with bbt.busy_core(LOADS[load]):
        r = bbt.run_readme_recipe(ros_domain, up_for=UP_FOR)
    logs = '\n'.join(f'--- {k}\n{v}' for k, v in r['logs'].items())
    assert r['released_at'] is not None, f'{load}: never released ({r.get("error")}); {logs}'
    assert r['stayed_up'], (
        f'{load}: fell, peak |tilt| {math.degrees(r["peak"] or 0.0):.1f} deg after the release '
        f'at {r["released_at"]:.2f} s ({r.get("error")}); logs:\n{logs}')


@pytest.mark.flaky(reruns=1)
@pytest.mark.timeout(180)
@pytest.mark.parametrize('load', list(LOADS))
def test_launcher_real_time_default_stays_up(load, ros_domain, tmp_path):
    summary = tmp_path / 'summary.json'
    env = bbt.graph_env(ros_domain)
    with bbt.busy_core(LOADS[load]):
        out = subprocess.run([sys.executable, BALANCE, '--duration', '5', '--seed', '7',
                              '--domain-id', str(ros_domain), '--summary-json', str(summary)],
                             env=env, capture_output=True, text=True, timeout=150)
    assert out.returncode == 0, f'{load}: exit {out.returncode}\n{out.stdout[-3000:]}'
    figures = json.loads(summary.read_text())
    assert figures['stayed_up'] and figures['released_at'] is not None, figures
