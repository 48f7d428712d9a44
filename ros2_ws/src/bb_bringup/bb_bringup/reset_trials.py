#!/usr/bin/env python3
"""Reset trials: knock the robot over, ``/sim/reset``, and check that it balances again, N times.

Starts the five nodes (sim, imu, encoders, an estimator, the LQR controller) on sim time in a
ROS_DOMAIN_ID of its own and, for each trial: waits until the sim has released the body of the
current episode and the robot has stood ``settle`` s of sim time after the release within
``band`` rad (recovered), then knocks it over with ``/sim/push`` (``push_impulse`` = ``impulse``
N s; or, with ``--while-balancing``, not at all), waits for the sim's ``falls`` counter, and
calls ``/sim/reset``. The first episode is the start (not counted as a trial).

    scripts/reset_trials.py --trials 20 --lockstep
    scripts/reset_trials.py --trials 20              # real time

Prints one line per trial and a summary; exits 0 only when every trial recovered.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field

from bb_bringup.launcher.processes import NodeGraph, NodeSpec, find_executable

TRIALS = 20
IMPULSE = 1.5          # N s at push_height 0.15 m: enough to knock the balancing robot over
SETTLE = 2.0           # s of sim time standing after the release = recovered
BAND = 0.15            # rad: |tilt| bound while standing (from 0.5 s after the release)
TRIAL_TIMEOUT = 90.0   # wall s per trial
NODE_NAME = 'reset_trials'
NODES = (('sim', 'bb_sim', 'sim_node'), ('imu', 'bb_imu', 'imu_node'),
         ('encoders', 'bb_imu', 'encoder_node'))


@dataclass
class Trial:
    episode: int
    recovered: bool
    release_wall: float        # wall s from the reset to the release
    max_tilt: float            # rad, max |tilt| from 0.5 s after the release to settle
    note: str = ''


@dataclass
class Result:
    trials: list = field(default_factory=list)
    status: dict = field(default_factory=dict)      # the sim's last /sim/status
    controller: dict = field(default_factory=dict)  # the controller's last status

    @property
    def recovered(self) -> int:
        return sum(t.recovered for t in self.trials)


def node_specs(lockstep: bool, estimator: str, seed: int, sim_params: dict,
               node_params: dict | None = None) -> list:
    """The five nodes; ``node_params`` ``{node: {name: value}}`` set on top (``--param``)."""
    from bb_description.robot_params import default_path
    base = ['--params-file', default_path(), '-p', 'use_sim_time:=true']
    sim = {'lockstep': lockstep, 'seed': seed, 'status_period': 0.05,
           'startup_nodes': f'imu,encoders,tilt_estimator,balance_controller,{NODE_NAME}',
           'push_impulse': IMPULSE, **sim_params}
    specs = []
    for name, pkg, exe in NODES + (('tilt_estimator', 'bb_kalman', f'{estimator}_node'),
                                   ('balance_controller', 'bb_control', 'lqr_node')):
        args = list(base)
        params = sim if name == 'sim' else {'seed': seed} if name == 'imu' else {}
        params = {**params, **(node_params or {}).get(name, {})}
        for k, v in params.items():
            v = str(v).lower() if isinstance(v, bool) else v
            args += ['-p', f'{k}:={v}']
        specs.append(NodeSpec(name, [find_executable(pkg, exe), '--ros-args', *args]))
    return specs


class Probe:
    """The script's own node: /sim/status, /sim/tilt, /clock, the controller's status."""

    def __init__(self, context):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import qos_profile_sensor_data
        from std_msgs.msg import Float64, String
        from std_srvs.srv import Trigger
        self.node = Node(NODE_NAME, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.status: dict = {}
        self.controller: dict = {}
        self.tilt: list = []           # (sim time of the status before it, tilt)
        n = self.node
        n.create_subscription(String, '/sim/status', self._on_status, 50)
        n.create_subscription(String, '/balance_controller/status',
                              lambda m: setattr(self, 'controller', json.loads(m.data)), 10)
        n.create_subscription(Float64, '/sim/tilt', lambda m: self.tilt.append(
            (self.status.get('sim_time', 0.0), m.data)), qos_profile_sensor_data)
        self.reset_client = n.create_client(Trigger, '/sim/reset')
        self.push_client = n.create_client(Trigger, '/sim/push')

    def _on_status(self, msg) -> None:
        self.status = json.loads(msg.data)

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def call(self, client, timeout: float = 10.0) -> bool:
        from std_srvs.srv import Trigger
        if not self.spin_until(client.service_is_ready, timeout):
            return False
        future = client.call_async(Trigger.Request())
        return self.spin_until(future.done, timeout) and future.result().success

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _standing(probe: Probe, episode: int, settle: float, band: float):
    """(done, max |tilt|) of the episode's run after its release."""
    st = probe.status
    if st.get('episode') != episode or st.get('released_at') is None:
        return False, math.nan
    rel = st['released_at']
    tilts = [abs(th) for t, th in probe.tilt if t >= rel + 0.5]
    peak = max(tilts, default=0.0)
    if st.get('falls', 0) > probe.falls_before:
        return True, peak
    # the whole settle window (an excursion beyond band fails the trial but is watched to
    # its end, so that the line says whether the robot fell or caught itself)
    return st['sim_time'] >= rel + settle, peak


