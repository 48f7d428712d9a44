"""Node test of complementary_node over real DDS, remapped to run beside a Kalman filter.

The remaps are the ones a comparison run uses; the node must follow all of them (topics, its
private bias topic, its parameter services, its diagnostics name) and publish nothing on the
default names.
"""

import math

from bb_common import testing as bbt
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters


N_INIT = 4
REMAPS = {'__node': 'tilt_cf', '/tilt': '/tilt_cf', '/imu/data': '/imu/data_cf'}


def _set_double(node, executor, proc, service, name, value):
    client = node.create_client(SetParameters, service)
    bbt.wait_for(client.service_is_ready, 10.0, executor, processes=[proc])
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                           value=value)]))
    bbt.wait_for(future.done, 10.0, executor, processes=[proc])
    node.destroy_client(client)
    return future.result().results[0]


def test_complementary_node_remapped_side_by_side(ros_env, test_node, imu_probe):
    node, executor = test_node
    with bbt.start_node('bb_kalman', 'complementary_node', ros_env,
                        params={'init_samples': N_INIT}, remaps=REMAPS) as proc:
        probe = imu_probe(node, executor, proc, tilt='/tilt_cf', imu='/imu/data_cf',
                         bias='/tilt_cf/gyro_bias', status_name='/tilt_cf')
        probe.wait_connected()
        assert node.count_publishers('/tilt') == 0 and node.count_publishers('/imu/data') == 0

        bias = (0.0, -0.04, 0.0)
        first, stamp = probe.start_up(t0=1.0, n_init=N_INIT, tilt=0.2, bias=bias)
        assert first >= N_INIT - 1, f'estimate for sample {first} of a {N_INIT}-sample start-up'
        assert abs(probe.tilt_of(stamp) - 0.2) < 1e-9

        # an accelerometer step with a still gyro: the first-order response of eq. 32-33
        tau = 0.0844
        beta = tau / (tau + 0.005)
        t = probe.next_stamp()
        probe.send(t, gyro=bias, tilt=0.3)
        probe.wait_output(t)
        expected = beta * 0.2 + (1 - beta) * math.atan2(math.sin(0.3), math.cos(0.3))
        got = probe.tilt_of(t)
        assert abs(got - expected) < 1e-9, f'tilt {got}, eq. 32 gives {expected}'
        assert probe.imu[t].orientation_covariance[4] >= 0.0
        bbt.wait_for(lambda: probe.bias, 5.0, executor)
        assert abs(probe.bias[-1] - bias[1]) < 1e-12

        res = _set_double(node, executor, proc, '/tilt_cf/set_parameters', 'time_constant', 0.0)
        assert not res.successful and 'time_constant' in res.reason, res
        res = _set_double(node, executor, proc, '/tilt_cf/set_parameters', 'time_constant', 0.5)
        assert res.successful, res.reason
        # the new tau is used from the next sample on
        t = probe.next_stamp()
        probe.send(t, gyro=bias, tilt=0.3)
        probe.wait_output(t)
        beta = 0.5 / 0.505
        expected = beta * got + (1 - beta) * 0.3
        assert abs(probe.tilt_of(t) - expected) < 1e-9
        d = probe.wait_diag(lambda d: d.get('filter') == 'complementary')
        assert d['initialised'] == 'true', d
