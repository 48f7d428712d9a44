#!/usr/bin/env python3
"""Benchmarks of the balancebot testbed, each beside the baseline that bounds it, in one run.

    scripts/bench.py all                 # everything (several minutes)
    scripts/bench.py latency --rates 200 1000 --seconds 20
    scripts/bench.py simspeed | cost | estimation | control | margin
    scripts/bench.py discovery --tries 100
    scripts/bench.py all --quick         # a tiny budget (the smoke test runs this)
    scripts/bench.py soak --duration 600  # one long real-time run, memory per process

Sub-commands (figures and definitions: docs/benchmarks.md):

- ``latency``: real time, sim sample -> /wheel_pwm answer, p50/p90/p99/max, missed samples, CPU
  per node; the real nodes beside bare rclpy relays (same topics, QoS, executor);
- ``simspeed``: lockstep sim seconds per wall second of the whole graph, beside bare PyBullet
  stepping of the same robot with the same per-step I/O (and the batch path);
- ``cost``: microseconds per call of every core;
- ``estimation``: RMS / max tilt error of each estimator on a rig square wave and a balancing
  run with a drifting gyro bias (batch path);
- ``control``: settle time, largest recoverable tilt (beside the full-voltage bound), largest
  push, steady RMS tilt and duty, with ideal motors and with the report's dead zone and backlash;
- ``margin``: how many sample periods late the controller's answers can act before the robot
  falls (batch path, ``bb_bringup.delayed``), with its latency compensation on beside off;
- ``live`` (not part of ``all``): the README's shell recipe and the launcher's default, ``--runs`` times
  each, idle and with one core busy (stayed-up counts), and a live run with ``ros2`` commands
  against the graph (stale-estimate cuts beside a quiet run).
- ``soak`` (not part of ``all``): one real-time run of the launcher (default 10 minutes of sim
  time, ``--duration``; ``--lockstep`` for a lockstep run), the RSS of the launcher and of every
  node sampled over time (growth in MB per 100 s), the timeouts and drops from the nodes'
  status topics.
- ``discovery``: how long a fresh participant needs to see the five nodes (names) and their
  topics, idle and with one core busy, with the workspace's Fast DDS profile beside Fast DDS's
  defaults (docs/discovery.md).
- ``sweep``: the same sweep of batch runs (scripts/sweep.py) on 1 and on 2 local workers;
- ``gym``: the Gymnasium environment (balancebot/Balance-v0, LQR policy) beside the batch path.

Graph benchmarks take a ROS_DOMAIN_ID (``--domain``; default: a free one, leased machine-wide
like the tests do) and keep DDS on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
``--json FILE`` writes every figure for programs. Exit status 0 when every benchmark ran (a
missed target is reported, not an error), 1 when one failed to run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from bb_bringup.bench import common

COMMANDS = ('latency', 'simspeed', 'cost', 'estimation', 'control', 'margin', 'discovery',
            'sweep', 'gym')
EXTRA_COMMANDS = ('soak', 'live')   # run only when asked for by name
SOAK_DURATION = 600.0        # s of sim time (real time: as many of wall time)
RATES = (200.0, 1000.0)
LATENCY_SECONDS = 20.0
SIMSPEED_SECONDS = 10.0
SIMSPEED_REPEATS = 3         # plant alone / batch path / replay, in turn: the fastest of each
EXECUTOR = 'events'

# Targets of issue 7 (2-core machine).
TARGET_P99_200 = 2.0          # ms
TARGET_RATIO_P50_200 = 1.3
TARGET_CPU_200 = 40.0         # % of one core, whole graph
TARGET_MISSED_1000 = 0.1      # %
TARGET_P99_1000 = 3.0         # ms
TARGET_LOCKSTEP_RTF = 4.0
TARGET_LQR_FRACTION = 0.9
# Targets of issue 17 (composition; for an idle machine).
TARGET_COMPOSED_RTF = 15.0
TARGET_COMPOSED_RATIO = 3.0
TARGET_COMPOSED_CPU_200 = 15.0     # % of one core, the whole composed graph in real time
TARGET_COMPOSED_MISSED_1000 = 0.1  # %
TARGET_COMPOSED_P99_1000 = 1.0     # ms
TARGET_BATCH_FRACTION = 0.7        # batch path / plant alone, x real time, same run
LIVE_RUNS = 20                # live: runs of each kind and load
LIVE_CLI_SECONDS = 60.0       # live: sim seconds of the run with CLI commands


def _verdict(ok: bool, text: str) -> str:
    return f'{"MET   " if ok else "MISSED"} {text}'


# ------------------------------------------------------------------------------------ latency
def run_latency(domain: int | None = None, rates=RATES, seconds: float = LATENCY_SECONDS,
                executor: str = EXECUTOR, estimator: str = 'kalman', controller: str = 'lqr',
                warmup: float = 1.0, progress=print) -> dict:
    """Graph and relay baseline at each rate (alternating, same run)."""
    from bb_bringup.bench import latency
    out = {'runs': []}
    with common.Domain(domain) as dom:
        for rate in rates:
            for kind in ('relay', 'graph', 'sim_node', 'composed', 'composed_dds'):
                progress(f'latency: {kind} at {rate:g} Hz, {seconds:g} s '
                         f'({executor} executor) ...')
                if kind in ('sim_node', 'composed', 'composed_dds'):
                    r = latency.measure_sim_node(rate, seconds, dom.domain_id,
                                                 executor=executor, estimator=estimator,
                                                 controller=controller, warmup=warmup,
                                                 composed=kind != 'sim_node',
                                                 intra_process=kind != 'composed_dds')
                else:
                    r = latency.measure(kind, rate, seconds, dom.domain_id, executor=executor,
                                        estimator=estimator, controller=controller,
                                        warmup=warmup)
                out['runs'].append(r)
    return out


def report_latency(res: dict) -> str:
    from bb_bringup.bench.common import table
    rows = []
    by = {}
    for r in res['runs']:
        by[(r['kind'], r['rate'])] = r
        cpu = r['cpu']
        per = ', '.join(f'{k} {v:.1f}' for k, v in cpu.items())
        extra = ''
        if r['kind'] == 'graph' and 'controller_computed_pct' in r:
            extra = f" ({r['controller_computed_pct']:.0f} % computed)"
        rows.append([f"{r['kind']}{extra}", f"{r['rate']:g}", f"{r['p50']:.3f}",
                     f"{r['p90']:.3f}", f"{r['p99']:.3f}", f"{r['max']:.3f}",
                     f"{r['missed']}/{r['samples']} ({r['missed_pct']:.2f} %)",
                     f"{r['cpu_nodes']:.1f}", f"{r['cpu_total']:.1f}", per])
    s = table(rows, ['variant', 'Hz', 'p50 ms', 'p90 ms', 'p99 ms', 'max ms', 'missed',
                     'CPU nodes %', 'CPU +sim %', 'CPU per process % of one core'])
    lines = [s]
    for r in res['runs']:
        if 'exact' in r:
            e = r['exact']
            lines.append(f"relay {r['rate']:g} Hz, answers attributed by stamp (exact): p50 "
                         f"{e['p50']:.3f} p99 {e['p99']:.3f} max {e['max']:.3f} ms, "
                         f"{r['answered_exact']}/{r['samples']} answered at all")
    for rate in sorted({r['rate'] for r in res['runs']}):
        g, b = by.get(('graph', rate)), by.get(('relay', rate))
        sn = by.get(('sim_node', rate))
        if g and b:
            lines.append(f'{rate:g} Hz: graph / relay p50 {g["p50"] / b["p50"]:.2f}, '
                         f'p99 {g["p99"] / b["p99"]:.2f}')
        if sn and g:
            lines.append(f'{rate:g} Hz: with the real sim_node / with the stand-in sim: p50 '
                         f'{sn["p50"] / g["p50"]:.2f}, p99 {sn["p99"] / g["p99"]:.2f}, missed '
                         f'{sn["missed_pct"]:.2f} % vs {g["missed_pct"]:.2f} %')
        if sn:   # the targets are judged on the graph as users run it: the real sim node
            lines.append(f'{rate:g} Hz targets on the graph with the real sim_node:')
            g = sn
        if g and rate == 200.0:
            lines.append(_verdict(g['p99'] < TARGET_P99_200,
                                  f'200 Hz p99 {g["p99"]:.3f} ms < {TARGET_P99_200} ms'))
            if b:
                ratio = g['p50'] / b['p50']
                against = ' (real sim_node against the relays with the stand-in)' if sn else ''
                lines.append(_verdict(ratio <= TARGET_RATIO_P50_200,
                                      f'200 Hz p50 ratio {ratio:.2f} <= {TARGET_RATIO_P50_200}'
                                      + against))
            lines.append(_verdict(g['missed'] == 0, f'200 Hz missed {g["missed"]} == 0'))
            lines.append(_verdict(g['cpu_total'] < TARGET_CPU_200,
                                  f'200 Hz whole graph CPU {g["cpu_total"]:.1f} % (sim '
                                  f'{g["cpu"]["sim"]:.1f} %) < {TARGET_CPU_200} % of one core'))
        if g and rate == 1000.0:
            lines.append(_verdict(g['missed_pct'] < TARGET_MISSED_1000,
                                  f'1000 Hz missed {g["missed_pct"]:.2f} % < '
                                  f'{TARGET_MISSED_1000} % (relay baseline '
                                  f'{b["missed_pct"] if b else math.nan:.2f} %)'))
            lines.append(_verdict(g['p99'] < TARGET_P99_1000,
                                  f'1000 Hz p99 {g["p99"]:.3f} ms < {TARGET_P99_1000} ms (of '
                                  f'the answered samples only: {g["missed_pct"]:.2f} % missed)'))
        lines += _composed_lines(rate, by.get(('composed', rate)), sn,
                                 by.get(('composed_dds', rate)))
    return '\n'.join(lines)


def _composed_lines(rate: float, k: dict | None, sn: dict | None, kd: dict | None = None
                    ) -> list:
    """The composed graph beside the multi-process one (both with the real sim_node) and
    the composed one without intra-process delivery (``kd``), and the targets of issue 17
    (for an idle machine)."""
    if not k:
        return []
    lines = []
    if kd:
        lines.append(f'{rate:g} Hz composed / composed over DDS (--no-intra-process): p50 '
                     f'{k["p50"] / kd["p50"]:.2f}, p99 {k["p99"] / kd["p99"]:.2f}, missed '
                     f'{k["missed_pct"]:.2f} % vs {kd["missed_pct"]:.2f} %, CPU '
                     f'{k["cpu_total"]:.1f} % vs {kd["cpu_total"]:.1f} % of one core')
    if sn:
        lines.append(f'{rate:g} Hz composed / multi-process (real sim_node): p50 '
                     f'{k["p50"] / sn["p50"]:.2f}, p99 {k["p99"] / sn["p99"]:.2f}, missed '
                     f'{k["missed_pct"]:.2f} % vs {sn["missed_pct"]:.2f} %, CPU '
                     f'{k["cpu_total"]:.1f} % vs {sn["cpu_total"]:.1f} % of one core')
    if rate == 200.0:
        lines.append(_verdict(k['cpu_total'] < TARGET_COMPOSED_CPU_200,
                              f'200 Hz composed CPU {k["cpu_total"]:.1f} % < '
                              f'{TARGET_COMPOSED_CPU_200} % of one core'))
    if rate == 1000.0:
        lines.append(_verdict(k['missed_pct'] < TARGET_COMPOSED_MISSED_1000,
                              f'1000 Hz composed missed {k["missed_pct"]:.2f} % < '
                              f'{TARGET_COMPOSED_MISSED_1000} %'))
        lines.append(_verdict(k['p99'] < TARGET_COMPOSED_P99_1000,
                              f'1000 Hz composed p99 {k["p99"]:.3f} ms < '
                              f'{TARGET_COMPOSED_P99_1000} ms'))
    return lines


# ----------------------------------------------------------------------------------- simspeed
#: The estimator of the simulation-speed run: with the report-tuned Kalman filter the robot
#: falls, its IMU saturates on the impact, the estimator drops those samples, the controller
#: does not answer them, and the lockstep sim waits lockstep_timeout for each (a stall, not
#: speed). With this one the robot balances for the whole run.
SIMSPEED_ESTIMATOR = ('complementary', {'time_constant': 0.5})


def run_simspeed(domain: int | None = None, seconds: float = SIMSPEED_SECONDS,
                 rate: float = 200.0, executor: str = EXECUTOR, progress=print) -> dict:
    """Lockstep graph RTF beside bare PyBullet, the bb_sim plant alone and the batch path."""
    from bb_bringup.bench import bare_pybullet, graph
    from bb_bringup import batch
    from bb_description.robot_params import load_robot_params
    robot = load_robot_params()
    out = {'rate': rate, 'seconds': seconds}
    progress(f'simspeed: bare PyBullet, {seconds:g} sim s ...')
    out['bare'] = bare_pybullet.speed(robot, seconds, sensor_rate=rate)
    progress(f'simspeed: bb_sim plant alone, the batch path, the plant replaying the batch '
             f'run ({SIMSPEED_REPEATS} times each) ...')
    from bb_bringup.bench import batchspeed
    kind, params = SIMSPEED_ESTIMATOR
    out.update(batchspeed.compare(robot, batch.BatchConfig(
        duration=seconds, sensor_rate=rate, initial_tilt=0.05, estimator=kind,
        estimator_params=dict(params)), repeats=SIMSPEED_REPEATS))
    for variant, composed, ipc in (('graph', False, True), ('composed', True, True),
                                   ('composed_dds', True, False)):
        progress(f'simspeed: node graph in lockstep'
                 f'{", composed" if composed else ""}{"" if ipc else " over DDS"}, '
                 f'{seconds:g} sim s ...')
        with common.Domain(domain) as dom:
            g = graph.run_lockstep(dom.domain_id, seconds + 0.5, sensor_rate=rate,
                                   executor=executor, full=False, initial_tilt=0.05,
                                   heard_span=True, composed=composed, intra_process=ipc,
                                   estimator=kind, estimator_params=dict(params))
        out[variant] = _lockstep_speed(g)
    from bb_bringup.bench import floor
    for variant, ipc in (('floor', False), ('floor_ipc', True)):
        progress(f'simspeed: composed floor (rclpy relays only, no work'
                 f'{", intra-process" if ipc else ", over DDS"}), {seconds:g} sim s ...')
        with common.Domain(domain) as dom:
            out[variant] = floor.run(periods=max(int(seconds * rate), 100), rate=rate,
                                     domain_id=dom.domain_id, intra_process=ipc)
    return out


def _lockstep_speed(g: dict) -> dict:
    """Sim s per wall s of a lockstep graph run from 0.5 s after the first /clock heard."""
    c = g['clock']
    # from 0.5 s of sim time after the first /clock heard (the start waits for DDS matching)
    i0 = next((i for i, (_, ns) in enumerate(c) if ns >= c[0][1] + 500_000_000), None) \
        if c else None
    if i0 is None or len(c) - i0 < 2:
        raise RuntimeError(f'lockstep graph: only {len(c)} /clock messages heard')
    wall = c[-1][0] - c[i0][0]
    span = (c[-1][1] - c[i0][1]) * 1e-9
    return {'realtime_factor': span / wall, 'wall_s': wall, 'sim_s': span,
            'lockstep_timeouts': g['status'].get('/sim/status', {}).get('lockstep_timeouts')}


def report_simspeed(res: dict) -> str:
    from bb_bringup.bench.common import table
    g, b = res['graph'], res['bare']
    rows = [['node graph, lockstep (5 processes, DDS)', f"{g['realtime_factor']:.2f}",
             f"{g['sim_s']:.2f} sim s in {g['wall_s']:.2f} s"]]
    k = res.get('composed')
    for name, label in (('composed', 'node graph composed (1 process, 1 executor)'),
                        ('composed_dds', 'node graph composed, over DDS (--no-intra-process)')):
        c = res.get(name)
        if c:
            rows.append([label, f"{c['realtime_factor']:.2f}",
                         f"{c['sim_s']:.2f} sim s in {c['wall_s']:.2f} s"])
    def cpu(fig):
        return f"{fig['cpu_factor']:.1f} per CPU s" if 'cpu_factor' in fig else ''
    for name, label in (('floor', 'composed floor over DDS: rclpy relays only, no work'),
                        ('floor_ipc', 'composed floor, intra-process: the same relays')):
        fl = res.get(name)
        if fl:
            rows.append([label, f"{fl['realtime_factor']:.1f}",
                         f"{cpu(fl)}; {fl['cpu_us_per_period']:.0f} CPU us per period"])
    f = res.get('floor_ipc') or res.get('floor')   # the bound: the floor the container has
    rows += [['batch path (same cores, one process)', f"{res['batch']['realtime_factor']:.1f}",
              cpu(res['batch'])],
             ['bb_sim plant alone', f"{res['plant']['realtime_factor']:.1f}", cpu(res['plant'])]]
    bp = res.get('batch_plant')
    if bp:
        rows.append(['bb_sim plant replaying the batch run', f"{bp['realtime_factor']:.1f}",
                     cpu(bp) + ('' if bp['same_trajectory'] else ' (NOT the same motion)')])
    rows.append(['bare PyBullet, same robot and per-step I/O', f"{b['realtime_factor']:.1f}",
                 f"{b['physics_steps_per_s']:.0f} physics steps/s"])
    s = table(rows, ['at %g Hz samples, 1 kHz physics' % res['rate'], 'sim s / wall s', ''])
    s += (f'\n(LQR, {SIMSPEED_ESTIMATOR[0]} filter {SIMSPEED_ESTIMATOR[1]}, robot balancing '
          f'from 0.05 rad)')
    s += f"\ngraph / bare PyBullet: {g['realtime_factor'] / b['realtime_factor']:.3f}"
    fraction = res['batch']['realtime_factor'] / res['plant']['realtime_factor']
    s += '\n' + _verdict(fraction >= TARGET_BATCH_FRACTION,
                         f'batch path / plant alone {fraction:.2f} >= {TARGET_BATCH_FRACTION}')
    if 'cpu_factor' in res['batch']:
        def ratio(a, b):
            return f"{a['cpu_factor'] / b['cpu_factor']:.2f}"
        s += (f"\n(per CPU second: batch path / plant alone {ratio(res['batch'], res['plant'])}"
              + (f"; bound, the plant on the batch run's motion / plant alone "
                 f"{ratio(bp, res['plant'])}; batch path / that plant {ratio(res['batch'], bp)}"
                 if bp else '') + ')')
    s += '\n' + _verdict(g['realtime_factor'] >= TARGET_LOCKSTEP_RTF,
                         f"lockstep {g['realtime_factor']:.2f}x real time >= "
                         f"{TARGET_LOCKSTEP_RTF}x (lockstep timeouts: {g['lockstep_timeouts']})")
    if k:
        ratio = k['realtime_factor'] / g['realtime_factor']
        s += '\n' + _verdict(k['realtime_factor'] >= TARGET_COMPOSED_RTF,
                             f"composed lockstep {k['realtime_factor']:.2f}x real time >= "
                             f"{TARGET_COMPOSED_RTF}x (lockstep timeouts: "
                             f"{k['lockstep_timeouts']})")
        s += '\n' + _verdict(ratio >= TARGET_COMPOSED_RATIO,
                             f'composed / multi-process {ratio:.2f} >= {TARGET_COMPOSED_RATIO}')
        if res.get('composed_dds'):
            s += (f"\ncomposed / composed over DDS: "
                  f"{k['realtime_factor'] / res['composed_dds']['realtime_factor']:.2f}")
    if f and 'cpu_factor' in res['batch']:
        # what a composed graph could reach if its nodes cost nothing beyond the relays'
        # messaging and the cores' own work (the batch path), both per CPU second
        cores_us = 1e6 / (res['batch']['cpu_factor'] * res['rate'])
        bound = 1e6 / ((f['cpu_us_per_period'] + cores_us) * res['rate'])
        s += (f"\nbound of a composed graph: rclpy floor "
              f"({'intra-process' if f.get('intra_process') else 'over DDS'}) "
              f"{f['cpu_us_per_period']:.0f} + cores "
              f"{cores_us:.0f} CPU us per period = {bound:.1f}x real time per CPU s "
              f"(the {TARGET_COMPOSED_RTF:g}x target needs "
              f"{1e6 / (TARGET_COMPOSED_RTF * res['rate']):.0f} us per period)")
    return s


# ------------------------------------------------------------------------------------- soak
def run_soak(domain: int | None = None, duration: float = SOAK_DURATION, period: float = 5.0,
             lockstep: bool = False, progress=print) -> dict:
    """One real-time (or lockstep) run of ``duration`` sim seconds, memory per process."""
    from bb_bringup.bench import soak
    with common.Domain(domain) as dom:
        return soak.run(dom.domain_id, duration=duration, period=period,
                        warmup=min(20.0, 0.2 * duration), lockstep=lockstep,
                        progress=progress)


# ---------------------------------------------------------------------------------- discovery
def run_discovery(domain: int | None = None, tries: int | None = None, quick: bool = False,
                  progress=print) -> dict:
    """Fresh participants against the five nodes: baseline and profile, idle and busy."""
    from bb_bringup.bench import discovery
    tries = tries or (2 if quick else discovery.TRIES)
    return discovery.run(tries=tries, domain=domain, progress=progress)


# ------------------------------------------------------------------------------ the rest
def run_cost(quick: bool = False, progress=print) -> dict:
    from bb_bringup.bench import cost
    progress('cost: timing every core ...')
    return cost.run(number=200 if quick else 5000, repeat=3 if quick else 9,
                    progress=progress)


def run_estimation(quick: bool = False, progress=print) -> dict:
    from bb_bringup.bench import estimation
    if quick:
        return estimation.run(rig_duration=2.0, balance_duration=1.5, seeds=(0,),
                              sweep_walks=(estimation.REPORT_DRIFT_WALK,), sweep_seeds=(0,),
                              targets=dict(seeds=(0,), default_duration=1.5,
                                           balance_duration=1.5, heights=(0.15,),
                                           height_duration=1.5),
                              progress=progress)
    return estimation.run(targets={}, progress=progress)


def run_control(quick: bool = False, progress=print) -> dict:
    from bb_bringup.bench import control
    if quick:
        return control.run(quick=True, controllers=('lqr',), estimators=('kalman',),
                           drive_train_duration=1.5, progress=progress)
    return control.run(progress=progress)


def run_live(domain: int | None, runs: int, seconds: float, progress=print,
             loads=(0, 1)) -> dict:
    from bb_bringup.bench import live
    with common.Domain(domain) as dom:
        counts = live.run_counts(dom.domain_id, runs, progress, loads)
        cli = live.run_cli(dom.domain_id, seconds, progress)
    return {'counts': {f'{k} {load}': v for (k, load), v in counts.items()}, 'cli': cli,
            'report': live.report(counts, cli)}


def run_sweep(quick: bool = False, progress=print) -> dict:
    from bb_bringup.bench import sweep
    return sweep.run(quick=quick, progress=progress)


def run_gym(quick: bool = False, progress=print) -> dict:
    from bb_bringup.bench import gymenv
    return gymenv.run(quick=quick, progress=progress)


def run(commands=COMMANDS, quick: bool = False, domain: int | None = None, rates=RATES,
        seconds: float | None = None, executor: str = EXECUTOR, progress=print,
        runs: int = LIVE_RUNS, duration: float | None = None,
        tries: int | None = None, loads=(0, 1), lockstep: bool = False) -> dict:
    """Run the chosen benchmarks; returns ``{'machine': ..., name: figures, 'errors': ...}``."""
    from bb_bringup.bench import control, cost, discovery, estimation
    results = {'machine': common.machine(), 'errors': {}}
    reports = {}
    for name in commands:
        t0 = time.monotonic()
        try:
            if name == 'latency':
                r = run_latency(domain, rates, seconds or (2.0 if quick else LATENCY_SECONDS),
                                executor, warmup=0.3 if quick else 1.0, progress=progress)
                reports[name] = report_latency(r)
            elif name == 'simspeed':
                r = run_simspeed(domain, seconds or (1.0 if quick else SIMSPEED_SECONDS),
                                 executor=executor, progress=progress)
                reports[name] = report_simspeed(r)
            elif name == 'cost':
                r = run_cost(quick, progress)
                reports[name] = cost.report(r)
            elif name == 'estimation':
                r = run_estimation(quick, progress)
                reports[name] = estimation.report(r)
            elif name == 'control':
                r = run_control(quick, progress)
                reports[name] = control.report(r)
            elif name == 'margin':
                from bb_bringup.bench import margin
                r = margin.run(quick, progress)
                reports[name] = margin.report(r)
            elif name == 'live':
                r = run_live(domain, runs, seconds or (5.0 if quick else LIVE_CLI_SECONDS),
                             progress, loads)
                reports[name] = r.pop('report')
            elif name == 'soak':
                from bb_bringup.bench import soak
                r = run_soak(domain, duration or (10.0 if quick else SOAK_DURATION),
                             lockstep=lockstep, progress=progress)
                reports[name] = soak.report(r)
            elif name == 'discovery':
                r = run_discovery(domain, tries, quick, progress)
                reports[name] = discovery.report(r)
            elif name == 'sweep':
                from bb_bringup.bench import sweep
                r = run_sweep(quick, progress)
                reports[name] = sweep.report(r)
            elif name == 'gym':
                from bb_bringup.bench import gymenv
                r = run_gym(quick, progress)
                reports[name] = gymenv.report(r)
            else:
                raise ValueError(f'unknown benchmark {name!r}: one of '
                                 f'{COMMANDS + EXTRA_COMMANDS}')
            r['wall_s'] = time.monotonic() - t0
            results[name] = r
        except Exception as exc:  # noqa: BLE001 - report and go on with the others
            results['errors'][name] = f'{exc!r}\n{traceback.format_exc()}'
            reports[name] = f'FAILED: {exc!r}'
    results['reports'] = reports
    return results


def _jsonable(x):
    if isinstance(x, dict):
        return {(', '.join(str(e) for e in k) if isinstance(k, tuple) else str(k)): _jsonable(v)
                for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if hasattr(x, 'item'):
        return x.item()
    return x


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='See docs/benchmarks.md for the figures and methods.')
    p.add_argument('command', choices=COMMANDS + EXTRA_COMMANDS + ('all',),
                   help='which benchmark (all: every one but soak and live)')
    p.add_argument('--runs', type=int, default=LIVE_RUNS,
                   help=f'live: runs of each kind and load (default {LIVE_RUNS})')
    p.add_argument('--loads', type=int, nargs='+', choices=(0, 1), default=[0, 1],
                   help='live: 0 idle, 1 one core kept busy (default both)')
    p.add_argument('--quick', action='store_true', help='tiny budget (seconds), rough figures')
    p.add_argument('--domain', type=int, default=None,
                   help='ROS_DOMAIN_ID for graph benchmarks (default: a free one, leased)')
    p.add_argument('--rates', type=float, nargs='+', default=list(RATES),
                   help=f'latency: sensor rates, Hz (default {" ".join(f"{r:g}" for r in RATES)})')
    p.add_argument('--seconds', type=float, default=None,
                   help=f'latency: measured seconds per variant (default {LATENCY_SECONDS:g}); '
                        f'simspeed: sim seconds (default {SIMSPEED_SECONDS:g})')
    p.add_argument('--executor', choices=('events', 'single'), default=EXECUTOR,
                   help=f'executor of every node and relay (BB_EXECUTOR; default {EXECUTOR})')
    p.add_argument('--duration', type=float, default=None,
                   help=f'soak: sim seconds of the run (default {SOAK_DURATION:g})')
    p.add_argument('--lockstep', action='store_true',
                   help='soak: the run in lockstep (memory figures without real-time falls)')
    p.add_argument('--tries', type=int, default=None,
                   help='discovery: fresh participants per configuration and load '
                        '(default 50; --quick 2)')
    p.add_argument('--json', metavar='FILE', help='write every figure as JSON')
    a = p.parse_args(argv)
    commands = COMMANDS if a.command == 'all' else (a.command,)
    m = common.machine()
    print(f'machine: {common.format_machine(m)}')
    if a.tries is not None and a.tries < 1:
        p.error('--tries must be at least 1')
    res = run(commands, a.quick, a.domain, a.rates, a.seconds, a.executor, runs=a.runs,
              duration=a.duration, tries=a.tries, loads=tuple(a.loads), lockstep=a.lockstep)
    print()
    for name in commands:
        print(f'== {name} ' + '=' * (70 - len(name)))
        print(res['reports'][name])
        print()
    m = common.machine()
    print(f'load average at the end: {m["loadavg"]}')
    for name, err in res['errors'].items():
        print(f'\n{name} failed:\n{err}', file=sys.stderr)
    if a.json:
        with open(a.json, 'w', encoding='utf-8') as f:
            json.dump(_jsonable({k: v for k, v in res.items()}), f, indent=1)
    return 1 if res['errors'] else 0


if __name__ == '__main__':
    sys.exit(main())
