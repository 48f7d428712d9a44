"""The estimator says which samples it gives no estimate for (``~/skipped``).

A lockstep controller waits for either the estimate of a sample or this word, so that during
the start-up, and for a dropped sample, the graph stays in step with the estimator.
"""

import math

from bb_common import testing as bbt
from bb_common.stamps import stamp_ns
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Header


N_INIT = 5
BIAS = (0.01, 0.02, -0.03)


def test_start_up_and_dropped_samples_are_reported_skipped(ros_env, test_node, imu_probe):
    node, executor = test_node
    skipped = {}
    sub = node.create_subscription(Header, '/tilt_estimator/skipped',
                             lambda m: skipped.__setitem__(stamp_ns(m.stamp), m.frame_id),
                             qos_profile_sensor_data)
    with bbt.start_node('bb_kalman', 'kalman_node', ros_env,
                        params={'init_samples': N_INIT}) as proc:
        probe = imu_probe(node, executor, proc)
        probe.wait_connected()
        bbt.wait_for(lambda: sub.get_publisher_count() >= 1, 10.0, executor, processes=[proc],
                     describe=lambda: '/tilt_estimator/skipped not matched')
        first, t_first = probe.start_up(t0=2.0, n_init=N_INIT, tilt=0.05, bias=BIAS)
        # Every start-up sample the estimator took before its first estimate is reported,
        # in order (the first few the probe sent may not have reached it yet: DDS matching).
        last = t_first - 5_000_000
        bbt.wait_for(lambda: last in skipped, 5.0, executor,
                     describe=lambda: f'skipped {sorted(skipped)}, first estimate {t_first}')
        before = sorted(s for s in skipped if s < t_first)
        assert len(before) >= N_INIT - 1, (before, t_first)
        assert before == list(range(before[0], t_first, 5_000_000)), (before, t_first)
        assert {skipped[s] for s in before} == {'initialising'}, skipped
        assert t_first not in skipped, 'a sample with an estimate reported skipped'

        # A NaN sample after the start-up: dropped, and reported so.
        t = probe.next_stamp()
        probe.send(t, gyro=(math.nan, BIAS[1], BIAS[2]), tilt=0.05)
        bbt.wait_for(lambda: t in skipped, 5.0, executor, processes=[proc],
                     describe=lambda: f'skipped so far {sorted(skipped)[-3:]}')
        assert skipped[t] == 'nonfinite', skipped[t]
        assert t not in probe.imu
