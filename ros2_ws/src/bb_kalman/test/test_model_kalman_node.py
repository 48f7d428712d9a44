"""Node tests of model_kalman_node over real DDS: the test node plays the IMU, the encoders and the
controller (``/imu/data_raw``, ``/joint_states``, ``/wheel_pwm``).

One node process serves the whole sequence (start-up with the encoders silent, a sample waiting
for its joint state, one that does not wait and takes its joint state late, bad joint states and
commands, the command's voltage and its timeout, a NaN IMU sample, run-time tuning and refusals,
a jump back in time) to keep the run short.
"""

import math

from bb_common import testing as bbt
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


N_INIT = 5
TILT = 0.05
BIAS = (0.01, 0.02, -0.03)
SUPPLY = 12.0     # robot.supply_voltage default (bb_description config/robot.yaml)


def _set(node, executor, name, value, proc, kind=ParameterType.PARAMETER_DOUBLE):
    client = node.create_client(SetParameters, '/tilt_estimator/set_parameters')
    bbt.wait_for(client.service_is_ready, 10.0, executor, processes=[proc],
                 describe=lambda: 'set_parameters not available')
    pv = ParameterValue(type=kind)
    if kind == ParameterType.PARAMETER_INTEGER:
        pv.integer_value = int(value)
    else:
        pv.double_value = float(value)
    req = SetParameters.Request()
    req.parameters = [Parameter(name=name, value=pv)]
    future = client.call_async(req)
    bbt.wait_for(future.done, 10.0, executor, processes=[proc])
    node.destroy_client(client)
    return future.result().results[0]


def _get(node, executor, name, proc):
    client = node.create_client(GetParameters, '/tilt_estimator/get_parameters')
    bbt.wait_for(client.service_is_ready, 10.0, executor, processes=[proc])
    future = client.call_async(GetParameters.Request(names=[name]))
    bbt.wait_for(future.done, 10.0, executor, processes=[proc])
    node.destroy_client(client)
    return future.result().values[0]


class Feeds:
    """The encoders' and the controller's topics, as the model filter reads them."""

    def __init__(self, node):
        self.js = node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
        self.cmd = node.create_publisher(
            Float64MultiArray, '/wheel_pwm',
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE))

    def joint_state(self, t_ns, positions=(0.0, 0.0)):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
        m.name = ['left_wheel_joint', 'right_wheel_joint'][:len(positions)]
        m.position = [float(p) for p in positions]
        m.velocity = [0.0] * len(positions)
        self.js.publish(m)

    def command(self, duties):
        self.cmd.publish(Float64MultiArray(data=[float(d) for d in duties]))


