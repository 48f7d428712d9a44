"""The launcher's supervision over real DDS, with stand-in nodes (tests/launcher_fake_node.py):
a node that dies stops the graph with the motors at zero and is named; a node that cannot start
is reported; a scheduled stop (fault injection) is not a failure; switches reach the controller."""

import os
import sys

import psutil

HERE = os.path.dirname(os.path.abspath(__file__))

from bb_bringup.launcher import balance
from bb_bringup.launcher import recording

FAKE = [sys.executable, os.path.join(HERE, 'launcher_fake_node.py')]


def fake_commands(**override):
    cmds = {name: FAKE + [name] for name in balance.NODE_NAMES}
    cmds.update(override)
    return cmds


def _no_children_left():
    return [p for p in psutil.Process().children(recursive=True) if p.is_running()
            and p.status() != psutil.STATUS_ZOMBIE]


def test_a_dying_node_stops_the_graph_names_it_and_zeroes_the_motors(ros_domain, tmp_path):
    path = str(tmp_path / 'run.mcap')
    result = balance.run(
        commands=fake_commands(tilt_estimator=FAKE + ['tilt_estimator', '--die-at', '0.8']),
        duration=5.0, domain_id=ros_domain, record=path, quiet=True)
    assert result.exit_code == balance.EXIT_NODE_FAILED, result.summary
    assert result.ended_by == 'node_failed', result.summary
    assert [f['node'] for f in result.failures] == ['tilt_estimator'], result.failures
    assert result.failures[0]['exit_code'] == 7, result.failures
    assert 'dying on purpose' in result.failures[0]['log_tail'], result.failures
    assert 'NODE FAILED     tilt_estimator: exited with status 7' in result.summary, result.summary
    assert result.figures['sim_time'] < 5.0, result.figures['sim_time']
    pwm = recording.load(path, topics=['/wheel_pwm'])['/wheel_pwm']
    assert list(pwm[-1].msg.data) == [0.0, 0.0], f'last command {list(pwm[-1].msg.data)}'
    assert result.log_dir and os.path.isfile(os.path.join(result.log_dir, 'tilt_estimator.log'))
    assert not _no_children_left(), _no_children_left()


def test_a_node_that_cannot_start_is_reported(ros_domain):
    result = balance.run(commands=fake_commands(imu=['/nonexistent/imu_node']),
                         duration=1.0, domain_id=ros_domain, quiet=True)
    assert result.exit_code == balance.EXIT_NODE_FAILED, result.summary
    assert result.failures and result.failures[0]['node'] == 'imu', result.failures


def test_fault_injection_switch_and_a_clean_end(ros_domain, tmp_path):
    path = str(tmp_path / 'run.mcap')
    result = balance.run(commands=fake_commands(), duration=1.5, domain_id=ros_domain,
                         record=path, switches=['0.5:pid'], kills=['0.8:imu'], quiet=True)
    assert result.exit_code == balance.EXIT_OK, result.summary
    assert result.ended_by == 'duration' and result.figures['sim_time'] >= 1.5, result.summary
    assert [(s['mode'], s['ok']) for s in result.figures['switches']] == [('pid', True)], \
        result.figures['switches']
    data = recording.load(path)
    counts = {t: len(v) for t, v in data.items()}
    # Everything the monitor counted is in the file, and the stand-ins' topics are there.
    assert counts['/sim/tilt'] == result.figures['message_counts']['/sim/tilt'] > 100, counts
    assert counts['/tilt'] > 100 and counts['/wheel_pwm'] > 100, counts
    # log time = sim time at receipt: /clock records carry their own time.
    clock = data['/clock']
    assert all(abs(r.log_time - (r.msg.clock.sec + r.msg.clock.nanosec * 1e-9)) < 1e-6
               for r in clock[5:]), [(r.log_time, r.msg.clock.sec) for r in clock[:10]]
    assert not _no_children_left(), _no_children_left()