@contextlib.contextmanager
def running_graph(lockstep: bool = False, estimator: str = 'kalman', seed: int = 0,
                  domain_id: int | None = None, sim_params: dict | None = None,
                  node_params: dict | None = None):
    """The five nodes and the script's :class:`Probe`, for a ``with`` block: (probe, graph)."""
    import rclpy
    from rclpy.context import Context
    env = dict(os.environ)
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    ctx = Context()
    rclpy.init(args=[], context=ctx,            # not sys.argv: --param is no remap rule
               domain_id=int(env.get('ROS_DOMAIN_ID', '0')))
    probe = Probe(ctx)
    try:
        with NodeGraph(env, tempfile.mkdtemp(prefix='bb-reset-trials-')) as graph:
            for spec in node_specs(lockstep, estimator, seed, sim_params or {}, node_params):
                graph.start(spec)
            yield probe, graph
    finally:
        probe.close()
        ctx.try_shutdown()


def wait_standing(probe: Probe, graph, episode: int, settle: float = SETTLE,
                  band: float = BAND) -> tuple[bool, float, str]:
    """Wait until episode ``episode`` was released and stood ``settle`` s within ``band`` (or
    fell): (recovered, max |tilt| [rad], note)."""
    probe.falls_before = probe.status.get('falls', 0)
    probe.tilt.clear()
    ok = probe.spin_until(lambda: _standing(probe, episode, settle, band)[0], TRIAL_TIMEOUT)
    dead = graph.unexpected_exits()
    if dead:
        raise RuntimeError(f'{dead[0].name} exited: {dead[0].log_tail()}')
    _, peak = _standing(probe, episode, settle, band)
    fell = probe.status.get('falls', 0) > probe.falls_before
    recovered = ok and peak <= band and not fell
    note = (f'timeout: {probe.status.get("release")}' if not ok else 'fell' if fell else
            f'caught itself, beyond {math.degrees(band):.1f} deg' if peak > band else '')
    return recovered, peak, note


def knock_over(probe: Probe) -> None:
    """/sim/push (``push_impulse``) and wait until the sim counted the fall, then 0.5 s more."""
    falls = probe.status.get('falls', 0)
    probe.call(probe.push_client)
    if not probe.spin_until(lambda: probe.status.get('falls', 0) > falls, 30.0):
        raise RuntimeError(f'the push did not knock the robot over: {probe.status}')
    t_fell = probe.status.get('sim_time', 0.0)
    probe.spin_until(lambda: probe.status.get('sim_time', 0.0) >= t_fell + 0.5, 30.0)


