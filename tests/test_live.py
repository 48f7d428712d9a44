"""Live operation: what a user runs by hand balances in real time, idle and with a core busy.

- the README's "A ROS 2 shell" recipe, started as written (five ``ros2 run`` commands, the sim
  last, all on sim time, the sim in real time): the body is held until the graph is ready,
  released, and stays up;
- the launcher's default, ``scripts/balance.py --duration 5``: exit 0 (stayed up).

Each with the machine idle and with one core kept busy by a spinning process the test starts.
The outcome is asserted (released, stayed up, what was counted), never a timing. The 20-run
figures are `scripts/bench.py live` (docs/benchmarks.md).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys

import pytest
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64, String

import bb_graph_testing as bbt

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BALANCE = os.path.join(ROOT, 'scripts', 'balance.py')
FALL_ANGLE = 0.785
UP_FOR = 5.0          # sim s after the release
LOADS = {'idle': 0, 'one core busy': 1}

# The README's recipe, word for word (README.md, "A ROS 2 shell").
README_NODES = [['bb_imu', 'imu_node'], ['bb_imu', 'encoder_node'],
                ['bb_kalman', 'kalman_node'], ['bb_control', 'lqr_node']]
README_SIM = ['bb_sim', 'sim_node', '--ros-args', '-p', 'use_sim_time:=true',
              '-p', 'initial_tilt:=0.1']


def test_the_readme_recipe_is_what_this_test_runs():
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        readme = f.read()
    assert 'for exe in "bb_imu imu_node" "bb_imu encoder_node" "bb_kalman kalman_node" ' \
           '"bb_control lqr_node"; do' in readme
    assert '  ros2 run $exe --ros-args -p use_sim_time:=true &' in readme
    assert 'ros2 run bb_sim sim_node --ros-args -p use_sim_time:=true -p initial_tilt:=0.1 &' \
        in readme


def _ros2():
    exe = shutil.which('ros2')
    assert exe, 'the ros2 command is not on PATH (run through scripts/test.sh)'
    return exe


@pytest.mark.timeout(180)
@pytest.mark.parametrize('load', list(LOADS))
def test_readme_shell_recipe_balances_live(load, ros_env, test_node):
    node, executor = test_node
    tilts, status = [], []
    node.create_subscription(Float64, '/sim/tilt', lambda m: tilts.append(m.data),
                             qos_profile_sensor_data)
    node.create_subscription(String, '/sim/status', lambda m: status.append(json.loads(m.data)),
                             10)
    ros2 = _ros2()
    with bbt.busy_core(LOADS[load]):
        procs = [bbt.NodeProcess([ros2, 'run', *exe, '--ros-args', '-p', 'use_sim_time:=true'],
                                 ros_env, name=exe[1]) for exe in README_NODES]
        procs.append(bbt.NodeProcess([ros2, 'run', *README_SIM], ros_env, name='sim_node'))
        try:
            def released():
                return bool(status) and status[-1].get('released_at') is not None
            bbt.wait_for(released, 60.0, executor, processes=procs,
                         describe=lambda: f'last /sim/status {status[-1:]}')
            t_release = status[-1]['released_at']
            n0 = len(tilts)
            bbt.wait_for(lambda: status[-1]['sim_time'] >= t_release + UP_FOR, 60.0, executor,
                         processes=procs, describe=lambda: f'status {status[-1]}')
        finally:
            for p in reversed(procs):
                p.stop()
    after = tilts[n0:]
    assert after, 'no /sim/tilt heard after the release'
    peak = max(abs(t) for t in after)
    assert peak < FALL_ANGLE, (
        f'fell ({load}): peak |tilt| {math.degrees(peak):.1f} deg after the release at '
        f'{t_release:.2f} s; logs:\n' + '\n'.join(f'--- {p.name}\n{p.output()[-1500:]}'
                                                  for p in procs))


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
