"""A stand-in for any node of the graph, for the launcher's own tests (not a simulation).

    python launcher_fake_node.py ROLE [--die-at SIM_SECONDS] --ros-args ...

ROLE sim publishes /clock, /sim/imu (orientation only) and /sim/tilt (a slow sine around
0.01 rad) every 5 ms of sim time as fast as it can, and a JSON /sim/status every 0.1 s that
says it released the body at 0.3 s; tilt_estimator answers each /sim/imu with
/imu/data and /tilt (+0.001 rad); balance_controller answers each /tilt with /wheel_pwm; imu
and encoders only offer their topics. ``--die-at`` makes the node exit with status 7 at that
sim time (a crash, as the launcher sees it). ``--real-time`` paces the sim at one sim second per
wall second (about 2.5 x faster otherwise).
"""

import json
import math
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, Float64MultiArray, String

NAMES = {'sim': 'sim', 'imu': 'imu', 'encoders': 'encoders',
         'tilt_estimator': 'tilt_estimator', 'balance_controller': 'balance_controller'}


def oriented(stamp, theta):
    """An Imu message stamped ``stamp`` whose orientation is a rotation theta about +y."""
    m = Imu()
    m.header.stamp = stamp
    m.orientation.y, m.orientation.w = math.sin(theta / 2), math.cos(theta / 2)
    return m


def main():
    role = sys.argv[1]
    die_at = None
    if '--die-at' in sys.argv:
        die_at = float(sys.argv[sys.argv.index('--die-at') + 1])
    real_time = '--real-time' in sys.argv
    rclpy.init(args=sys.argv)
    node = Node(NAMES[role])
    state = {'t': 0.0}
    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    if role == 'sim':
        clock = node.create_publisher(Clock, '/clock', reliable)
        tilt = node.create_publisher(Float64, '/sim/tilt', qos_profile_sensor_data)
        imu = node.create_publisher(Imu, '/sim/imu', qos_profile_sensor_data)
        status = node.create_publisher(String, '/sim/status', 10)
    elif role == 'imu':       # publishers only: the launcher waits to be matched with them
        node.create_publisher(Imu, '/imu/data_raw', qos_profile_sensor_data)
    elif role == 'encoders':
        from sensor_msgs.msg import JointState
        node.create_publisher(JointState, '/joint_states', qos_profile_sensor_data)
    elif role == 'tilt_estimator':
        pub = node.create_publisher(Float64, '/tilt', qos_profile_sensor_data)
        est = node.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)

        def on_imu(m):
            theta = 2.0 * math.atan2(m.orientation.y, m.orientation.w) + 0.001
            est.publish(oriented(m.header.stamp, theta))
            pub.publish(Float64(data=theta))
        node.create_subscription(Imu, '/sim/imu', on_imu, qos_profile_sensor_data)
    elif role == 'balance_controller':
        pub = node.create_publisher(Float64MultiArray, '/wheel_pwm', reliable)
        node.declare_parameter('mode', 'lqr')
        node.create_subscription(Float64, '/tilt',
                                 lambda m: pub.publish(Float64MultiArray(data=[m.data, m.data])),
                                 qos_profile_sensor_data)
    node.create_subscription(Clock, '/clock',
                             lambda m: state.update(t=m.clock.sec + m.clock.nanosec * 1e-9),
                             reliable)
    try:
        k = 0
        t_start = None
        if role == 'sim':   # like a lockstep sim: start once the estimator and the monitor hear
            while rclpy.ok() and imu.get_subscription_count() < 2:
                rclpy.spin_once(node, timeout_sec=0.05)
        while rclpy.ok():
            if role == 'sim':
                k += 1
                t = k * 0.005
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = int(t), int(round((t % 1.0) * 1e9))
                clock.publish(msg)
                imu.publish(oriented(msg.clock, 0.01 * math.sin(t)))
                tilt.publish(Float64(data=0.01 * math.sin(t)))
                if k % 20 == 0:
                    status.publish(String(data=json.dumps({
                        'released_at': 0.3 if t >= 0.3 else None,
                        'release': 'released' if t >= 0.3 else 'held', 'lockstep_timeouts': 0})))
                state['t'] = t
                rclpy.spin_once(node, timeout_sec=0.0)
                if real_time:
                    t_start = time.monotonic() - t if t_start is None else t_start
                    time.sleep(max(0.0, t_start + t - time.monotonic()))
                else:
                    time.sleep(0.002)
            else:
                rclpy.spin_once(node, timeout_sec=0.01)
            if die_at is not None and state['t'] >= die_at:
                print(f'{role}: dying on purpose at t = {state["t"]:.3f} s', flush=True)
                sys.exit(7)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