def run(trials: int = TRIALS, lockstep: bool = False, estimator: str = 'kalman', seed: int = 0,
        while_balancing: bool = False, settle: float = SETTLE, band: float = BAND,
        domain_id: int | None = None, sim_params: dict | None = None,
        auto_reset: bool = False, quiet: bool = False,
        node_params: dict | None = None) -> Result:
    """Run ``trials`` reset trials (see the module docstring); the per-trial figures.

    ``auto_reset``: the sim resets by itself after the fall (its ``auto_reset`` parameter)
    instead of the script calling /sim/reset.
    """
    result = Result()
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    params = dict(sim_params or {})
    if auto_reset:
        params.update(auto_reset=True, auto_reset_delay=0.5)
    with running_graph(lockstep, estimator, seed, domain_id, params,
                       node_params) as (probe, graph):
        episode = 0
        for i in range(trials + 1):
            recovered, peak, note = wait_standing(probe, graph, episode, settle, band)
            st = probe.status
            if i > 0:
                released = st.get('released_at') is not None and st.get('episode') == episode
                release_wall = probe.release_wall if released else math.nan
                result.trials.append(Trial(episode, recovered, release_wall, peak, note))
                say(f'trial {i:3d}: episode {episode} {"recovered" if recovered else "FAILED"}'
                    f', released {release_wall:.2f} s (wall) after the reset, max |tilt| '
                    f'{math.degrees(peak):.2f} deg {note}')
            elif not recovered:   # the start is no trial: reported, then reset as any other
                say(f'start: episode 0 did not balance ({note or "beyond the band"}; the sim '
                    f'answered {st.get("loop", {}).get("total", {}).get("answered")} of '
                    f'{st.get("loop", {}).get("total", {}).get("samples")} samples in time)')
            if i == trials:
                break
            if not while_balancing and note != 'fell':   # (a fallen robot needs no push)
                knock_over(probe)
            reset_wall = time.monotonic()
            if not auto_reset and not probe.call(probe.reset_client):
                raise RuntimeError('/sim/reset failed')
            episode += 1
            probe.spin_until(lambda: probe.status.get('episode') == episode
                             and probe.status.get('released_at') is not None, TRIAL_TIMEOUT)
            probe.release_wall = time.monotonic() - reset_wall
        result.status = dict(probe.status)
        result.controller = dict(probe.controller)
    say(f'recovered {result.recovered} of {len(result.trials)} '
        f'({"lockstep" if lockstep else "real time"}, {estimator}, '
        f'{"while balancing" if while_balancing else "after a fall"}'
        f'{", auto-reset" if auto_reset else ""})')
    return result


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=int, default=TRIALS, help=f'default {TRIALS}')
    p.add_argument('--lockstep', action='store_true')
    p.add_argument('--estimator', default='kalman', choices=('kalman', 'complementary',
                                                             'model_kalman'))
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--while-balancing', action='store_true',
                   help='reset a balancing robot instead of a fallen one')
    p.add_argument('--auto-reset', action='store_true',
                   help='let the sim reset by itself after the fall (its auto_reset parameter)')
    p.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                   help='set a parameter of one node (sim, imu, encoders, tilt_estimator, '
                        'balance_controller), e.g. balance_controller:latency_compensation:=false;'
                        ' repeatable')
    a = p.parse_args(argv)
    from bb_bringup.launcher.balance import UsageError, parse_param
    node_params: dict = {}
    try:
        for text in a.param:
            node, name, value = parse_param(text)
            node_params.setdefault(node, {})[name] = value
    except UsageError as exc:
        p.error(str(exc))
    result = run(a.trials, a.lockstep, a.estimator, a.seed, a.while_balancing,
                 auto_reset=a.auto_reset, node_params=node_params)
    return 0 if result.recovered == len(result.trials) else 1


if __name__ == '__main__':
    sys.exit(main())
