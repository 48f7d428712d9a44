"""Node tests of kalman_node over real DDS: the test node plays the IMU on /imu/data_raw.

One node process serves the whole behaviour sequence (start-up, outputs, a NaN sample, run-time
parameters, a jump back in time) to keep the run short.
"""

import math

from bb_common import testing as bbt
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from bb_kalman.estimator_node import UNKNOWN_VARIANCE
from bb_kalman.tilt_kalman import DEFAULT_P0


N_INIT = 5
TILT = 0.1
BIAS = (0.01, 0.02, -0.03)


def _set_param(node, executor, service, name, value, proc):
    client = node.create_client(SetParameters, service)
    bbt.wait_for(client.service_is_ready, 10.0, executor, processes=[proc],
                 describe=lambda: f'{service} not available')
    req = SetParameters.Request()
    req.parameters = [Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
    future = client.call_async(req)
    bbt.wait_for(future.done, 10.0, executor, processes=[proc])
    node.destroy_client(client)
    return future.result().results[0]


def _get_param(node, executor, service, name, proc):
    client = node.create_client(GetParameters, service)
    bbt.wait_for(client.service_is_ready, 10.0, executor, processes=[proc])
    future = client.call_async(GetParameters.Request(names=[name]))
    bbt.wait_for(future.done, 10.0, executor, processes=[proc])
    node.destroy_client(client)
    return future.result().values[0].double_value


def test_kalman_node_over_dds(ros_env, test_node, imu_probe):
    node, executor = test_node
    with bbt.start_node('bb_kalman', 'kalman_node', ros_env,
                        params={'init_samples': N_INIT, 'max_gap': 0.05}) as proc:
        probe = imu_probe(node, executor, proc)
        probe.wait_connected()

        # -- start-up: nothing before N_INIT samples, then one output per sample -------------
        first, stamp = probe.start_up(t0=2.0, n_init=N_INIT, tilt=TILT, bias=BIAS)
        assert first >= N_INIT - 1, \
            f'output for sample {first} before the end of the {N_INIT}-sample start-up'
        imu = probe.imu[stamp]
        assert imu.header.frame_id == 'imu_link'
        theta = probe.tilt_of(stamp)
        assert abs(theta - TILT) < 1e-9, f'first estimate {theta} rad, accelerometer {TILT}'
        q = imu.orientation
        assert (q.x, q.y, q.z, q.w) == (0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)), q
        cov = list(imu.orientation_covariance)
        assert cov[4] == DEFAULT_P0 and cov[0] == cov[8] == UNKNOWN_VARIANCE, cov
        assert all(cov[i] == 0.0 for i in (1, 2, 3, 5, 6, 7)), cov

        # -- a moving sample: bias-corrected rates, acceleration passed through --------------
        t = probe.next_stamp()
        probe.send(t, gyro=(BIAS[0] + 0.1, BIAS[1] + 0.5, BIAS[2] - 0.2), tilt=TILT,
                   accel_extra=(0.0, 0.3, 0.0))
        probe.wait_output(t)
        imu = probe.imu[t]
        w = imu.angular_velocity
        assert abs(w.x - 0.1) < 1e-9 and abs(w.z + 0.2) < 1e-9, w
        # 2e-3: if the loaded machine lost start-up samples in transport (sensor QoS), this one
        # comes more than max_gap (0.05 s here) after the last one taken and the filter coasts
        # over the gap in one step of max_gap, which moves the bias by K1 y (measured 1.25e-3)
        assert abs(w.y - 0.5) < 2e-3, f'corrected rate y {w.y} (raw - bias 0.5)'
        assert imu.linear_acceleration.y == 0.3
        assert imu.angular_velocity_covariance[4] > 1e-6, 'bias variance not added to the rate'
        assert 0.0 < imu.orientation_covariance[4] < DEFAULT_P0
        bbt.wait_for(lambda: probe.bias, 5.0, executor)
        assert abs(probe.bias[-1] - BIAS[1]) < 1e-3, f'gyro_bias topic {probe.bias[-1]}'

        # -- a NaN sample is dropped and counted, the next one is estimated -------------------
        t_nan = probe.next_stamp()
        probe.send(t_nan, gyro=BIAS, tilt=TILT, accel_extra=(math.nan, 0.0, 0.0))
        t = probe.next_stamp()
        probe.send(t, gyro=BIAS, tilt=TILT)
        probe.wait_output(t)
        assert t_nan not in probe.imu, 'an estimate was published for the NaN sample'
        probe.wait_diag(lambda d: d.get('dropped_nonfinite') == '1')
        assert all(math.isfinite(v) for v in probe.tilt), probe.tilt[-5:]
        bbt.wait_for(lambda: 'nonfinite' in proc.output(), 5.0, executor, processes=[proc],
                     describe=lambda: 'no warning logged for the dropped sample; output:\n'
                                      + proc.output()[-1500:])

        # -- run-time tuning: a bad R is refused with a reason, a good one taken --------------
        for bad in (-1.0, math.nan, 0.0):
            res = _set_param(node, executor, '/tilt_estimator/set_parameters', 'r_measure', bad,
                             proc)
            assert not res.successful and res.reason, f'r_measure={bad} accepted: {res}'
        res = _set_param(node, executor, '/tilt_estimator/set_parameters', 'r_measure', 2e-5, proc)
        assert res.successful, res.reason
        assert _get_param(node, executor, '/tilt_estimator/get_parameters', 'r_measure',
                          proc) == 2e-5

        # -- time jumps back (a sim reset): start-up again ------------------------------------
        before = len(probe.imu)
        first, stamp = probe.start_up(t0=0.5, n_init=N_INIT, tilt=-TILT, bias=BIAS)
        assert first >= N_INIT - 1, f'output {first} samples after the jump, start-up is {N_INIT}'
        assert abs(probe.tilt_of(stamp) + TILT) < 1e-9
        assert len(probe.imu) > before
        probe.wait_diag(lambda d: d.get('reinit_back') == '1')


def test_kalman_node_refuses_a_bad_parameter_at_start(ros_env):
    with bbt.start_node('bb_kalman', 'kalman_node', ros_env, params={'q_angle': -0.5}) as proc:
        bbt.wait_for(lambda: proc.poll() is not None, 20.0,
                     describe=lambda: 'node did not exit: ' + proc.output()[-500:])
        assert proc.poll() == 2, proc.output()
        assert 'q_angle' in proc.output()