def test_model_kalman_node_over_dds(ros_env, test_node, imu_probe):
    node, executor = test_node
    with bbt.start_node('bb_kalman', 'model_kalman_node', ros_env,
                        params={'init_samples': N_INIT, 'max_gap': 0.05}) as proc:
        probe = imu_probe(node, executor, proc)
        feeds = Feeds(node)
        probe.wait_connected()
        bbt.wait_for(lambda: feeds.js.get_subscription_count() >= 1
                     and feeds.cmd.get_subscription_count() >= 1, 15.0, executor,
                     processes=[proc], describe=lambda: 'joint_states / wheel_pwm not matched')

        # -- the encoder and command topics silent: the IMU and the model alone --------------
        first, stamp = probe.start_up(t0=2.0, n_init=N_INIT, tilt=TILT, bias=BIAS)
        assert first >= N_INIT - 1, f'estimate for sample {first}, start-up is {N_INIT}'
        assert abs(probe.tilt_of(stamp) - TILT) < 1e-3, probe.tilt[-3:]
        for _ in range(3):
            t = probe.next_stamp()
            probe.send(t, gyro=BIAS, tilt=TILT)
            probe.wait_output(t)
        d = probe.wait_diag(lambda d: d.get('initialised') == 'true'
                            and int(d.get('encoder_missing', 0)) >= 3)
        assert d['filter'] == 'model' and d['voltage'] == '0', d

        # -- joint states flow: a sample waits for the joint state of its own stamp ----------
        res = _set(node, executor, 'joint_state_wait', 1.0, proc)    # wall s: long
        assert res.successful, res.reason
        t = probe.next_stamp()
        feeds.joint_state(t)
        probe.send(t, gyro=BIAS, tilt=TILT)
        probe.wait_output(t)
        missing = int(probe.wait_diag(lambda d: int(d.get('estimated', 0)) >= len(probe.imu))
                      ['encoder_missing'])
        t = probe.next_stamp()
        probe.send(t, gyro=BIAS, tilt=TILT)        # before its joint state
        probe.spin_for(0.05)
        feeds.joint_state(t)
        probe.wait_output(t)
        d = probe.wait_diag(lambda d: int(d.get('estimated', 0)) >= len(probe.imu))
        assert int(d['encoder_missing']) == missing, \
            f'the sample did not wait for its joint state: {d}'

        # -- bad joint states and commands are ignored and counted ---------------------------
        feeds.joint_state(probe.next_stamp(), positions=(math.nan, 0.0))
        feeds.joint_state(probe.next_stamp(), positions=(0.0,))
        feeds.command([math.nan, 0.1])
        probe.wait_diag(lambda d: d.get('ignored_joint_states') == '2'
                        and d.get('ignored_commands') == '1')
        feeds.command([0.2])
        probe.wait_diag(lambda d: d.get('ignored_commands') == '2' and d.get('voltage') == '0')
        assert 'ignored a /joint_states' in proc.output() and \
            'ignored a /wheel_pwm' in proc.output()

        # -- a wait ends after joint_state_wait (wall) without the joint state -----------------
        res = _set(node, executor, 'joint_state_wait', 0.05, proc)
        assert res.successful, res.reason
        t = probe.next_stamp()
        probe.send(t, gyro=BIAS, tilt=TILT)        # its joint state never comes
        probe.wait_output(t)                       # nor does a next sample: the timer ends it
        d = probe.wait_diag(lambda d: int(d.get('encoder_missing', 0)) == missing + 1)
        missing += 1

        # -- the default (no wait): a sample goes at once, its joint state is used when it comes
        res = _set(node, executor, 'joint_state_wait', 0.0, proc)
        assert res.successful, res.reason
        late = int(d['encoder_late'])
        t = probe.next_stamp()
        probe.send(t, gyro=BIAS, tilt=TILT)        # its joint state is not there
        probe.wait_output(t)                       # answered without waiting for it
        feeds.joint_state(t)
        d = probe.wait_diag(lambda d: int(d.get('encoder_late', 0)) == late + 1)
        assert int(d['encoder_missing']) == missing + 1, d   # its step went without

        # -- a command sets the model's voltage, until it is command_timeout (sim time) old ---
        feeds.command([0.5, 0.3])                  # mean duty 0.4
        probe.wait_diag(lambda d: d.get('voltage') == f'{0.4 * SUPPLY:.4g}')
        # 0.15 s of samples > command_timeout 0.1 s
        for _ in range(int(0.15e9 / imu_probe.PERIOD_NS)):
            t = probe.next_stamp()
            feeds.joint_state(t)
            probe.send(t, gyro=BIAS, tilt=TILT)
            probe.spin_for(0.002)
        probe.wait_output(t)
        probe.wait_diag(lambda d: d.get('voltage') == '0')
        assert all(math.isfinite(v) for v in probe.tilt), probe.tilt[-5:]
        off = abs(probe.tilt_of(t) - TILT)
        # still since its start-up, the body is held (model_kalman.ModelKalman.held): a command
        # it does not follow moves nothing (it threw the free model off by 0.111 rad before)
        assert off < 1e-3, f'a held body was moved {off:.4f} rad by a command'

        # -- a NaN IMU sample is dropped and counted (the runner's checks, as the others) ----
        t_nan = probe.next_stamp()
        probe.send(t_nan, gyro=BIAS, tilt=TILT, accel_extra=(math.nan, 0.0, 0.0))
        t = probe.next_stamp()
        probe.send(t, gyro=BIAS, tilt=TILT)
        probe.wait_output(t)
        assert t_nan not in probe.imu
        probe.wait_diag(lambda d: d.get('dropped_nonfinite') == '1')

        # -- run-time tuning: refusals with a reason, a good value taken ---------------------
        for name, bad in (('gate', -1.0), ('gate', math.nan), ('force_density', 0.0),
                          ('command_timeout', 20.0), ('gear_backlash', -0.01),
                          ('gear_backlash', 0.6), ('motor_dead_zone', 1.0),
                          ('motor_dead_zone', math.nan)):
            res = _set(node, executor, name, bad, proc)
            assert not res.successful and res.reason, f'{name}={bad} accepted: {res}'
        # the robot's drive train at run time: a duty inside the dead zone gives no voltage
        for name, value in (('motor_dead_zone', 0.5), ('gear_backlash', 0.05)):
            res = _set(node, executor, name, value, proc)
            assert res.successful, res.reason
        feeds.command([0.6, 0.6])
        probe.wait_diag(lambda d: d.get('voltage') == f'{0.6 * SUPPLY:.4g}')
        feeds.command([0.4, 0.4])
        probe.wait_diag(lambda d: d.get('voltage') == '0')
        for name in ('motor_dead_zone', 'gear_backlash'):
            res = _set(node, executor, name, 0.0, proc)
            assert res.successful, res.reason
        probe.wait_diag(lambda d: d.get('voltage') == f'{0.4 * SUPPLY:.4g}')
        res = _set(node, executor, 'encoder_counts_per_rev', 1000, proc,
                   ParameterType.PARAMETER_INTEGER)
        assert not res.successful, 'a read-only parameter was changed at run time'
        res = _set(node, executor, 'force_density', 0.004, proc)
        assert res.successful, res.reason
        assert _get(node, executor, 'force_density', proc).double_value == 0.004
        # still estimating with the new matrices, the tilt where the accelerometer puts it
        for _ in range(200):
            t = probe.next_stamp()
            feeds.joint_state(t)
            probe.send(t, gyro=BIAS, tilt=TILT)
            probe.spin_for(0.002)
        probe.wait_output(t)
        assert abs(probe.tilt_of(t) - TILT) < 1e-3, probe.tilt[-3:]

        # -- time jumps back (a sim reset): start-up again ------------------------------------
        first, stamp = probe.start_up(t0=0.5, n_init=N_INIT, tilt=-TILT, bias=BIAS)
        assert first >= N_INIT - 1, f'output {first} samples after the jump'
        assert abs(probe.tilt_of(stamp) + TILT) < 1e-3
        probe.wait_diag(lambda d: d.get('reinit_back') == '1')


def test_model_kalman_node_refuses_a_bad_parameter_at_start(ros_env):
    with bbt.start_node('bb_kalman', 'model_kalman_node', ros_env,
                        params={'force_density': -0.5}) as proc:
        bbt.wait_for(lambda: proc.poll() is not None, 20.0,
                     describe=lambda: 'node did not exit: ' + proc.output()[-500:])
        assert proc.poll() == 2, proc.output()
        assert 'force_density' in proc.output()
