"""The batch path (bb_sim.batch) agrees with the node graph on one lockstep scenario.

The same scenario (seed 0, Kalman + LQR, 0.05 rad initial tilt, 200 Hz samples, 1 kHz
physics, lockstep) runs as the real graph (five processes over DDS) and on the batch path
(one process, the same cores). Compared: the /tilt sequence (by the stamps of /imu/data),
the true tilt /sim/tilt of every sample, and the final wheel state.

Two things of the graph are races, not data flow, and are read off the graph run and given
to the batch run so that both do the same thing:

- the start: the sim publishes its first sample before DDS has matched the subscribers, so
  the first sample the nodes receive is found from the first estimate's stamp (the estimator
  publishes from its 50th raw sample; the IMU drops its first one);
- the order in which the controller handles /joint_states and /imu/data of the first
  estimated samples: until it has taken one estimate, an estimate that comes after its
  sample's joint states is answered [0, 0] and dropped (found from the controller's counters
  of "no estimate" answers and duplicates).

With those, the data flow is the same and the comparison is exact (to the last bit): any
difference is a difference of the data flow, and the assertion says where it starts.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'scripts'))

DURATION = 2.0
INITIAL_TILT = 0.05
SEED = 0
RATE = 200.0
INIT_SAMPLES = 50     # the estimator's default start-up samples


@pytest.mark.timeout(240)
def test_batch_path_reproduces_the_lockstep_graph(ros_domain):
    from bb_bench import graph
    from bb_sim import batch

    g = graph.run_lockstep(ros_domain, DURATION, estimator='kalman', controller='lqr',
                           seed=SEED, initial_tilt=INITIAL_TILT, sensor_rate=RATE, full=True,
                           sim_first=True, lockstep_timeout=12.0)
    logs = '\n'.join(f'--- {k}:\n{v[-800:]}' for k, v in g['logs'].items())
    assert g['est_stamps'], f'the graph published no estimate\n{logs}'
    assert len(g['tilt']) == len(g['est_stamps']), (
        f'/tilt ({len(g["tilt"])}) and /imu/data ({len(g["est_stamps"])}) counts differ: '
        f'the recorder lost messages')
    period_ns = int(round(1e9 / RATE))
    first_est_k = g['est_stamps'][0] // period_ns
    first_sample = first_est_k - INIT_SAMPLES
    ctrl = g['status'].get('/balance_controller/status', {}).get('counters', {})
    zeros = ctrl.get('zero_no_estimate')
    assert zeros is not None, f'no controller status heard: {g["status"]}'
    # estimates that lost the race against their joint states before the first one was taken
    lost = ctrl.get('duplicates', 0)
    assert zeros == first_est_k - first_sample + lost, (
        f'controller counters {ctrl} do not fit a start at sample {first_sample} with the first '
        f'estimate at sample {first_est_k}')
    assert 'reinit' not in logs and 're-initialising' not in logs, (
        f'the estimator re-initialised in the graph (lost samples at the start):\n{logs}')

    b = batch.run(batch.BatchConfig(duration=DURATION, initial_tilt=INITIAL_TILT, seed=SEED,
                                    imu_seed=SEED, sensor_rate=RATE, first_sample=first_sample,
                                    lost_first_estimates=lost))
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
        f'{max(abs(d) for _, d in diffs):.3e} rad (first sample {first_sample}, {lost} first estimates lost, '
        f'controller counters {ctrl})')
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
