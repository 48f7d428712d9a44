#!/usr/bin/env python3
"""Run the estimator and the controller on the real robot, after a pre-flight check.

    scripts/robot.py --preflight-only                 # check the robot, start nothing
    scripts/robot.py --record out/robot.mcap          # balance until Ctrl-C
    scripts/robot.py --duration 30 --plot out/robot.png

First the pre-flight check (bb_hardware.preflight, with the hardware nodes' parameters as they
will start: hardware.yaml, then --params-file, then --param): the I2C bus and the MPU-6050's
WHO_AM_I, every motor and encoder pin free, and the robot still (hold it upright on its stand:
the estimator calibrates the gyro bias from its first still samples). Any refusal ends the run
before a node starts, exit status 6, with what was wrong.

Then the nodes, each its own process as ``ros2 run`` would start it, on the system clock: the
motor driver (pins at zero first), ``mpu6050_node``, ``encoder_gpio_node``, the estimator and
the controller of a simulated run, unchanged. The controller arms ``arm_delay`` after it is
ready (the progress line says ``ARMED: let go``); let go then. The launcher's node records every
topic (--record), shows the progress line (time, estimated tilt, mode, armed), and ends the run
at --duration, on Ctrl-C, or FALL_GRACE s after the estimated tilt passed --fall-angle (the
controller has cut the motors by then). Every end brings the motors to zero: a zero on
/wheel_pwm, the controller stopped, the zero again, then the motor driver, which sets its pins
to zero as it stops. A short summary ends every run.

Exit status: 0 ran until --duration or Ctrl-C and did not fall; 1 fell; 2 bad options; 3 a
node failed; 6 the pre-flight check refused; 143 stopped by SIGTERM.
The supervision pieces are the simulation launcher's (scripts/balance.py, ros2_ws/src/bb_bringup/bb_bringup/launcher).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field

from bb_bringup.launcher import balance
from bb_bringup.launcher import hardware as hardware_mod
from bb_bringup.launcher import summary as summary_mod
from bb_bringup.launcher.processes import NodeGraph, NodeSpec, find_executable
from bb_bringup.launcher.terminal import Progress, StopFlag, catch_signals

DURATION = 0.0               # s: 0 = until Ctrl-C
FALL_ANGLE = balance.FALL_ANGLE
FALL_GRACE = balance.FALL_GRACE   # s wall recorded after a fall before the run ends
STARTUP_TIMEOUT = balance.STARTUP_TIMEOUT
CONTROLLER_STATUS = balance.CONTROLLER_STATUS
NODE_NAMES = ('imu', 'encoders', 'motor_driver', 'tilt_estimator', 'balance_controller')

EXIT_OK, EXIT_FELL, EXIT_USAGE, EXIT_NODE_FAILED = 0, 1, 2, 3
EXIT_PREFLIGHT = 6
EXIT_SIGTERM = balance.EXIT_SIGTERM


class UsageError(balance.UsageError):
    """An option value that makes no sense (exit status 2)."""


@dataclass
class Options:
    """Every option of a robot run (the keyword arguments of :func:`run`)."""
    controller: str = balance.CONTROLLER
    estimator: str = balance.ESTIMATOR
    duration: float = DURATION
    fall_angle: float = FALL_ANGLE
    record: str | None = None
    plot: str | None = None
    summary_json: str | None = None
    domain_id: int | None = None
    params: dict = field(default_factory=dict)          # extra {node: {param: value}}
    param_overrides: list = field(default_factory=list)  # ['NODE:NAME:=VALUE']
    params_files: list = field(default_factory=list)
    preflight_only: bool = False
    progress: bool | None = None
    log_dir: str | None = None
    quiet: bool = False
    # the devices the pre-flight check opens (tests: the emulated chip and mock pins)
    bus_opener: object = None
    pin_factory: object = None
    preflight_sleep: object = None

    def validate(self) -> 'Options':
        if self.controller not in balance.CONTROLLERS:
            raise UsageError(f'controller must be one of {sorted(balance.CONTROLLERS)}')
        if self.estimator not in balance.ESTIMATORS:
            raise UsageError(f'estimator must be one of {sorted(balance.ESTIMATORS)}')
        self.duration = balance._check_finite('duration', self.duration, 0.0)
        self.fall_angle = balance._check_finite('fall_angle', self.fall_angle, 0.01, math.pi)
        if self.domain_id is not None and not 0 <= int(self.domain_id) <= 232:
            raise UsageError(f'domain_id must be in [0, 232], got {self.domain_id}')
        self.params = {node: dict(v) for node, v in (self.params or {}).items()}
        for text in self.param_overrides:
            head, sep, value_text = text.partition(':=')
            node, _, name = head.partition(':')
            if not sep or not name or node not in NODE_NAMES:
                raise UsageError(f'--param {text!r}: expected NODE:NAME:=VALUE, NODE one of '
                                 f'{list(NODE_NAMES)}')
            import yaml
            self.params.setdefault(node, {})[name] = yaml.safe_load(value_text)
        self.param_overrides = []
        self.params_files = [os.path.abspath(f) for f in self.params_files]
        for path in self.params_files:
            balance.check_params_file(path)
        if self.record:
            from bb_bringup.launcher.recorder import refusal
            reason = refusal(self.record)
            if reason:
                raise UsageError(f'--record: {reason}')
        for node, values in self.params.items():
            if node == 'balance_controller' and 'fall_angle' in values:
                raise UsageError('balance_controller fall_angle is set by --fall-angle')
            if values.get('device', 'i2c' if node == 'imu' else 'gpio') not in ('i2c', 'gpio'):
                raise UsageError(f'{node}: device {values["device"]!r}: a real robot has real '
                                 f'devices (emulated runs: balance.py --hardware emulated)')
        return self


@dataclass
class RunResult(balance.RunResult):
    preflight: list = field(default_factory=list)   # the check's report lines


# -- the pre-flight check -------------------------------------------------------------------
def run_preflight(opts: Options):
    """The check with the nodes' parameters as they will start: (report, hardware params)."""
    from bb_hardware.gpio import make_factory
    from bb_hardware.mpu6050_driver import DeviceError, open_bus
    from bb_hardware.preflight import Check, PreflightReport, preflight
    params = hardware_mod.node_parameters(opts.params_files, opts.params)
    try:
        cfg = hardware_mod.preflight_config(params)
        factory = (opts.pin_factory if opts.pin_factory is not None else
                   make_factory(str(params['motor_driver'].get('pin_factory', ''))))
    except (ValueError, TypeError, DeviceError) as exc:
        return PreflightReport([Check('config', False, str(exc))]), params
    kw = {'sleep': opts.preflight_sleep} if opts.preflight_sleep is not None else {}
    try:
        return preflight(cfg, bus_opener=opts.bus_opener or open_bus, pin_factory=factory,
                         **kw), params
    finally:   # our own factory (gpiochip handles) closed: the nodes open theirs
        if opts.pin_factory is None and factory is not None:
            factory.close()


