#!/usr/bin/env python3
"""Replay a recorded run's sensor data into each tilt estimator and compare with the truth.

    scripts/balance.py --lockstep --duration 10 --record out/run.mcap     # a run (or a real robot)
    scripts/replay_estimators.py out/run                                  # every estimator

The way to try a new filter on data from a real robot: for each estimator, the script starts its
node (``ros2 run bb_kalman ...``) and ``ros2 bag record`` of its ``/imu/data`` and ``/tilt``,
then ``ros2 bag play``\\s the bag's ``/imu/data_raw``, ``/joint_states``, ``/wheel_pwm`` (the
model estimator's command input) and ``/clock`` into it, at the recorded pace, and compares each
estimate (``/imu/data``'s pitch at its stamp) with the recorded ``/sim/tilt`` at that sim time.
Nothing here but those commands and the comparison (:func:`compare`).
"""

from __future__ import annotations

import argparse
import bisect
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

from bb_bringup.launcher import recording

ESTIMATORS = {'kalman': ('bb_kalman', 'kalman_node'),
              'complementary': ('bb_kalman', 'complementary_node'),
              'model': ('bb_kalman', 'model_kalman_node')}
REPLAYED = ('/imu/data_raw', '/joint_states', '/wheel_pwm', '/clock')
OUTPUTS = ('/imu/data', '/tilt')
READY_TIMEOUT = 60.0    # s for the estimator and the recorder to be up
END_GRACE = 1.0         # s after the playback for the last estimates to arrive


def sim_time_of(log_times: list[float], clock: list[tuple[float, float]]) -> list[float]:
    """The sim time at each log time: the newest recorded /clock at or before it ((log time,
    clock) pairs in log order). A bag written by the launcher logs in sim time already."""
    if not clock:
        return list(log_times)
    keys = [c[0] for c in clock]
    out = []
    for t in log_times:
        i = bisect.bisect_right(keys, t) - 1
        out.append(clock[max(i, 0)][1])
    return out


def compare(truth: list[tuple[float, float]], estimates: list[tuple[float, float]],
            skip: float = 0.0) -> dict:
    """RMS and peak |estimate - truth| in degrees over the estimates (stamp s, tilt rad) from
    ``skip`` s of sim time on, the truth (sim time s, tilt rad) linearly interpolated."""
    truth = sorted(truth)
    ts = [t for t, _ in truth]
    errors = []
    for stamp, value in estimates:
        if stamp < skip or not ts or stamp < ts[0] or stamp > ts[-1]:
            continue
        i = bisect.bisect_left(ts, stamp)
        if ts[i] == stamp or i == 0:
            true = truth[i][1]
        else:
            (t0, v0), (t1, v1) = truth[i - 1], truth[i]
            true = v0 + (v1 - v0) * (stamp - t0) / (t1 - t0)
        errors.append(math.degrees(value - true))
    if not errors:
        return {'estimates': 0, 'rms_error_deg': float('nan'), 'peak_error_deg': float('nan')}
    return {'estimates': len(errors),
            'rms_error_deg': math.sqrt(sum(e * e for e in errors) / len(errors)),
            'peak_error_deg': max(abs(e) for e in errors)}


def recorded_truth(bag: str) -> list[tuple[float, float]]:
    """(sim time s, true tilt rad) of the bag's /sim/tilt."""
    data = recording.load(bag, topics=['/sim/tilt', '/clock'])
    clock = [(r.log_time, r.msg.clock.sec + r.msg.clock.nanosec * 1e-9)
             for r in data.get('/clock', [])]
    tilt = data.get('/sim/tilt', [])
    return list(zip(sim_time_of([r.log_time for r in tilt], clock), [r.msg.data for r in tilt]))


def estimates_of(bag: str) -> list[tuple[float, float]]:
    """(stamp s, estimated tilt rad) of a bag's /imu/data estimates (the pitch of the
    orientation; the "no estimate" messages of the start-up and of dropped samples left out)."""
    from bb_common.quaternion import imu_pitch
    out = []
    for r in recording.load(bag, topics=['/imu/data']).get('/imu/data', []):
        theta = imu_pitch(r.msg)
        if theta is not None:
            out.append((recording.stamp(r.msg), theta))
    return out


