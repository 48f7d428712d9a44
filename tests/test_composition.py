"""The graph composed in one process (``scripts/balance.py --composed``, bb_bringup.container).

- the container's own rules without a graph: names of components, which node raised;
- a lockstep composed run gives the multi-process run's /tilt, bit for bit (same seed), with
  the messages between its nodes handed over in the process (bb_bringup.intra_process);
- a node that raises inside the container stops the graph, motors at zero, and the verdict
  names it (exit 3), as for a dead process.
"""

from __future__ import annotations

import glob
import os
import re
import subprocess

import pytest

from bb_bringup import container
from bb_bringup.launcher import balance, recording

HERE = os.path.dirname(os.path.abspath(__file__))
FAILING = os.path.join(HERE, 'composed_failing_node.py') + ':FailingController'

pytestmark = pytest.mark.timeout(240)


def run(ros_domain, **options):
    options.setdefault('lockstep', True)
    options.setdefault('quiet', True)
    return balance.run(domain_id=ros_domain, **options)


# -- the container's rules -------------------------------------------------------------------
def test_components_are_found_by_executable_name():
    from bb_control.controller_node import pid_component
    from bb_sim.sim_node import SimNode
    assert container.resolve('bb_sim/sim_node') is SimNode
    assert container.resolve('bb_control/pid_node') is pid_component
    assert container.resolve('bb_control.controller_node:pid_component') is pid_component
    with pytest.raises(LookupError, match='bb_kalman/kalman_node'):   # lists what exists
        container.resolve('bb_kalman/no_such_node')


def test_an_unknown_component_is_refused_with_status_2(ros_env):
    exe = balance.find_executable('bb_bringup', 'component_container')
    proc = subprocess.run([exe, 'bb_imu/imu_node', 'bb_nope/x', '--ros-args', '-p', 'a:=1'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "component 'bb_nope/x' not found" in proc.stderr, proc


def test_the_node_whose_callback_raised_is_named():
    class FakeNode:
        def __init__(self, name):
            self.name = name

        def get_name(self):
            return self.name

        def callback(self):
            raise RuntimeError('x')

    a, b = FakeNode('a'), FakeNode('b')
    try:
        b.callback()
    except RuntimeError as exc:
        assert container.culprit(exc, [a, b]) == 'b'
        assert container.culprit(exc, [a]) is None


def test_composed_refuses_what_needs_one_process_per_node():
    for bad in ({'kills': ['1:imu']}, {'hardware': 'emulated'}):
        with pytest.raises(balance.UsageError, match='not with --composed'):
            balance.Options(composed=True, **bad).validate()


# -- the composed graph ----------------------------------------------------------------------
def test_composed_lockstep_gives_the_multi_process_tilt_bit_for_bit(ros_domain, tmp_path):
    duration = 2.0
    for _ in range(2):
        # A command the sim refused (foreign_commands: heard from a publisher other than the
        # controller, a race of a loaded machine's start-up) changes that run's trajectory:
        # such a pair proves nothing either way, and is run again (once).
        # not recorded: only the launcher's own topics go over DDS, the rest from node to
        # node in the container (bb_bringup.intra_process)
        procs = run(ros_domain, duration=duration, seed=7)
        composed = run(ros_domain, duration=duration, seed=7, composed=True,
                       log_dir=str(tmp_path / 'composed'))
        if not (procs.figures.get('bad_inputs_total') or
                composed.figures.get('bad_inputs_total')):
            break
    why = f'\nmulti-process:\n{procs.summary}\ncomposed:\n{composed.summary}'
    assert procs.ok and composed.ok, why
    ea = {t: v for t, v in procs.series.est_tilt if t <= duration + 1e-9}
    eb = {t: v for t, v in composed.series.est_tilt if t <= duration + 1e-9}
    common = sorted(set(ea) & set(eb))
    diff = [(t, ea[t], eb[t]) for t in common if ea[t] != eb[t]]
    # (a loaded machine: the launcher may not hear every best-effort sample of the faster
    # composed run; every sample both heard is compared)
    assert len(common) > 100 and not diff, (
        f'{len(ea)} and {len(eb)} estimates, {len(common)} at common stamps, {len(diff)} '
        f'differ; first: {diff[:3]}' + why)
    ta, tb = procs.series.tilt_values[:len(ea)], composed.series.tilt_values[:len(eb)]
    if len(ea) == len(eb) and len(procs.series.tilt_values) == len(procs.series.est_tilt) \
            and len(composed.series.tilt_values) == len(composed.series.est_tilt):
        assert ta == tb, 'the /tilt sequences differ' + why
    # ... and the container did hand the graph's own messages over without DDS
    logs = ''.join(open(p, encoding='utf-8').read() for p in glob.glob(
        str(tmp_path / 'composed' / '*.log')))
    handed = re.search(r'intra-process: (\d+) of (\d+) messages.*/imu/data_raw (\d+)/', logs)
    assert handed and int(handed.group(3)) > 100, logs[-3000:]


def test_a_node_that_raises_in_the_container_stops_the_graph_and_is_named(ros_domain,
                                                                          tmp_path):
    result = run(ros_domain, duration=6.0, composed=True, record=str(tmp_path / 'r.mcap'),
                 components={'balance_controller': FAILING})
    why = f'\n{result.summary}\n{result.failures}'
    assert result.exit_code == balance.EXIT_NODE_FAILED and result.ended_by == 'node_failed', why
    assert [f['node'] for f in result.failures] == ['balance_controller'], why
    assert 'injected fault' in result.failures[0]['reason'], why
    # the sim stopped with the container: nothing after the fault, and the last command zero
    assert result.series.true_tilt[-1][0] < 1.5, why
    data = recording.load(result.recording)
    last = data['/wheel_pwm'][-1].msg.data
    assert list(last) == [0.0, 0.0], f'last command {list(last)}' + why
    # Recordable like the separate processes: every topic of the contract in the bag.
    for topic in ('/clock', '/sim/imu', '/sim/joint_states', '/sim/tilt', '/imu/data_raw',
                  '/joint_states', '/tilt', '/imu/data', '/wheel_pwm'):
        assert data.get(topic), f'{topic} not recorded; topics {sorted(data)}' + why
