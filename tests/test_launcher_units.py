"""Unit tests of the launcher's helpers (no ROS graph): message definitions, the MCAP recorder
read back by independent readers, option parsing, the run parameter file and the figures."""

import math
import os
import sys

import pytest


from bb_bringup.launcher import balance
from bb_bringup.launcher import summary
from bb_ros2cli import msgdefs
from bb_bringup.launcher.monitor import Series, stamp_reader
from bb_bringup.launcher.recorder import McapRecorder


def _imu(t_ns, ax):
    from sensor_msgs.msg import Imu
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.header.frame_id = 'imu_link'
    m.linear_acceleration.x = ax
    m.linear_acceleration.z = 9.81
    m.orientation_covariance[0] = -1.0
    return m


def test_full_definition_lists_each_dependency_once_in_rosbag2_format():
    text = msgdefs.full_definition('sensor_msgs/msg/Imu')
    sections = text.split('\n' + '=' * 80 + '\n')
    names = [s.splitlines()[0] for s in sections[1:]]
    assert names == ['MSG: std_msgs/Header', 'MSG: geometry_msgs/Quaternion',
                     'MSG: geometry_msgs/Vector3', 'MSG: builtin_interfaces/Time'], names
    assert sections[0].rstrip().endswith(
        'float64[9] linear_acceleration_covariance # Row major x, y z')


def test_full_definition_of_a_type_without_dependencies_is_its_file():
    assert msgdefs.full_definition('std_msgs/msg/Float64') == \
        msgdefs.msg_file_text('std_msgs', 'Float64')