def _start(cmd, log_path, env):
    log = open(log_path, 'w')
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                            stdin=subprocess.DEVNULL, start_new_session=True), log


def _stop(proc, timeout=10.0) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _wait_for_text(path: str, text: str, proc, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        with open(path, encoding='utf-8', errors='replace') as f:
            if text in f.read():
                return True
        time.sleep(0.05)
    return False


def replay_one(bag: str, estimator: str, out_dir: str, rate: float = 1.0, env=None) -> str:
    """Play the bag into one estimator; returns the bag folder of its outputs."""
    env = dict(os.environ if env is None else env)
    pkg, exe = ESTIMATORS[estimator]
    out_bag = os.path.join(out_dir, estimator)
    node, node_log = _start(['ros2', 'run', pkg, exe, '--ros-args', '-p', 'use_sim_time:=true'],
                            os.path.join(out_dir, f'{estimator}_node.log'), env)
    rec_log_path = os.path.join(out_dir, f'{estimator}_record.log')
    rec, rec_log = _start(['ros2', 'bag', 'record', '--overwrite', '-o', out_bag, *OUTPUTS],
                          rec_log_path, env)
    try:
        if not _wait_for_text(rec_log_path, 'All requested topics are subscribed', rec,
                              READY_TIMEOUT):
            raise RuntimeError(f'{estimator}: the estimator or its recorder did not come up '
                               f'(see {rec_log_path})')
        subprocess.run(['ros2', 'bag', 'play', bag, '--rate', str(rate), '--topics', *REPLAYED,
                        '--wait-for-subscribers', '20'], env=env, check=True,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
        time.sleep(END_GRACE)   # the estimates of the last samples are still on their way
    finally:
        _stop(rec)
        _stop(node)
        rec_log.close()
        node_log.close()
    return out_bag


def run(bag: str, estimators=tuple(ESTIMATORS), out_dir: str | None = None, rate: float = 1.0,
        skip: float = 0.0, env=None, quiet: bool = False) -> dict:
    """{estimator: compare(...) dict plus 'bag'}; prints a table unless ``quiet``."""
    truth = recorded_truth(bag)
    if not truth:
        raise SystemExit(f'{bag}: no /sim/tilt recorded (a bag of scripts/balance.py --record)')
    own = out_dir is None
    out_dir = out_dir or tempfile.mkdtemp(prefix='balancebot-replay-')
    os.makedirs(out_dir, exist_ok=True)
    results = {}
    for name in estimators:
        if not quiet:
            print(f'replaying {bag} into {name} ...', flush=True)
        out_bag = replay_one(bag, name, out_dir, rate, env)
        results[name] = dict(compare(truth, estimates_of(out_bag), skip), bag=out_bag)
    if not quiet:
        print('\n| estimator | estimates | RMS error (deg) | peak error (deg) |\n|---|---|---|---|')
        for name, r in results.items():
            print(f"| {name} | {r['estimates']} | {r['rms_error_deg']:.3f} | "
                  f"{r['peak_error_deg']:.3f} |")
    if own and not quiet:
        print(f'\nestimator outputs: {out_dir}')
    return results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('bag', help='bag folder of a recorded run (scripts/balance.py --record)')
    p.add_argument('--estimators', nargs='+', choices=list(ESTIMATORS),
                   default=list(ESTIMATORS), help='default: all')
    p.add_argument('--rate', type=float, default=1.0, help='playback rate (ros2 bag play -r)')
    p.add_argument('--skip', type=float, default=0.0,
                   help='compare from this sim time on, s (default 0: every estimate)')
    p.add_argument('--out-dir', help='where the estimators\' bags go (default: a temp folder)')
    args = p.parse_args(argv)
    run(args.bag, args.estimators, args.out_dir, args.rate, args.skip)
    return 0


if __name__ == '__main__':
    sys.exit(main())
