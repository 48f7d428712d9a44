"""The estimator publishes one ``/imu/data`` per raw sample, marked when it has no estimate.

A lockstep controller answers a sample once it has the estimator's message of it, so during
the start-up, and for a dropped sample, the estimator still publishes: REP-145's "no estimate"
(``orientation_covariance[0] = -1``, and ``-1`` for the rate too). ``/tilt`` carries estimates
only.
"""

import math

from bb_common import testing as bbt
from bb_common.quaternion import NO_ESTIMATE

N_INIT = 5
BIAS = (0.01, 0.02, -0.03)
PERIOD = 5_000_000


def test_one_imu_data_per_raw_sample_marked_without_an_estimate(ros_env, test_node, imu_probe):
    node, executor = test_node
    with bbt.start_node('bb_kalman', 'kalman_node', ros_env,
                        params={'init_samples': N_INIT}) as proc:
        probe = imu_probe(node, executor, proc)
        probe.wait_connected()
        first, t_first = probe.start_up(t0=2.0, n_init=N_INIT, tilt=0.05, bias=BIAS)
        # Every start-up sample the estimator took before its first estimate has a marked
        # /imu/data of its stamp, in order (the first few the probe sent may not have reached
        # it yet: DDS matching); the ones with an estimate are not marked.
        last = t_first - PERIOD
        bbt.wait_for(lambda: last in probe.no_estimate, 5.0, executor, processes=[proc],
                     describe=lambda: f'marked {sorted(probe.no_estimate)}, first estimate '
                                      f'{t_first}')
        before = sorted(probe.no_estimate)
        assert len(before) >= N_INIT - 1, (before, t_first)
        assert before == list(range(before[0], t_first, PERIOD)), (before, t_first)
        for t in before:
            m = probe.no_estimate[t]
            assert m.orientation_covariance[0] == NO_ESTIMATE
            assert m.angular_velocity_covariance[0] == NO_ESTIMATE
            assert m.header.frame_id == 'imu_link'
            assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == \
                (0.0, 0.0, 0.0, 1.0)
        assert probe.imu[t_first].orientation_covariance[0] > 0.0
        n_tilt = len(probe.tilt)

        # A NaN sample after the start-up: dropped, and marked; the next one is an estimate.
        t = probe.next_stamp()
        probe.send(t, gyro=(math.nan, BIAS[1], BIAS[2]), tilt=0.05)
        t_next = t + PERIOD
        probe.send(t_next, gyro=BIAS, tilt=0.05)
        probe.wait_output(t_next)
        bbt.wait_for(lambda: t in probe.no_estimate, 5.0, executor, processes=[proc],
                     describe=lambda: f'marked so far {sorted(probe.no_estimate)[-3:]}')
        assert t not in probe.imu
        assert sorted(set(probe.imu) | set(probe.no_estimate)) == \
            list(range(before[0], t_next + PERIOD, PERIOD)), 'one /imu/data per raw sample'
        # /tilt: one per estimate, none for the marked samples
        bbt.wait_for(lambda: len(probe.tilt) >= len(probe.imu), 5.0, executor,
                     describe=lambda: f'{len(probe.tilt)} /tilt for {len(probe.imu)} estimates')
        assert len(probe.tilt) == len(probe.imu) >= n_tilt