# -- the run --------------------------------------------------------------------------------
def run(**options) -> RunResult:
    """Check the robot, then (unless ``preflight_only``) run it; never raises for a failed
    check or run, only for bad options (:class:`UsageError`)."""
    opts = Options(**options).validate()
    report, _ = run_preflight(opts)
    lines = ['pre-flight check:', *report.lines()]
    if not opts.quiet:
        print('\n'.join(lines), flush=True)
    if not report.ok:
        text = (f'robot.py: the pre-flight check refused: {"; ".join(report.problems)}\n'
                f'  no node was started (exit status {EXIT_PREFLIGHT})')
        if not opts.quiet:
            print(text, file=sys.stderr, flush=True)
        return RunResult(EXIT_PREFLIGHT, 'preflight', {'preflight': report.problems},
                         text, preflight=lines)
    if opts.preflight_only:
        return RunResult(EXIT_OK, 'preflight_only', {}, 'pre-flight check passed',
                         preflight=lines)
    domain_id = balance.choose_domain(opts)
    with balance._environ(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                          FASTDDS_BUILTIN_TRANSPORTS=balance.FASTDDS_TRANSPORTS):
        result = _RobotRun(opts, domain_id).run()
    result.preflight = lines
    return result


class _RobotRun:
    """One robot run: nodes, supervision, teardown, figures (the launcher's pieces)."""

    def __init__(self, opts: Options, domain_id: int):
        self.opts, self.domain_id = opts, domain_id
        self.own_log_dir = opts.log_dir is None
        self.log_dir = opts.log_dir or tempfile.mkdtemp(prefix='balancebot-robot-')
        os.makedirs(self.log_dir, exist_ok=True)
        from bb_bringup.launcher.recorder import bag_location
        # --record as balance.py's: out/robot.mcap is the bag folder out/robot/
        self.record = opts.record or (os.path.join(self.log_dir, 'robot.mcap')
                                      if opts.plot else None)
        self.recording = bag_location(self.record)[0] if self.record else None
        for path in (self.recording, opts.plot, opts.summary_json):
            if path and os.path.dirname(os.path.abspath(path)):
                os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.flag = StopFlag()
        self.failures, self.warnings = [], []
        self.ended_by = 'start'
        self.t0 = None
        self.armed_at = self.fell_at = None
        show = opts.progress if opts.progress is not None else sys.stdout.isatty()
        self.progress = Progress(show and not opts.quiet, opts.duration or math.inf)

    def specs(self, params_file: str) -> list[NodeSpec]:
        base = ['--params-file', balance.robot_yaml(),
                '--params-file', hardware_mod.hardware_config_path(),
                '--params-file', params_file,
                *[a for f in self.opts.params_files for a in ('--params-file', f)]]
        table = hardware_mod.robot_node_table(balance.ESTIMATORS[self.opts.estimator],
                                              balance.CONTROLLERS[self.opts.controller])
        return [NodeSpec(name, [find_executable(pkg, exe), '--ros-args', *base])
                for name, (pkg, exe) in table]

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.monitor.sim_time = time.time()   # the robot's clock: the system clock
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def run(self) -> RunResult:
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.parameter import Parameter
        from rclpy.signals import SignalHandlerOptions

        from bb_bringup.launcher.monitor import Monitor
        from bb_bringup.launcher.recorder import open_bag
        opts = self.opts
        params = {node: dict(v) for node, v in opts.params.items()}
        params.setdefault('balance_controller', {})['fall_angle'] = float(opts.fall_angle)
        with contextlib.ExitStack() as stack:
            stack.enter_context(catch_signals(self.flag))
            recorder = stack.enter_context(open_bag(self.record)) if self.record else None
            ctx = Context()
            rclpy.init(context=ctx, domain_id=self.domain_id,
                       signal_handler_options=SignalHandlerOptions.NO)
            stack.callback(ctx.try_shutdown)
            self.monitor = Monitor(ctx, recorder, node_name='robot_launcher')
            self.monitor.node.set_parameters([Parameter('use_sim_time', value=False)])
            stack.callback(self.monitor.close)
            self.executor = EventsExecutor(context=ctx)
            self.executor.add_node(self.monitor.node)
            stack.callback(self.executor.shutdown)
            stack.callback(self.progress.close)
            self.graph = stack.enter_context(NodeGraph(
                balance.graph_environment(self.domain_id), self.log_dir))
            try:
                specs = self.specs(balance.write_params_file(params, self.log_dir))
                for spec in specs:
                    self.graph.start(spec)
            except (FileNotFoundError, OSError) as exc:
                self.failures.append({'node': 'launcher', 'exit_code': None,
                                      'reason': str(exc), 'log_tail': ''})
                self.ended_by = 'node_failed'
            if self.ended_by == 'start':
                self.ended_by = self.wait_for_nodes()
            if self.ended_by == 'running':
                self.supervise()
            self.teardown()
        return self.finish()

    def check_dead(self) -> bool:
        for p in self.graph.unexpected_exits():
            if not any(f['node'] == p.name for f in self.failures):
                self.failures.append({'node': p.name, 'exit_code': p.poll(),
                                      'reason': f'exited with status {p.poll()}',
                                      'log_tail': p.log_tail()})
        return bool(self.failures)

    def wait_for_nodes(self) -> str:
        deadline = time.monotonic() + STARTUP_TIMEOUT
        wanted = set(NODE_NAMES)
        while self.flag.signum is None:
            self.spin(0.05)
            if self.check_dead():
                return 'node_failed'
            names = set(self.monitor.node.get_node_names())
            if wanted <= names:
                self.t0 = time.time()
                return 'running'
            if time.monotonic() > deadline:
                self.failures.append(balance.missing_nodes_failure(wanted - names))
                return 'node_failed'
        return 'interrupted'

    def supervise(self) -> None:
        opts, monitor = self.opts, self.monitor
        last_discovery = 0.0
        scanned = 0
        while True:
            self.spin(0.05)
            now = time.time()
            t = now - self.t0
            if self.flag.signum is not None:
                self.ended_by = 'interrupted'
                break
            if self.check_dead():
                self.ended_by = 'node_failed'
                break
            if time.monotonic() - last_discovery > balance.DISCOVERY_PERIOD:
                monitor.discover()
                if monitor.recorder is not None:
                    monitor.recorder.maybe_flush()
                last_discovery = time.monotonic()
            status = monitor.series.status.get(CONTROLLER_STATUS, {})
            if self.armed_at is None and status.get('data.armed'):
                self.armed_at = t
            est = monitor.series.est_tilt
            while self.armed_at is not None and scanned < len(est) and self.fell_at is None:
                ts, th = est[scanned]
                if ts - self.t0 >= self.armed_at and abs(th) >= opts.fall_angle:
                    self.fell_at = ts - self.t0
                scanned += 1
            if self.fell_at is not None and t >= self.fell_at + FALL_GRACE:
                self.ended_by = 'fell'
                break
            if opts.duration and t >= opts.duration:
                self.ended_by = 'duration'
                break
            held = ('ARMED: let go' if status.get('data.armed') else
                    'held: not armed yet (keep it still and upright)')
            self.progress.update(t, est[-1][1] if est else None,
                                 status.get('data.mode', opts.controller), held=held)

    def teardown(self) -> None:
        """Motors to zero: zero on /wheel_pwm, the controller stopped, zero again, the rest
        (the motor driver sets its pins to zero as it stops)."""
        if getattr(self, 'graph', None) is None:
            return
        self.monitor.publish_zero()
        self.spin(0.05)
        self.graph.stop_all(first=('balance_controller',),
                            between=lambda: (self.monitor.publish_zero(), self.spin(0.1)))
        self.spin(0.05)
        self.check_dead()

    def figures(self) -> dict:
        """summary.compute over the estimated tilt (a real robot has no true tilt), times
        from the start of the run."""
        from bb_bringup.launcher.monitor import Series
        opts, monitor = self.opts, self.monitor
        t0 = self.t0 or time.time()
        shifted = Series()
        for ts, th in monitor.series.est_tilt:
            shifted.true_tilt.append((ts - t0, th))
        for ts, left, right in monitor.series.pwm:
            shifted.pwm.append((ts - t0, left, right))
        elapsed = max(0.0, (shifted.true_tilt[-1][0] if shifted.true_tilt else 0.0))
        figures = summary_mod.compute(
            shifted, duration=opts.duration or elapsed,
            release_time=math.inf if self.armed_at is None else self.armed_at,
            fall_angle=opts.fall_angle, sim_time=elapsed)
        figures['estimates'] = len(monitor.series.est_tilt)
        if self.ended_by == 'interrupted' and self.flag.signum == signal.SIGINT:
            self.ended_by = 'ctrl-c'   # the normal end of an open-ended run
        figures.update(balance._status_figures(monitor))
        figures.update({'controller': opts.controller, 'estimator': opts.estimator,
                        'armed_at': self.armed_at, 'fell_at': self.fell_at,
                        'ended_by': self.ended_by, 'failures': self.failures,
                        'warnings': self.warnings, 'domain_id': self.domain_id,
                        'message_counts': dict(monitor.counts), 'recording': self.recording})
        figures['stayed_up'] = self.fell_at is None and self.armed_at is not None
        figures['exit_code'] = (EXIT_SIGTERM if self.ended_by == 'interrupted' else
                                EXIT_NODE_FAILED if self.failures else
                                EXIT_FELL if self.fell_at is not None else EXIT_OK)
        if self.armed_at is None and not self.failures:
            self.warnings.append('the controller never armed (see its log: it waits for fresh '
                                 'estimates and joint states)')
        return figures

    def finish(self) -> RunResult:
        opts = self.opts
        figures = self.figures()
        plot = None
        if opts.plot and self.recording and os.path.isdir(self.recording):
            try:
                from bb_bringup.launcher import plot as plot_mod
                plot_mod.run(self.recording, opts.plot, title='robot: '
                             f'{opts.controller} + {opts.estimator} (estimated tilt)')
                plot = opts.plot
            except Exception as exc:  # noqa: BLE001 - a failed plot must not hide the result
                self.warnings.append(f'plot: {exc}')
        figures['plot'] = plot
        figures['log_dir'] = self.log_dir
        text = format_summary(figures)
        if opts.summary_json:
            with open(opts.summary_json, 'w', encoding='utf-8') as f:
                json.dump(figures, f, indent=2, default=str)
        if not opts.quiet:
            print(text, flush=True)
        return RunResult(exit_code=figures['exit_code'], ended_by=self.ended_by,
                         figures=figures, summary=text, recording=self.recording, plot=plot,
                         log_dir=self.log_dir, failures=self.failures,
                         series=self.monitor.series)


