"""The floor of a composed lockstep graph: rclpy and DDS alone, in one process, no work.

The relays of :mod:`bb_bringup.bench.relay` (the graph's topics, QoS and ``use_sim_time``, each
forwarding what it hears) and a driver in the sim's place, all in one process with one executor
(``bb_common.node_runtime.make_executor``), stepped in lockstep: the driver publishes a sample
as the sim does (``/clock``, ``/sim/imu``, ``/sim/joint_states``, ``/sim/tilt``) and spins until
the controller relay's ``/wheel_pwm`` for it is back. Per period that is the real graph's
10 publications and 10 deliveries (``/clock`` to the four nodes), with no physics, no sensor
model, no filter and no controller. So its speed bounds what a composed graph of these rclpy
nodes can reach, whatever its cores cost: the composition target of issue 17 (15 x real time
at 200 Hz, i.e. 333 us per period for everything) is out of reach where this floor alone needs
more than that.

Figures: periods per wall second and per CPU second of the process (all its threads,
``time.process_time``; on a shared machine the CPU figure is the steadier one), and both as a
real-time factor at the sample rate.
"""

from __future__ import annotations

import time

PERIODS = 2000
WARMUP = 50
SPIN_TIMEOUT = 0.5   # s: longest wait for one answer before the run is declared stuck


def _timed(step, periods: int) -> tuple:
    """(wall s, CPU s) of ``periods`` calls of ``step(k)`` after the first answered one
    (until every subscription is matched the first samples are lost) and :data:`WARMUP`."""
    start = time.monotonic()
    k = 0
    while not step(k):
        k += 1
        if time.monotonic() - start > 20.0:
            raise RuntimeError('composed floor: the relays never answered (DDS matching)')
    for _ in range(WARMUP):
        k += 1
        if not step(k):
            raise RuntimeError(f'composed floor: no answer to period {k}')
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(periods):
        k += 1
        if not step(k):
            raise RuntimeError(f'composed floor: no answer to period {k}')
    return time.perf_counter() - wall0, time.process_time() - cpu0


def run(periods: int = PERIODS, rate: float = 200.0, domain_id: int | None = None,
        intra_process: bool = False) -> dict:
    """Step the relay graph ``periods`` times after :data:`WARMUP` (see the module docstring);
    ``intra_process``: with the component container's local delivery
    (bb_bringup.intra_process; the driver changes its messages only once they were answered)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64, Float64MultiArray

    from bb_bringup.bench.relay import COMMAND_QOS, ROLES, Relay
    from bb_bringup.intra_process import IntraProcess
    from bb_common.node_runtime import make_executor

    context = Context()
    rclpy.init(context=context, args=[], domain_id=domain_id)
    sim_time = [Parameter('use_sim_time', Parameter.Type.BOOL, True)]
    nodes = []
    ipc = IntraProcess() if intra_process else None
    uninstall = ipc.install() if ipc is not None else (lambda: None)
    try:
        nodes = [Relay(role, context=context, parameter_overrides=sim_time) for role in ROLES]
        driver = Node('floor_sim', context=context)
        nodes.append(driver)
        sensor = qos_profile_sensor_data
        pubs = (driver.create_publisher(Clock, '/clock', 10),
                driver.create_publisher(Imu, '/sim/imu', sensor),
                driver.create_publisher(JointState, '/sim/joint_states', sensor),
                driver.create_publisher(Float64, '/sim/tilt', sensor))
        answered = [-1]

        def on_pwm(msg) -> None:
            if len(msg.data) == 3:      # the relay's answers name their sample (ns)
                answered[0] = max(answered[0], int(msg.data[2]))

        driver.create_subscription(Float64MultiArray, '/wheel_pwm', on_pwm, COMMAND_QOS)
        executor = make_executor(context)
        if ipc is not None:
            ipc.attach(executor)
        for node in nodes:
            executor.add_node(node)
        clock, imu, js, tilt = Clock(), Imu(), JointState(), Float64()
        js.name = ['left_wheel_joint', 'right_wheel_joint']
        js.position, js.velocity, js.effort = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
        period_ns = int(round(1e9 / rate))

        def step(k: int) -> bool:
            ns = (k + 1) * period_ns
            clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
            imu.header.stamp = js.header.stamp = clock.clock
            for pub, msg in zip(pubs, (clock, imu, js, tilt)):
                pub.publish(msg)
            deadline = time.monotonic() + SPIN_TIMEOUT
            while answered[0] < ns:
                if time.monotonic() > deadline:
                    return False
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            return True

        wall, cpu = _timed(step, periods)
        executor.shutdown()
    finally:
        if ipc is not None:
            ipc.attach(None)
        for node in nodes:
            node.destroy_node()
        uninstall()
        rclpy.try_shutdown(context=context)
    return {'periods': periods, 'rate': rate, 'wall_s': wall, 'cpu_s': cpu,
            'intra_process': intra_process,
            'us_per_period': wall / periods * 1e6, 'cpu_us_per_period': cpu / periods * 1e6,
            'realtime_factor': periods / rate / wall, 'cpu_factor': periods / rate / cpu}