def test_recording_is_decoded_by_independent_readers(tmp_path):
    """Written from rclpy's CDR bytes, read back by mcap-ros2-support and by rosbags."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, Float64MultiArray
    path = str(tmp_path / 'r.mcap')
    with McapRecorder(path) as rec:
        rec.add_topic('/imu/data_raw', 'sensor_msgs/msg/Imu')
        rec.add_topic('/wheel_pwm', 'std_msgs/msg/Float64MultiArray')
        rec.add_topic('/tilt', 'std_msgs/msg/Float64')
        for k in range(5):
            t_ns = 300_000_000 + k * 5_000_000
            raw = serialize_message(_imu(t_ns, -0.1 * k))
            rec.write('/imu/data_raw', raw, t_ns, stamp_reader(type(_imu(0, 0)))(raw))
            rec.write('/wheel_pwm', serialize_message(Float64MultiArray(data=[0.1 * k, -0.1 * k])),
                      t_ns, t_ns)
            rec.write('/tilt', serialize_message(Float64(data=0.01 * k)), t_ns, t_ns)

    from mcap_ros2.reader import read_ros2_messages
    got = {}
    for m in read_ros2_messages(path):
        got.setdefault(m.channel.topic, []).append(m)
    assert {t: len(v) for t, v in got.items()} == {'/imu/data_raw': 5, '/wheel_pwm': 5, '/tilt': 5}
    imu = got['/imu/data_raw'][3]
    assert imu.publish_time_ns == 315_000_000 and imu.ros_msg.header.stamp.nanosec == 315_000_000
    assert imu.ros_msg.linear_acceleration.x == pytest.approx(-0.3)
    assert imu.ros_msg.header.frame_id == 'imu_link'
    assert list(got['/wheel_pwm'][2].ros_msg.data) == pytest.approx([0.2, -0.2])

    from rosbags.highlevel import AnyReader
    from pathlib import Path
    with AnyReader([Path(path)]) as reader:
        values = [reader.deserialize(raw, conn.msgtype).data
                  for conn, _, raw in reader.messages()
                  if conn.topic == '/tilt']
    assert values == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])


def test_option_parsing_and_refusals():
    assert balance.parse_push('2.5:0.3') == (2.5, 0.3, balance.PUSH_HEIGHT)
    assert balance.parse_push('2.5:0.3:0.2') == (2.5, 0.3, 0.2)
    assert balance.parse_switch('3:pid') == (3.0, 'pid')
    assert balance.parse_kill('4:imu') == (4.0, 'imu')
    for bad in ('2.5', 'a:b', '1:2:3:4'):
        with pytest.raises(balance.UsageError):
            balance.parse_push(bad)
    with pytest.raises(balance.UsageError, match='MODE'):
        balance.parse_switch('3:mpc')
    with pytest.raises(balance.UsageError):
        balance.Options(duration=-1).validate()
    with pytest.raises(balance.UsageError):
        balance.Options(initial_tilt=float('nan')).validate()
    with pytest.raises(balance.UsageError):
        balance.Options(controller='mpc').validate()
    with pytest.raises(balance.UsageError, match='arm_time'):
        balance.Options(arm_time=-0.1).validate()
    opts = balance.Options(switches=['5:lqr', '2:pid'], pushes=['1:0.2']).validate()
    assert opts.switches == [(2.0, 'pid'), (5.0, 'lqr')]


def test_param_and_params_file_options(tmp_path):
    assert balance.parse_param('imu:gyro_bias_random_walk:=0.01') == \
        ('imu', 'gyro_bias_random_walk', 0.01)
    assert balance.parse_param('balance_controller:lqr.q_diag:=[1.0, 2.0, 1.0, 1.0]') == \
        ('balance_controller', 'lqr.q_diag', [1.0, 2.0, 1.0, 1.0])
    assert balance.parse_param('balance_controller:mode:=pid') == \
        ('balance_controller', 'mode', 'pid')
    assert balance.parse_param('sim:robot.imu_height:=1') == ('sim', 'robot.imu_height', 1)
    for bad, match in [('imu:seed=3', 'NODE:NAME:=VALUE'), ('imu:=3', 'NODE:NAME:=VALUE'),
                       ('camera:x:=1.0', 'NODE must be one of'),
                       ('imu:x:={a: 1}', 'VALUE must be')]:
        with pytest.raises(balance.UsageError, match=match):
            balance.parse_param(bad)
    with pytest.raises(balance.UsageError, match='use --initial-tilt'):
        balance.Options(param_overrides=['sim:initial_tilt:=0.1']).validate()
    opts = balance.Options(param_overrides=['imu:gyro_bias_random_walk:=0.01'],
                           params={'imu': {'accel_noise_density': 1e-3}}).validate()
    run = balance.run_parameters(opts)
    assert run['imu'] == {'seed': 0, 'accel_noise_density': 1e-3, 'gyro_bias_random_walk': 0.01}
    # lockstep: the controller waits for the joint state of a stamp (it always comes)
    assert 'pending_timeout' not in run['balance_controller']
    locked = balance.run_parameters(balance.Options(lockstep=True).validate())
    assert (locked['balance_controller']['pending_timeout'] == balance.LOCKSTEP_PENDING_TIMEOUT
            < balance.LOCKSTEP_TIMEOUT)

    good = tmp_path / 'mine.yaml'
    good.write_text('/**:\n  ros__parameters:\n    robot:\n      imu_height: 0.15\n')
    opts = balance.Options(params_files=[str(good)]).validate()
    specs = balance.node_specs(opts, str(tmp_path / 'run_params.yaml'))
    assert len(specs) == 5
    for spec in specs:
        given = [spec.cmd[i + 1] for i, a in enumerate(spec.cmd) if a == '--params-file']
        assert given[1:] == [str(tmp_path / 'run_params.yaml'), str(good)], spec.cmd
    owned = tmp_path / 'owned.yaml'
    owned.write_text('sim:\n  ros__parameters:\n    lockstep: true\n')
    with pytest.raises(balance.UsageError, match='use --lockstep'):
        balance.Options(params_files=[str(owned)]).validate()
    everyone = tmp_path / 'seed.yaml'
    everyone.write_text('/**:\n  ros__parameters:\n    seed: 4\n')
    with pytest.raises(balance.UsageError, match='use --seed'):
        balance.Options(params_files=[str(everyone)]).validate()
    for text in ('just text', 'sim: 3'):
        bad = tmp_path / 'bad.yaml'
        bad.write_text(text)
        with pytest.raises(balance.UsageError, match='sections'):
            balance.Options(params_files=[str(bad)]).validate()
    with pytest.raises(balance.UsageError, match='no-such'):
        balance.Options(params_files=[str(tmp_path / 'no-such.yaml')]).validate()


def test_main_refuses_bad_options_with_status_2(capsys):
    assert balance.main(['--push', 'nonsense', '--duration', '1']) == balance.EXIT_USAGE
    assert 'TIME:IMPULSE' in capsys.readouterr().err


def test_parameter_file_has_one_section_per_node_with_typed_values(tmp_path):
    import yaml
    opts = balance.Options(initial_tilt=0.1, lockstep=True, seed=3, dead_zone=0.05,
                           backlash=0.02, pushes=['2:0.25:0.15'], arm_time=0.3).validate()
    path = balance.write_params_file(balance.run_parameters(opts), str(tmp_path))
    with open(path) as f:
        doc = yaml.safe_load(f)
    sim = doc['sim']['ros__parameters']
    assert sim['initial_tilt'] == 0.1 and sim['lockstep'] is True and sim['seed'] == 3
    assert sim['motor_dead_zone'] == 0.05 and sim['gear_backlash'] == 0.02
    assert (sim['push_time'], sim['push_impulse'], sim['push_height']) == (2.0, 0.25, 0.15)
    assert isinstance(sim['rate_factor'], float)   # a double parameter must not be an int
    assert doc['imu']['ros__parameters']['seed'] == 3
    assert doc['balance_controller']['ros__parameters']['arm_time'] == 0.3
    assert 'tilt_estimator' not in doc            # the report's filter has no drive train
    # the model filter is told the sim's drive train
    opts = balance.Options(estimator='model', dead_zone=0.05, backlash=0.02).validate()
    est = balance.run_parameters(opts)['tilt_estimator']
    assert (est['motor_dead_zone'], est['gear_backlash']) == (0.05, 0.02)
    assert 'joint_state_wait' not in est          # live: a sample never waits for its encoders
    opts = balance.Options(estimator='model', lockstep=True).validate()
    est = balance.run_parameters(opts)['tilt_estimator']
    assert est['joint_state_wait'] == balance.LOCKSTEP_PENDING_TIMEOUT   # lockstep: each its own
    assert est['command_delay'] == 0.0             # ... and each command acts from its sample


def _series(fn, t_end=5.0, dt=0.005):
    s = Series()
    n = int(round(t_end / dt))
    s.true_tilt = [(k * dt, fn(k * dt)) for k in range(n + 1)]
    return s


def test_figures_of_a_decaying_tilt():
    # theta = 0.15 exp(-(t - 0.3)/0.5) after release: |theta| < 2 deg once
    # t - 0.3 > 0.5 ln(0.15 / rad(2 deg)) = 0.5 ln(4.297) = 0.7290 s
    s = _series(lambda t: 0.15 if t < 0.3 else 0.15 * math.exp(-(t - 0.3) / 0.5))
    s.est_tilt = [(t, th + 0.001) for t, th in s.true_tilt]
    s.pwm = [(0.4, 0.2, 0.25), (0.5, -0.6, -0.5)]
    f = summary.compute(s, duration=5.0, release_time=0.3, fall_angle=0.785, sim_time=5.0)
    assert f['stayed_up'] and f['fell_at'] is None
    assert f['settle_time'] == pytest.approx(0.729, abs=0.006)
    assert f['peak_tilt_deg'] == pytest.approx(math.degrees(0.15))
    assert f['rms_estimation_error_deg'] == pytest.approx(math.degrees(0.001))
    assert f['peak_duty'] == pytest.approx(0.6)
    # RMS over [2.65, 5] s: sqrt(0.15^2/4 (e^-9.4 - e^-18.8) / 2.35) = 4.45e-4 rad = 0.0255 deg
    assert f['rms_tilt_tail_deg'] == pytest.approx(0.0255, rel=0.03)


def test_figures_of_a_fall():
    s = _series(lambda t: 0.15 if t < 0.3 else min(1.6, 0.15 * math.exp(3.0 * (t - 0.3))))
    f = summary.compute(s, duration=5.0, release_time=0.3, fall_angle=0.785, sim_time=2.0)
    # 0.15 exp(3 (t - 0.3)) = 0.785 at t = 0.3 + ln(5.233)/3 = 0.8517 s
    assert f['fell_at'] == pytest.approx(0.8517, abs=0.006)
    assert not f['stayed_up'] and f['settle_time'] is None
    text = summary.format_summary({**f, 'ended_by': 'fell'})
    assert 'FELL at t = 0.85 s' in text


def test_the_loop_line_says_how_late_the_graph_answered_live():
    status = {'/sim/status': {'data.loop.total.samples': 2000, 'data.loop.total.missed': 431,
                              'data.pace_slips': 2},
              '/balance_controller/status': {'data.counters.predicted': 404,
                                             'data.latency_periods_max': 3,
                                             'data.counters.zero_stale_estimate': 2,
                                             'data.counters.watchdog_cuts': 1}}
    f = balance._loop_figures(status)
    assert f == {'samples': 2000, 'late_answers': 431, 'pace_slips': 2, 'carried_forward': 404,
                 'latency_periods_max': 3, 'stale_cuts': 3}
    live = summary.loop_text({**f, 'lockstep': False, 'messages_dropped': 0})
    assert ("431 of 2000 samples answered after the next one; the sim's clock slipped 2 times; "
            '404 estimates carried forward for their age (at most 3 periods); '
            '3 stale-estimate cuts') in live, live
    assert 'slipped' not in summary.loop_text({**f, 'pace_slips': 0, 'lockstep': False})
    assert 'timeouts' in summary.loop_text({**f, 'lockstep': True, 'lockstep_timeouts': 0})
    robot = balance._loop_figures({'/balance_controller/status': {'data.mode': 'lqr'}})  # no sim
    assert robot['samples'] is None and robot['stale_cuts'] == 0
    assert 'samples answered' not in summary.loop_text({**robot, 'lockstep': False})


def test_samples_read_like_a_list_of_tuples():
    from bb_bringup.launcher.monitor import Samples
    s = Samples(2)
    assert len(s) == 0 and list(s) == []
    for i in range(5):
        s.append((i * 0.005, -0.1 * i))
    assert len(s) == 5 and s[0] == (0.0, 0.0) and s[-1] == (0.02, -0.4)
    assert s[1:3] == [(0.005, -0.1), (0.01, -0.2)]
    assert [t for t, _ in s] == [0.0, 0.005, 0.01, 0.015, 0.02]
    series = Series()
    series.true_tilt.append((0.3, 0.01))
    series.pwm.append((0.3, 0.5, -0.5))
    assert list(series.pwm) == [(0.3, 0.5, -0.5)] and series.true_tilt[-1][1] == 0.01


def test_bad_input_counters_are_picked_by_name_per_source():
    status = {
        '/sim/status': {'data.refused_commands': 3, 'data.commands': 600, 'data.held': False,
                        'data.clipped_commands': 0, 'data.loop.missed': 4},
        '/balance_controller/status': {'data.counters.saturated': 13, 'data.mode': 'lqr',
                                       'data.counters.zero_stale_estimate': 10},
        '/diagnostics': {'dropped_nonfinite': 9},   # merged view: replaced by the per-name one
    }
    diagnostics = {'/tilt_estimator': {'dropped_nonfinite': 1, 'dropped_stale_stamp': 2,
                                       'received': 500, 'initialised': 'true'},
                   '/encoders': {'malformed_joint_states': 4, 'level': 0}}
    bad = balance.bad_input_counters(status, diagnostics)
    assert bad == {'/sim/status': {'refused_commands': 3, 'clipped_commands': 0},
                   '/diagnostics /tilt_estimator': {'dropped_nonfinite': 1,
                                                    'dropped_stale_stamp': 2},
                   '/diagnostics /encoders': {'malformed_joint_states': 4}}, bad
    figures = {'bad_inputs': bad, 'bad_inputs_total': 10,
               'strange_stamps': {'/imu/data_raw': 2}, 'strange_stamps_total': 2}
    text = summary.bad_input_text(figures)
    assert text.startswith('10 counted by the nodes (') and 'clipped' not in text, text
    assert '/sim/status refused_commands 3' in text and '(/imu/data_raw 2)' in text, text


def test_an_unfinished_recording_is_read_up_to_its_last_flushed_chunk(tmp_path):
    import shutil
    from std_msgs.msg import Float64
    from rclpy.serialization import serialize_message
    from bb_bringup.launcher import recording
    path, copy = str(tmp_path / 'a.mcap'), str(tmp_path / 'killed.mcap')
    with McapRecorder(path, flush_period=1e9) as rec:
        rec.add_topic('/tilt', 'std_msgs/msg/Float64')
        for i in range(100):
            rec.write('/tilt', serialize_message(Float64(data=float(i))), i * 1000, i * 1000)
        rec.flush()
        for i in range(100, 150):   # in the chunk in progress: lost with the writer
            rec.write('/tilt', serialize_message(Float64(data=float(i))), i * 1000, i * 1000)
        shutil.copy(path, copy)     # what a SIGKILL now would leave
    assert recording.is_finished(path) and not recording.is_finished(copy)
    assert [r.msg.data for r in recording.load(copy)['/tilt']] == [float(i) for i in range(100)]
    assert len(recording.load(path)['/tilt']) == 150


def test_shm_clean_removes_only_file_sets_nobody_holds(tmp_path):
    import fcntl
    from bb_bringup.launcher import shm
    d = str(tmp_path)
    for base in ('fastrtps_0123456789abcdef', 'fastrtps_fedcba9876543210', 'fastrtps_port7411'):
        for suffix in ('', '_el'):
            open(os.path.join(d, base + suffix), 'w').close()
    open(os.path.join(d, 'sem.fastrtps_port7411_mutex'), 'w').close()
    open(os.path.join(d, 'fastrtps_port7413'), 'w').close()        # no lock file left: stale
    open(os.path.join(d, 'other_file'), 'w').close()
    held = open(os.path.join(d, 'fastrtps_fedcba9876543210_el'))
    fcntl.flock(held, fcntl.LOCK_EX)     # a live owner
    try:
        removed = shm.clean(['fastrtps_0123456789abcdef', 'fastrtps_fedcba9876543210',
                             'fastrtps_port7411', 'fastrtps_port7413'], directory=d)
    finally:
        held.close()
    assert sorted(os.path.basename(p) for p in removed) == [
        'fastrtps_0123456789abcdef', 'fastrtps_0123456789abcdef_el', 'fastrtps_port7411',
        'fastrtps_port7411_el', 'fastrtps_port7413', 'sem.fastrtps_port7411_mutex']
    assert sorted(os.listdir(d)) == ['fastrtps_fedcba9876543210',
                                     'fastrtps_fedcba9876543210_el', 'other_file']
    assert shm.base_name('/dev/shm/fastrtps_port7411_el') == 'fastrtps_port7411'
    assert shm.base_name('sem.fastrtps_port7411_mutex') is None


def test_record_path_rule_and_what_is_never_overwritten(tmp_path):
    from bb_bringup.launcher import recorder
    assert recorder.bag_location('out/run.mcap') == ('out/run', 'run.mcap')
    assert recorder.bag_location('out/run') == ('out/run', None)
    assert recorder.mcap_path('out/run') == os.path.join('out/run', 'run_0.mcap')
    with recorder.open_bag(str(tmp_path / 'run.mcap')) as bag:
        bag.add_topic('/tilt', 'std_msgs/msg/Float64')
    assert sorted(os.listdir(tmp_path / 'run')) == ['metadata.yaml', 'run.mcap']
    assert recorder.refusal(str(tmp_path / 'run.mcap')) is None      # a bag: replaced
    recorder.open_bag(str(tmp_path / 'run.mcap')).close()
    (tmp_path / 'mine').mkdir()
    (tmp_path / 'mine' / 'notes.txt').write_text('keep')
    assert 'not a bag' in recorder.refusal(str(tmp_path / 'mine'))
    with pytest.raises(balance.UsageError, match='not a bag'):
        balance.Options(record=str(tmp_path / 'mine')).validate()
    assert (tmp_path / 'mine' / 'notes.txt').read_text() == 'keep'
    from bb_bringup.launcher import robot   # the real robot's launcher: the same rule
    with pytest.raises(robot.UsageError, match='not a bag'):
        robot.Options(record=str(tmp_path / 'mine')).validate()
    assert robot.Options(record=str(tmp_path / 'run.mcap')).validate().record


def test_both_launchers_share_the_terminal_pieces():
    """balance.py and robot.py stop on the same flag and show the same progress line."""
    import signal

    from bb_bringup.launcher import robot, terminal
    assert balance.StopFlag is terminal.StopFlag and balance.Progress is terminal.Progress
    assert robot.StopFlag is terminal.StopFlag and robot.catch_signals is terminal.catch_signals
    flag = terminal.StopFlag()
    with terminal.catch_signals(flag):
        assert signal.getsignal(signal.SIGTERM) is flag
        flag(signal.SIGTERM, None)
        assert flag.signum == signal.SIGTERM
        with pytest.raises(KeyboardInterrupt):   # Ctrl-C after a stop request
            flag(signal.SIGINT, None)
    assert signal.getsignal(signal.SIGTERM) is not flag
    line = terminal.Progress(False, 10.0).line(2.5, math.radians(1.5), 'lqr')
    assert line == '  t =   2.50 / 10.00 s   tilt  +1.50 deg   mode lqr '
    open_ended = terminal.Progress(False, math.inf).line(2.5, None, 'pid', held='ARMED: let go')
    assert open_ended == '  t =   2.50 s   tilt n/a   mode pid    ARMED: let go'


def _reference_figures(true_tilt, est_tilt, release, fall_angle, sim_time, duration):
    """The figures as the launcher computed them from whole lists before issue 13 (a second,
    independent formulation of summary.TiltFigures)."""
    end = duration + 1e-9
    true_tilt = [s for s in true_tilt if s[0] <= end]
    after = [(t, th) for t, th in true_tilt if t >= release]
    fell = next((t for t, th in after if abs(th) >= fall_angle), None)
    until = [(t, th) for t, th in after if fell is None or t < fell]
    tail_start = release + 0.5 * max(0.0, min(sim_time, duration) - release)
    tail = [th for t, th in until if t >= tail_start]
    band = math.radians(summary.SETTLE_BAND_DEG)
    outs = [t for t, th in until if abs(th) > band]
    later = [t for t, _ in until if outs and t > outs[-1]]
    settle = None if fell is not None or not until else (
        0.0 if not outs else (later[0] - release if later else None))
    truth = {round(t, 6): th for t, th in true_tilt}
    errors = [e - truth[round(t, 6)] for t, e in est_tilt if t <= end and round(t, 6) in truth]

    def rms(v):
        return math.degrees(math.sqrt(sum(x * x for x in v) / len(v))) if v else None
    return {'fell_at': fell, 'settle_time': settle, 'rms_tilt_deg': rms([th for _, th in until]),
            'rms_tilt_tail_deg': rms(tail), 'rms_estimation_error_deg': rms(errors),
            'peak_tilt_deg': math.degrees(max(abs(th) for _, th in until)) if until else None}


@pytest.mark.parametrize('falls', [False, True])
def test_streaming_figures_equal_the_whole_list_ones_and_stay_bounded(falls):
    import random
    rng = random.Random(13)
    dt, n = 0.005, 8000 if not falls else 3000            # 40 s (or 15 s) at 200 Hz
    truth = []
    for k in range(n):
        t = round(k * dt, 6)
        th = 0.15 if t < 0.55 else 0.15 * math.exp(-(t - 0.55) / 0.4) + rng.gauss(0, 0.01)
        if falls and t > 9.0:
            th = min(1.6, 0.05 * math.exp(2.0 * (t - 9.0)))
        truth.append((t, th))
    est = [(t, th + rng.gauss(0, 0.002)) for t, th in truth]
    rng.shuffle(est_window := est[100:140])          # estimates out of order, within 0.2 s
    est[100:140] = est_window
    duration = n * dt - 1.0
    sim_time = duration - (3.0 if falls else 0.0)
    want = _reference_figures(truth, est, 0.55, 0.785, sim_time, duration)
    # exact while one sample per bin; bounded (and at bin resolution) with 64 bins
    for max_bins, tol in ((summary.MAX_BINS, 1e-9), (64, None)):
        f = summary.TiltFigures(duration, 0.785, max_bins=max_bins)
        for (t, th), (te, e) in zip(truth, est):
            f.add_truth(t, th)
            f.add_estimate(te, e)
        got = f.figures(0.55, sim_time)
        assert len(f.truth) <= max_bins
        assert len(f._truth_by_stamp) <= 2 * summary.PAIR_WINDOW / dt + 2
        if tol is not None:
            for key, value in want.items():
                assert got[key] == pytest.approx(value, abs=tol), (key, got[key], value)
        else:    # merged bins: boundaries on bin edges (bins of n / 64 samples)
            width = f.truth.width * dt
            assert got['rms_estimation_error_deg'] == pytest.approx(
                want['rms_estimation_error_deg'], abs=1e-9)       # not binned
            if falls:   # the bin of the fall is left out of the figures before it
                assert abs(got['fell_at'] - want['fell_at']) <= width
                before = max(abs(th) for t, th in truth if 0.55 <= t < want['fell_at'] - width)
                assert math.degrees(before) <= got['peak_tilt_deg'] <= want['peak_tilt_deg']
            else:
                assert got['fell_at'] is None
                assert abs(got['settle_time'] - want['settle_time']) <= width
                # the bin of the release is left out (it holds samples of the hold)
                later = max(abs(th) for t, th in truth if t >= 0.55 + width)
                assert math.degrees(later) <= got['peak_tilt_deg'] <= want['peak_tilt_deg']
                assert got['rms_tilt_tail_deg'] == pytest.approx(want['rms_tilt_tail_deg'],
                                                                 rel=0.1)


def test_the_launcher_keeps_a_bounded_window_of_samples():
    from bb_bringup.launcher.monitor import Samples
    s = Samples(2, maxlen=100)
    for i in range(1000):
        s.append((i, -i))
    assert 100 <= len(s) < 200 and s.total == 1000 and s[-1] == (999, -999)
    assert [t for t, _ in s.since(990)] == list(range(990, 1000))
    assert Series(window=100).true_tilt.maxlen == 100
