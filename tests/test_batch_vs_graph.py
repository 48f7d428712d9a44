"""The batch path (bb_bringup.batch) agrees with the node graph on one lockstep scenario.

The same scenario (seed 0, Kalman + LQR, 0.05 rad initial tilt, 200 Hz samples, 1 kHz
physics, lockstep) runs as the real graph (five processes over DDS) and on the batch path
(one process, the same cores). Compared: the /tilt sequence (by the stamps of /imu/data),
the true tilt /sim/tilt of every sample, and the final wheel state.

The graph's start-up is a race, not data flow: the sim publishes its first samples before
DDS has matched every subscription (each node starts with the first sample it hears), and
while the controller has heard nothing from the estimator it answers joint states [0, 0] at
once ("no estimate"), so its very first estimate may come too late for its sample. Which sample
each node started with and the first sample the controller computed a command for are read
off the graph run (:func:`start_up_of`) and given to the batch run. Everything after that is
data flow, and the comparison is exact (to the last bit): any difference is a difference of
the data flow, and the assertion says where it starts.
"""

from __future__ import annotations

import os

import numpy as np
import pytest


DURATION = 2.0
INITIAL_TILT = 0.05
SEED = 0
RATE = 200.0
INIT_SAMPLES = 50     # the estimator's default start-up samples
ATTEMPTS = 3