def format_summary(f: dict) -> str:
    """The robot's summary: as the simulation's, on the estimated tilt."""
    fmt = summary_mod._fmt
    verdict = (f"FELL at t = {fmt(f['fell_at'], ' s')}" if f.get('fell_at') is not None else
               f"STAYED UP for {fmt(f.get('sim_time'), ' s')}" if f.get('stayed_up') else
               'NOT ARMED')
    lines = [f"balancebot robot: {f['controller']} + {f['estimator']}",
             f"  result          {verdict}; ended by {f['ended_by']}, exit status "
             f"{f['exit_code']}",
             f"  armed at        {fmt(f.get('armed_at'), ' s')}",
             f"  estimated tilt  RMS {fmt(f.get('rms_tilt_deg'), ' deg')}, peak "
             f"{fmt(f.get('peak_tilt_deg'), ' deg')} ({f.get('estimates', 0)} estimates)",
             f"  peak duty       {fmt(f.get('peak_duty'), '', 3)}",
             f"  bad input       {summary_mod.bad_input_text(f)}"]
    for fail in f.get('failures', []):
        lines.append(f"  NODE FAILED     {fail['node']}: {fail['reason']}")
        for line in fail.get('log_tail', '').rstrip().splitlines()[-8:]:
            lines.append(f'      | {line}')
    for w in f.get('warnings', []):
        lines.append(f'  warning         {w}')
    for key, label in (('recording', 'recording'), ('plot', 'plot'), ('log_dir', 'node logs')):
        if f.get(key):
            lines.append(f'  {label:<15} {f[key]}')
    return '\n'.join(lines)


