"""Scenario suite: the real launcher, the real nodes, headless, in lockstep.

Each test runs ``scripts/balance.py`` (its ``run()`` in-process, or the script as a subprocess
where signals are the point), in its own ROS_DOMAIN_ID, and checks what a user cares about,
with the measured figures in every failure message. Durations are short (a few seconds of sim
time) so the whole suite fits a 2-core CI machine.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(os.path.dirname(HERE), 'scripts')

from bb_bringup.launcher import balance
from bb_bringup import graph_testing as bbt
from bb_bringup.launcher import recording

RELEASE = balance.RELEASE_TIME
DEG = math.radians(1.0)
INPUT_TIMEOUT = 0.05      # s, the controller's default (CONTRACT.md)
SAMPLE = 0.005            # s, the sim's default sensor period (200 Hz)

pytestmark = pytest.mark.timeout(240)


def run(ros_domain, **options):
    options.setdefault('lockstep', True)
    options.setdefault('quiet', True)
    return balance.run(domain_id=ros_domain, **options)


def describe(result) -> str:
    return f'\n{result.summary}\n'


def max_abs_after(series, t0: float) -> float:
    """max |theta| [rad] over samples with t >= t0 (inf if there are none)."""
    values = [abs(th) for t, th in series.true_tilt if t >= t0]
    return max(values) if values else math.inf


def children_of(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def alive(procs) -> list[str]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(f'{p.pid} {" ".join(p.cmdline()[:2])}')
        except psutil.NoSuchProcess:
            pass
    return out


# -- balancing -------------------------------------------------------------------------------
@pytest.mark.parametrize('controller,estimator,band_deg,after', [
    ('lqr', 'kalman', 2.0, 1.5),
    ('lqr', 'complementary', 2.0, 1.5),
    ('pid', 'kalman', 3.0, 3.0),
    ('pid', 'complementary', 3.0, 3.0),
    ('lqr', 'model', 2.0, 1.5),
    ('pid', 'model', 3.0, 3.0),
])
def test_balances_from_0_15_rad(ros_domain, controller, estimator, band_deg, after):
    duration = 5.0
    r = run(ros_domain, controller=controller, estimator=estimator, initial_tilt=0.15,
            duration=duration)
    f = r.figures
    assert r.exit_code == 0 and f['stayed_up'], describe(r)
    worst = max_abs_after(r.series, RELEASE + after)
    assert worst < math.radians(band_deg), (
        f'|theta| reached {math.degrees(worst):.2f} deg after {after} s from release '
        f'(allowed {band_deg} deg)' + describe(r))
    if controller == 'lqr':
        assert f['rms_tilt_tail_deg'] < 0.5, describe(r)
    # A sanity bound only (the estimators' own tests own their accuracy).
    assert f['rms_estimation_error_deg'] is not None and f['rms_estimation_error_deg'] < 5.0, \
        describe(r)


def test_model_estimator_balances_with_the_imu_0_15_m_above_the_axle(ros_domain, tmp_path):
    """Issue 14, 3b in the graph: with the IMU at 0.15 m (beyond the centre of mass, where the
    report's filter falls within a second, docs/imu_placement.md) the LQR on the model filter stays
    up and the estimate follows the truth. Batch path, seed 0, 20 s: steady RMS tilt 0.25 deg
    (docs/estimation.md)."""
    high = tmp_path / 'imu_0_15.yaml'
    high.write_text('/**:\n  ros__parameters:\n    robot:\n      imu_height: 0.15\n')
    r = run(ros_domain, controller='lqr', estimator='model', initial_tilt=0.15, duration=5.0,
            params_files=[str(high)])
    f = r.figures
    assert r.exit_code == 0 and f['stayed_up'], describe(r)
    worst = max_abs_after(r.series, RELEASE + 1.5)
    assert worst < math.radians(2.0), \
        f'|theta| reached {math.degrees(worst):.2f} deg 1.5 s after the release' + describe(r)
    assert f['rms_tilt_tail_deg'] < 0.5, describe(r)
    assert f['rms_estimation_error_deg'] is not None and f['rms_estimation_error_deg'] < 1.0, \
        describe(r)


def test_recording_is_complete_and_readable_by_rosbags(ros_domain, tmp_path):
    """Every contract topic in the bag folder (--record run.mcap writes run/), as many messages
    as the launcher heard, real values."""
    from rosbags.highlevel import AnyReader
    r = run(ros_domain, duration=2.0, record=str(tmp_path / 'run.mcap'),
            plot=str(tmp_path / 'run.png'))
    assert r.exit_code == 0, describe(r)
    path = tmp_path / 'run'    # the bag folder: metadata.yaml and run.mcap
    assert sorted(os.listdir(path)) == ['metadata.yaml', 'run.mcap']
    counts, sim_tilt, raw_imu, pwm = {}, [], [], []
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, log_ns, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic in ('/sim/tilt', '/imu/data_raw', '/wheel_pwm'):
                msg = reader.deserialize(raw, conn.msgtype)
                {'/sim/tilt': sim_tilt, '/imu/data_raw': raw_imu, '/wheel_pwm': pwm}[
                    conn.topic].append((log_ns, msg))
    for topic, type_name in (('/clock', 'rosgraph_msgs/msg/Clock'),
                             ('/sim/imu', 'sensor_msgs/msg/Imu'),
                             ('/sim/joint_states', 'sensor_msgs/msg/JointState'),
                             ('/sim/tilt', 'std_msgs/msg/Float64'),
                             ('/imu/data_raw', 'sensor_msgs/msg/Imu'),
                             ('/joint_states', 'sensor_msgs/msg/JointState'),
                             ('/tilt', 'std_msgs/msg/Float64'),
                             ('/imu/data', 'sensor_msgs/msg/Imu'),
                             ('/wheel_pwm', 'std_msgs/msg/Float64MultiArray')):
        assert types.get(topic) == type_name, (topic, types)
        assert counts.get(topic, 0) == r.figures['message_counts'][topic] > 0, \
            (topic, counts, r.figures['message_counts'])
    # 2 s at 200 Hz: about 400 samples of the truth (the launcher ends at t >= 2 s).
    assert 380 <= counts['/sim/tilt'] <= 420, counts
    assert abs(sim_tilt[0][1].data - 0.15) < 1e-3, sim_tilt[0][1].data  # held at 0.15 rad
    assert all(m.header.frame_id == 'imu_link' and m.orientation_covariance[0] == -1.0
               for _, m in raw_imu), raw_imu[0]
    assert all(len(m.data) == 2 and max(abs(v) for v in m.data) <= 1.0 for _, m in pwm)
    assert os.path.getsize(tmp_path / 'run.png') > 10_000


# -- disturbances and switches ----------------------------------------------------------------
def test_recovers_from_a_push(ros_domain):
    r = run(ros_domain, duration=5.0, pushes=['2.0:0.1'])
    f = r.figures
    peak_after_push = max_abs_after(r.series, 2.0)
    assert r.exit_code == 0 and f['stayed_up'], describe(r)
    assert peak_after_push > math.radians(1.0), (
        f'the push did not move the robot: peak {math.degrees(peak_after_push):.2f} deg '
        f'after it' + describe(r))
    worst_end = max_abs_after(r.series, 4.0)
    assert worst_end < math.radians(2.0), (
        f'not back within 2 deg 2 s after the push: {math.degrees(worst_end):.2f} deg'
        + describe(r))


def test_switch_lqr_pid_lqr_is_bumpless(ros_domain, tmp_path):
    path = str(tmp_path / 'run.mcap')
    switches = [(2.0, 'pid'), (4.0, 'lqr')]
    r = run(ros_domain, duration=6.0, switches=switches, record=path)
    f = r.figures
    assert r.exit_code == 0 and f['stayed_up'], describe(r)
    assert [(s['mode'], s['ok']) for s in f['switches']] == [('pid', True), ('lqr', True)], \
        describe(r)
    pwm = recording.load(path, topics=['/wheel_pwm'])['/wheel_pwm']
    duty = [(rec.log_time, rec.msg.data[0]) for rec in pwm if len(rec.msg.data) == 2]
    jumps = []
    for s in f['switches']:
        window = [d for t, d in duty if s['time'] - 0.02 <= t <= s['time'] + 0.3]
        jumps.append(max((abs(b - a) for a, b in zip(window, window[1:])), default=0.0))
    steady = [d for t, d in duty if 1.0 <= t <= 1.9]
    base = max((abs(b - a) for a, b in zip(steady, steady[1:])), default=0.0)
    assert max(jumps) <= 0.05, (
        f'duty jumped by {jumps} at the switches (steady-state jitter {base:.4f})' + describe(r))


def test_dead_zone_and_backlash_as_in_the_seed(ros_domain):
    """The report's robot: worn gears (backlash) and a motor dead zone; its PID oscillated by
    about +-4 deg damped by the USB cable and fell without it. The report gives no numbers for
    either defect: 0.1 duty and 0.05 rad here.

    Measured (2026-12-12, nodes at 2b3a5a0..b42ed9e, seed 0, 6 s): the PID falls at 2.22 s;
    the LQR stays up, RMS 2.76 deg over the last half. Since the controller's observer tests
    from the measured rate whether a command acted (``command_gate``; a command in the dead
    zone or across the play does not), measured 2026-12-15 at 2f47d80: the PID stays up with
    2.52 deg RMS over the last half (peak 8.6 deg), the LQR with 0.54 deg. Asserted: with the
    former observer (``command_gate: 0``) the PID falls as the report's did; with the default
    both stay up and the LQR's residual oscillation is below 1.5 deg RMS."""
    results = {}
    for name, controller, gate in (('pid former', 'pid', 0.0), ('pid', 'pid', None),
                                   ('lqr', 'lqr', None)):
        params = {} if gate is None else {'balance_controller': {'command_gate': gate}}
        results[name] = run(ros_domain, controller=controller, duration=6.0,
                            dead_zone=DEAD_ZONE, backlash=BACKLASH, params=params)
    text = ''.join(describe(r) for r in results.values())
    former, pid, lqr = (results[k].figures for k in ('pid former', 'pid', 'lqr'))
    assert former['fell_at'] is not None, 'PID on the former observer stayed up' + text
    assert pid['stayed_up'], 'PID fell with dead zone and backlash' + text
    assert lqr['stayed_up'], 'LQR fell with dead zone and backlash' + text
    assert lqr['rms_tilt_tail_deg'] < 1.5, (
        f"LQR RMS over the last half {lqr['rms_tilt_tail_deg']:.2f} deg, expected < 1.5 deg"
        + text)
    worst = max_abs_after(results['lqr'].series, 3.0)
    assert worst < math.radians(15.0), f'LQR: {math.degrees(worst):.1f} deg after 3 s' + text


DEAD_ZONE = 0.1     # duty
BACKLASH = 0.05     # rad at the wheel


# -- failures ----------------------------------------------------------------------------------
def test_imu_silent_cuts_the_motors_within_the_input_timeout(ros_domain, tmp_path):
    path = str(tmp_path / 'run.mcap')
    r = run(ros_domain, duration=3.0, kills=['2.0:imu'], record=path)
    assert not r.failures, describe(r)          # a scheduled stop is not a node failure
    data = recording.load(path, topics=['/imu/data_raw', '/wheel_pwm'])
    last_raw = max(recording.stamp(rec.msg) for rec in data['/imu/data_raw'])
    # stopped at 2.0 s (the launcher's SIGINT goes out when it hears that sim time; the node
    # publishes until its shutdown, which takes longer on a loaded machine)
    assert 1.9 <= last_raw <= 2.8, f'last IMU sample at {last_raw:.3f} s' + describe(r)
    # Meaningful only if the robot was balancing, motors on, when the IMU went silent.
    recent = [abs(th) for t, th in r.series.true_tilt if last_raw - 0.5 <= t <= last_raw]
    assert recent and max(recent) < math.radians(5.0), (
        f'not balancing when the IMU stopped: |theta| up to '
        f'{math.degrees(max(recent, default=math.nan)):.1f} deg in the 0.5 s before' + describe(r))
    before = [rec for rec in data['/wheel_pwm'] if last_raw - 0.5 <= rec.log_time <= last_raw]
    assert any(abs(v) > 0.0 for rec in before for v in rec.msg.data), \
        'motors already at zero before the IMU stopped' + describe(r)
    # Allow the sample on which the estimate becomes stale plus one sample of ordering slack.
    limit = last_raw + INPUT_TIMEOUT + 2 * SAMPLE
    late = [(rec.log_time, list(rec.msg.data)) for rec in data['/wheel_pwm']
            if rec.log_time > limit]
    assert late, f'no command after {limit:.3f} s: the graph stopped stepping' + describe(r)
    nonzero = [(t, d) for t, d in late if any(abs(v) > 0.0 for v in d)]
    assert not nonzero, (f'motors not at zero {INPUT_TIMEOUT} s after the last IMU sample '
                         f'({last_raw:.3f} s): {nonzero[:5]}' + describe(r))


def _launcher_cmd(domain, *args):
    return [sys.executable, os.path.join(SCRIPTS, 'balance.py'), '--lockstep',
            '--domain-id', str(domain), '--no-stop-on-fall', *args]


def _wait_for_child(proc, needle: str, timeout: float) -> psutil.Process:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for child in children_of(proc.pid):
            try:
                if any(needle in part for part in child.cmdline()):
                    return child
            except psutil.NoSuchProcess:
                continue
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    out = proc.stdout.read() if proc.poll() is not None else ''
    raise AssertionError(f'no child process {needle} within {timeout} s; launcher: {out}')


def test_killed_estimator_stops_the_graph_and_is_reported(ros_domain, ros_env, test_node):
    proc = subprocess.Popen(_launcher_cmd(ros_domain, '--duration', '30'),
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        sim = _wait_for_child(proc, 'sim_node', 60)
        children = children_of(proc.pid)
        _wait_for_sim_time(test_node, 2.0, 60.0)   # let it balance a while
        estimator = _wait_for_child(proc, 'kalman_node', 5)
        estimator.kill()
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == balance.EXIT_NODE_FAILED, out
    assert 'NODE FAILED     tilt_estimator: killed by signal 9' in out, out
    assert not alive(children + [sim]), alive(children)


def _wait_for_sim_time(test_node, t: float, timeout: float) -> None:
    """Wait (wall ``timeout``) until /clock reaches ``t`` s, listening with the test's node."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    node, executor = test_node
    now = [0.0]
    sub = node.create_subscription(
        Clock, '/clock', lambda m: now.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        bbt.wait_for(lambda: now[0] >= t, timeout, executor,
                     describe=lambda: f'sim time {now[0]:.2f} s')
    finally:
        node.destroy_subscription(sub)


def test_ctrl_c_leaves_no_process_and_a_readable_recording(ros_domain, ros_env, test_node,
                                                           tmp_path):
    path = str(tmp_path / 'run.mcap')
    proc = subprocess.Popen(_launcher_cmd(ros_domain, '--duration', '60', '--record', path),
                            env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        _wait_for_child(proc, 'sim_node', 60)
        children = children_of(proc.pid)
        _wait_for_sim_time(test_node, 3.0, 60.0)   # some seconds of running graph
        os.kill(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == balance.EXIT_SIGINT, out
    assert 'ended by interrupted' in out, out
    assert not alive(children), alive(children)
    data = recording.load(path)   # finished MCAP: summary and index present, decodable
    counts = {t: len(v) for t, v in data.items()}
    assert counts.get('/wheel_pwm', 0) > 20 and counts.get('/tilt', 0) > 0, (counts, out)
    last = data['/wheel_pwm'][-1].msg.data
    assert list(last) == [0.0, 0.0], f'last command {list(last)}, expected the launcher\'s zero'


# -- determinism -------------------------------------------------------------------------------
def test_lockstep_runs_with_the_same_seed_are_identical(ros_domain):
    """Same seed, lockstep: the same estimate for every sample (compared stamp by stamp, so a
    sample the launcher itself missed cannot hide or fake a difference)."""
    duration = 3.0
    a = run(ros_domain, duration=duration, seed=7)
    b = run(ros_domain, duration=duration, seed=7)
    # Samples up to the end of the run (the teardown's zero command may still be applied).
    ea = {t: v for t, v in a.series.est_tilt if t <= duration + 1e-9}
    eb = {t: v for t, v in b.series.est_tilt if t <= duration + 1e-9}
    common = sorted(set(ea) & set(eb))
    diff = [(t, ea[t], eb[t]) for t in common if ea[t] != eb[t]]
    assert len(common) > 400 and not diff, (
        f'{len(ea)} and {len(eb)} estimates, {len(common)} at common stamps, '
        f'{len(diff)} differ; first: {diff[:3]}' + describe(a) + describe(b))
    # And the raw /tilt sequences (in order) agree where both runs heard the same samples.
    ta, tb = a.series.tilt_values[:len(ea)], b.series.tilt_values[:len(eb)]
    if len(a.series.tilt_values) == len(a.series.est_tilt) and \
            len(b.series.tilt_values) == len(b.series.est_tilt) and len(ea) == len(eb):
        assert ta == tb, 'the /tilt sequences differ' + describe(a) + describe(b)