def unclean_start(g: dict, period_ns: int) -> str | None:
    """Why this graph run's start cannot be replicated (None: it can).

    During the start-up the sim advances on the controller's [0, 0] answers to the joint
    states and does not wait for the IMU -> estimator path; on a loaded machine the estimator
    can then fall more than its queue (keep last 5) behind and lose raw samples. Which ones is
    not observable from outside, so such a run is not compared (and the test runs the graph
    again). Clean: the estimator took every raw sample from the imu node's first one on.
    """
    raw_k = [st // period_ns for st, _, _ in g['raw']]
    est_k = [st // period_ns for st in g['est_stamps']]
    if est_k[0] - raw_k[0] != INIT_SAMPLES - 1:
        return (f'estimator start-up from raw sample {raw_k[0]} to its first estimate at '
                f'{est_k[0]}: not {INIT_SAMPLES} samples')
    missing = sorted(set(k for k in raw_k if k >= est_k[0]) - set(est_k))
    if missing:
        return f'no estimate for raw samples {missing[:5]}'
    if any('re-initialising' in v for v in g['logs'].values()):
        return 'the estimator re-initialised'
    return None


def wall_clock_answers(g: dict) -> str | None:
    """Why this run's answers are not all data flow (None: they are).

    The controller answers a sample by a wall-clock fallback when one of its two messages is
    late on a loaded machine: an estimate that waited ``pending_timeout`` (20 ms) for its joint
    state, or a joint state that waited ``estimate_timeout`` for its ``/imu/data`` beyond the
    one of the first sample (which has no raw sample). Which sample and with what is the
    wall clock's choice, so such a run is not compared (and the graph runs again).
    """
    c = g['status'].get('/balance_controller/status', {}).get('counters', {})
    if c.get('pending_timeouts', 0) or c.get('estimate_timeouts', 0) > 1:
        return (f'wall-clock answers: pending_timeouts {c.get("pending_timeouts", 0)}, '
                f'estimate_timeouts {c.get("estimate_timeouts", 0)}')
    return None


@pytest.mark.timeout(240)
def test_batch_path_reproduces_the_lockstep_graph(ros_domain):
    from bb_bringup.bench import graph
    from bb_bringup import batch

    period_ns = int(round(1e9 / RATE))
    attempts = []
    for _ in range(ATTEMPTS):
        g = graph.run_lockstep(ros_domain, DURATION, estimator='kalman', controller='lqr',
                               seed=SEED, initial_tilt=INITIAL_TILT, sensor_rate=RATE,
                               full=True, sim_first=True, lockstep_timeout=12.0)
        logs = '\n'.join(f'--- {k}:\n{v[-800:]}' for k, v in g['logs'].items())
        if not (g['est_stamps'] and g['raw']):
            why = f'no estimate or raw sample heard:\n{logs}'
        elif len(g['tilt']) != len(g['est_stamps']):
            why = (f'/tilt ({len(g["tilt"])}) and /imu/data ({len(g["est_stamps"])}) counts '
                   f'differ: the recorder lost messages')
        else:
            why = unclean_start(g, period_ns) or wall_clock_answers(g)
        if why is None:
            starts = start_up_of(g, period_ns)
            if starts['first_encoder_sample'] >= starts['first_estimator_sample']:
                # the sim timed out only on the samples before the estimator's first
                # /imu/data: how many more the encoders missed is not observable
                why = f'the encoders started after the estimator ({starts})'
        if why is None:
            break
        attempts.append(why)
    else:
        pytest.fail(f'no clean start-up of the graph in {ATTEMPTS} runs: {attempts}')
    cfg = dict(duration=DURATION, initial_tilt=INITIAL_TILT, seed=SEED, imu_seed=SEED,
               sensor_rate=RATE)
    b = batch.run(batch.BatchConfig(**cfg, **starts))
    ctrl = g['status'].get('/balance_controller/status', {}).get('counters', {})
    # the plant: the wheels of every sample (they carry every command applied)
    batch_wheels = {int(st): tuple(w) for st, w in zip(b.stamp_ns, b.wheel_angle)}
    wdiff = [st for st, pos, _ in g['sim_joint'] if st in batch_wheels
             and tuple(pos) != batch_wheels[st]]
    graph_cmds = [d[0] for d in g['pwm'] if d[0] != 0.0][:3]
    batch_cmds = [float(d) for d in b.duty if d != 0.0][:3]
    assert not wdiff, (
        f'the wheels differ from sample {wdiff[0] // period_ns} on ({len(wdiff)} samples; '
        f'starts {starts}; first commands graph {graph_cmds}, batch {batch_cmds}; '
        f'controller counters {ctrl}; sim {g["status"].get("/sim/status")})')
    # /tilt by stamp
    batch_tilt = {int(s): v for s, v in zip(b.stamp_ns, b.estimate) if not np.isnan(v)}
    graph_tilt = dict(zip(g['est_stamps'], g['tilt']))
    common = sorted(set(batch_tilt) & set(graph_tilt))
    assert len(common) >= 0.9 * len(graph_tilt), (
        f'only {len(common)} of {len(graph_tilt)} graph estimates have a batch estimate of the '
        f'same stamp (first graph estimate at {g["est_stamps"][0] * 1e-9:.3f} s, first batch '
        f'estimate at {min(batch_tilt) * 1e-9 if batch_tilt else float("nan"):.3f} s)')
    diffs = [(s, graph_tilt[s] - batch_tilt[s]) for s in common if graph_tilt[s] != batch_tilt[s]]
    assert not diffs, (
        f'/tilt differs at {len(diffs)} of {len(common)} stamps, first at '
        f'{diffs[0][0] * 1e-9:.3f} s by {diffs[0][1]:.3e} rad, largest '
        f'{max(abs(d) for _, d in diffs):.3e} rad (starts {starts}, '
        f'controller counters {ctrl})\n{logs}')
    # the truth, sample by sample: /sim/tilt arrives with /sim/joint_states (one per sample)
    assert len(g['sim_tilt']) == len(g['sim_joint']), (
        f'the recorder heard {len(g["sim_tilt"])} /sim/tilt and {len(g["sim_joint"])} '
        f'/sim/joint_states')
    batch_truth = {int(s): v for s, v in zip(b.stamp_ns, b.tilt)}
    pairs = [(st, v, batch_truth[st]) for (st, _, _), v in zip(g['sim_joint'], g['sim_tilt'])
             if st in batch_truth]
    bad = [(st, gv - bv) for st, gv, bv in pairs if gv != bv]
    assert len(pairs) >= 0.9 * len(b.tilt), f'only {len(pairs)} true samples to compare'
    assert not bad, (
        f'/sim/tilt differs from the batch truth at {len(bad)} of {len(pairs)} samples, first '
        f'at {bad[0][0] * 1e-9:.3f} s by {bad[0][1]:.3e} rad')
    # final state: the sim's last sample (t = DURATION) against the batch's state there
    stamp, pos, vel = g['sim_joint'][-1]
    assert stamp == int(round(DURATION * 1e9)), f'last /sim/joint_states at {stamp * 1e-9} s'
    fin = b.final_state
    assert tuple(pos) == tuple(fin['wheel_angle']) and tuple(vel) == tuple(fin['wheel_speed']), (
        f'final wheel state differs: graph {pos} {vel}, batch {fin["wheel_angle"]} '
        f'{fin["wheel_speed"]}')
    assert g['sim_tilt'][-1] == fin['tilt'], (
        f'final tilt differs: graph {g["sim_tilt"][-1]!r}, batch {fin["tilt"]!r}')


def start_up_of(g: dict, period_ns: int) -> dict:
    """The outcomes of the graph's start-up races, read off its run (see module docstring).

    - the encoders' (and the controller's) first sample: the sim counts the samples it had
      to time out on before the first answer (until it hears the estimator the controller
      answers every joint state at once; a sample with an estimator message but no joint state
      is answered after ``pending_timeout``, so the count is exact only while it is below the
      estimator's first sample);
    - the first sample the controller computed a command for: the sample time its core first
      became ready (``ready_since`` in its status: the first estimate it took);
    - the imu node's first sample: the one whose batch run gives the graph's first raw sample
      (the noise sequence depends on how many samples the model has drawn);
    - the estimator's first raw sample: 49 before its first estimate (50 start-up samples).
    """
    from bb_bringup import batch
    base = dict(duration=DURATION, initial_tilt=INITIAL_TILT, seed=SEED, imu_seed=SEED,
                sensor_rate=RATE)
    first_enc = int(g['status']['/sim/status']['lockstep_startup_timeouts'])
    ready_since = g['status'].get('/balance_controller/status', {}).get('ready_since')
    # never: the controller never took an estimate (every one lost the race), motors off
    first_control = 10 ** 9 if ready_since is None else int(round(ready_since * RATE))
    first_est_k = g['est_stamps'][0] // period_ns
    raw_k = g['raw'][0][0] // period_ns
    for first_imu in range(raw_k - 1, -1, -1):
        probe = batch.run(batch.BatchConfig(**dict(base, duration=(raw_k + 1) / RATE),
                                            first_imu_sample=first_imu,
                                            first_encoder_sample=10 ** 9))
        if tuple(probe.raw_gyro[raw_k]) == tuple(g['raw'][0][1]) and \
                tuple(probe.raw_accel[raw_k]) == tuple(g['raw'][0][2]):
            break
    else:
        raise AssertionError(f'no start of the imu node reproduces its first raw sample '
                             f'{g["raw"][0]}')
    return dict(first_imu_sample=first_imu,
                first_estimator_sample=first_est_k - (INIT_SAMPLES - 1),
                first_encoder_sample=first_enc,
                lost_first_estimates=max(0, first_control - first_est_k))