# -- command line ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description='Balance the real robot: pre-flight check, then the hardware nodes, the '
                    'estimator and the controller (docs/hardware.md).',
        epilog=f'Exit status: 0 ok, 1 fell, 2 bad options, 3 a node failed, {EXIT_PREFLIGHT} '
               'the pre-flight check refused, 143 SIGTERM.')
    p.add_argument('--preflight-only', action='store_true',
                   help='run the pre-flight check only (start no node)')
    p.add_argument('--controller', choices=sorted(balance.CONTROLLERS),
                   default=balance.CONTROLLER, help=f'(default {balance.CONTROLLER})')
    p.add_argument('--estimator', choices=sorted(balance.ESTIMATORS),
                   default=balance.ESTIMATOR, help=f'(default {balance.ESTIMATOR})')
    p.add_argument('--duration', type=float, default=DURATION, metavar='SECONDS',
                   help='stop after this long (default 0: until Ctrl-C)')
    p.add_argument('--fall-angle', type=float, default=FALL_ANGLE, metavar='RAD',
                   help=f'estimated tilt taken as a fall, rad (default {FALL_ANGLE}); the run '
                        f'ends {FALL_GRACE:g} s after it')
    p.add_argument('--record', metavar='FILE.mcap',
                   help='record every topic to a rosbag2 bag folder (MCAP), as balance.py: '
                        'out/robot.mcap writes out/robot/robot.mcap and out/robot/metadata.yaml')
    p.add_argument('--plot', metavar='FILE.png', help='plot the run to a PNG at the end')
    p.add_argument('--summary-json', metavar='FILE', help='write the figures as JSON')
    p.add_argument('--param', dest='param_overrides', action='append', default=[],
                   metavar='NODE:NAME:=VALUE',
                   help=f'a parameter of one node ({", ".join(NODE_NAMES)}), e.g. '
                        'imu:i2c_bus:=3; repeatable')
    p.add_argument('--params-file', dest='params_files', action='append', default=[],
                   metavar='FILE.yaml', help='a ROS 2 parameter file for every node; repeatable')
    p.add_argument('--domain-id', type=int, default=None,
                   help=f'ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else '
                        f'{balance.DEFAULT_DOMAIN_ID})')
    p.add_argument('--progress', action='store_true', default=None,
                   help='show the progress line even when stdout is not a terminal')
    p.add_argument('--log-dir', help='keep the node logs and parameter file here')
    return p


def without_hardware_option(argv: list[str]) -> list[str]:
    """``balance.py --hardware real ARGS`` -> ARGS (how balance.py hands a real robot over)."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
        elif a == '--hardware':
            skip = True
        elif not a.startswith('--hardware='):
            out.append(a)
    return out


def main(argv=None) -> int:
    options = vars(build_parser().parse_args(argv))
    try:
        return run(**options).exit_code
    except balance.UsageError as exc:
        print(f'robot.py: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:   # a second Ctrl-C while stopping
        return balance.EXIT_SIGINT


if __name__ == '__main__':
    sys.exit(main())
