"""Soak: one long real-time run of the launcher, memory of every process sampled over time.

The launcher (``scripts/balance.py``, as a user starts it) runs the real graph for
``duration`` seconds of sim time; every ``period`` seconds of wall time the resident memory (RSS)
of the launcher and of each node is sampled. At the end the run's summary (``--summary-json``)
gives the timeouts and drops the nodes counted on their status topics. Memory growth is the
slope of a least-squares line through each process's samples after the first ``warmup``
seconds (start-up allocations left out), in MB per 100 s of wall time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

from bb_bringup.bench.common import BALANCE, table

NODES = {'sim_node': 'sim', 'imu_node': 'imu', 'encoder_node': 'encoders',
         'kalman_node': 'tilt_estimator', 'complementary_node': 'tilt_estimator',
         'lqr_node': 'balance_controller', 'pid_node': 'balance_controller'}


def _name(proc) -> str:
    try:
        cmd = ' '.join(proc.cmdline())
    except Exception:  # noqa: BLE001 - gone meanwhile
        return '?'
    for exe, name in NODES.items():
        if exe in cmd:
            return name
    return os.path.basename(cmd.split(' ')[0])


def slope_per_100s(samples) -> float | None:
    """Least-squares slope of (t [s], value) pairs, per 100 s; None with fewer than 3."""
    if len(samples) < 3:
        return None
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    var = sum((t - mt) ** 2 for t, _ in samples)
    if var <= 0.0:
        return None
    return 100.0 * sum((t - mt) * (v - mv) for t, v in samples) / var


def run(domain: int, duration: float = 600.0, period: float = 5.0, warmup: float = 20.0,
        lockstep: bool = False, extra_args=(), progress=print) -> dict:
    """Run the graph for ``duration`` sim seconds (real time unless ``lockstep``) and sample
    memory. The run goes on after a fall (``--no-stop-on-fall``): the soak is of the software;
    whether the robot stayed up is in the summary."""
    import psutil
    out_dir = tempfile.mkdtemp(prefix='bb-soak-')
    summary_path = os.path.join(out_dir, 'summary.json')
    cmd = [sys.executable, *BALANCE, '--duration', f'{duration:g}',
           '--domain-id', str(domain), '--summary-json', summary_path, '--arm-time', '0.3',
           '--no-stop-on-fall', *(['--lockstep'] if lockstep else []), *extra_args]
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    progress(f'soak: {" ".join(cmd[1:])}')
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    rss: dict[str, list] = {}
    t0 = time.monotonic()
    launcher = psutil.Process(proc.pid)
    next_sample = t0
    try:
        while proc.poll() is None:
            now = time.monotonic()
            if now >= next_sample:
                next_sample += period
                for p in [launcher] + launcher.children():
                    try:
                        if p.status() == psutil.STATUS_ZOMBIE:
                            continue    # ended, not yet reaped: no memory left to sample
                        mb = p.memory_info().rss / 1e6
                    except psutil.Error:
                        continue
                    name = 'launcher' if p.pid == proc.pid else _name(p)
                    rss.setdefault(name, []).append((now - t0, mb))
                if int(now - t0) % 60 < period:
                    progress(f'soak: {now - t0:.0f} s wall, launcher RSS '
                             f'{rss.get("launcher", [(0, 0)])[-1][1]:.1f} MB')
            time.sleep(min(0.5, max(0.0, next_sample - time.monotonic())))
        output = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    wall = time.monotonic() - t0
    try:
        with open(summary_path, encoding='utf-8') as f:
            figures = json.load(f)
    except (OSError, ValueError):
        figures = {}
    memory = {}
    for name, samples in rss.items():
        steady = [(t, v) for t, v in samples if t >= warmup] or samples
        memory[name] = {'first_mb': samples[0][1], 'last_mb': samples[-1][1],
                        'max_mb': max(v for _, v in samples), 'samples': len(samples),
                        'slope_mb_per_100s': slope_per_100s(steady)}
    status = figures.get('status', {})
    return {'duration': duration, 'wall_s': wall, 'lockstep': lockstep,
            'fell_at': figures.get('fell_at'), 'exit_code': proc.returncode,
            'ended_by': figures.get('ended_by'), 'sim_time': figures.get('sim_time'),
            'memory': memory, 'rss': rss,
            'lockstep_timeouts': figures.get('lockstep_timeouts'),
            'command_timeouts': status.get('/sim/status', {}).get('data.command_timeouts'),
            'controller_timeouts': {k.rsplit('.', 1)[-1]: v for k, v in
                                    status.get('/balance_controller/status', {}).items()
                                    if 'timeout' in k and isinstance(v, int)},
            'messages_dropped': figures.get('messages_dropped'),
            'bad_inputs': figures.get('bad_inputs'),
            'bad_inputs_total': figures.get('bad_inputs_total'),
            'strange_stamps_total': figures.get('strange_stamps_total'),
            'summary': output.strip().splitlines()[-12:] if output else []}


def report(res: dict) -> str:
    def f(x, d=1):
        return 'n/a' if x is None else f'{x:.{d}f}'
    rows = [[name, f(m['first_mb']), f(m['last_mb']), f(m['max_mb']),
             f(m['slope_mb_per_100s'], 2), m['samples']]
            for name, m in sorted(res['memory'].items())]
    s = table(rows, ['process', 'RSS first MB', 'RSS last MB', 'RSS max MB',
                     'growth MB / 100 s', 'samples'])
    s += (f"\nrun: {res['duration']:g} s of sim time asked, {f(res['sim_time'], 2)} s run, "
          f"{'lockstep' if res['lockstep'] else 'real time'}, ended by {res['ended_by']}, exit "
          f"{res['exit_code']}, fell at {f(res['fell_at'], 2)} s, {res['wall_s']:.0f} s wall")
    s += (f"\nsim: lockstep timeouts {res['lockstep_timeouts']}, command timeouts "
          f"{res['command_timeouts']}; controller: {res['controller_timeouts'] or 'n/a'}")
    s += (f"\ndrops: messages dropped {res['messages_dropped']}; bad inputs counted by the "
          f"nodes {res['bad_inputs_total']} {res['bad_inputs'] or ''}; stamps off sim time "
          f"{res['strange_stamps_total']}")
    return s
