#!/usr/bin/env python3
"""Run the balancebot node graph: simulator, IMU, encoders, an estimator and a controller.

    scripts/balance.py --lockstep --duration 10 --record out/run.mcap --plot out/run.png

Each node is its own process, started exactly as ``ros2 run <pkg> <exe>`` would start it, with
the robot's ``robot.yaml`` and one parameter file written for the run. The launcher itself runs a
small rclpy node that hears the whole graph: it records it (``--record``), shows progress,
performs scheduled controller switches, and ends the run when sim time reaches ``--duration``.
A short summary ends every run; ``--summary-json`` writes the same figures for programs.

Exit status: 0 the run did what was asked and the robot stayed up; 1 the robot fell (with
``--auto-reset``: at least once, whatever came after the resets); 2 bad
options; 3 a node failed (died or refused to start; the summary says which and why);
4 the graph stalled (sim time stopped advancing); 5 a requested switch/push/kill failed;
130/143 interrupted by SIGINT/SIGTERM.

Tests call :func:`run` (the same function ``main()`` calls) and read the figures it returns.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field

from bb_bringup.launcher import hardware as hardware_mod
from bb_bringup.launcher import summary as summary_mod
from bb_bringup.launcher.processes import NodeGraph, NodeSpec, find_executable
from bb_bringup.launcher.terminal import Progress, StopFlag, catch_signals

NODE_TOPICS = {'/imu/data_raw': 1, '/joint_states': 1, '/tilt': 1, '/imu/data': 1,
               '/wheel_pwm': 2}   # publishers the monitor must be matched with (own pwm too)

# Defaults (reused in --help).
CONTROLLER = 'lqr'
ESTIMATOR = 'kalman'
CONTROLLERS = {'lqr': ('bb_control', 'lqr_node'), 'pid': ('bb_control', 'pid_node')}
ESTIMATORS = {'kalman': ('bb_kalman', 'kalman_node'),
              'complementary': ('bb_kalman', 'complementary_node'),
              'model': ('bb_kalman', 'model_kalman_node')}
INITIAL_TILT = 0.15          # rad
DURATION = 10.0              # s of sim time
SEED = 0
RATE_FACTOR = 1.0            # real-time mode: sim time per wall time
# Fast DDS transports of the graph (unless FASTDDS_BUILTIN_TRANSPORTS is set): UDP on loopback.
# With the default shared-memory transport, 2 runs in 12 here had the launcher matched with a
# publisher yet receiving nothing from it for the whole run; 0 in 7 with UDPv4 (docs/launcher.md).
FASTDDS_TRANSPORTS = 'UDPv4'
DEFAULT_DOMAIN_ID = 77       # when neither --domain-id nor ROS_DOMAIN_ID is given
RELEASE_TIME = 0.3           # s, the sim's default: held still at initial_tilt until then
FALL_ANGLE = 0.785           # rad, the controller's default: beyond this the robot has fallen
FALL_GRACE = 0.5             # s of sim time recorded after a fall before the run ends
STALL_TIMEOUT = 30.0         # s wall time without sim time advancing -> the graph stalled
STARTUP_TIMEOUT = 60.0       # s wall time for the nodes to appear in the graph
LATE_SAMPLE = 0.05           # s: the first /sim sample heard later than this is reported
START_GATE_TIMEOUT = 20.0    # s wall: the sim's lockstep_timeout until the launcher starts it
# lockstep: the sim publishes its first sample only once these nodes are in the graph (the
# launcher's monitor included, so that the recording and the figures start at the first sample)
STARTUP_NODES = ('imu', 'encoders', 'tilt_estimator', 'balance_controller', 'balance_launcher')
GATE_SETTLE = 1.0            # s wall for the other nodes to match the sim, after the launcher
LOCKSTEP_TIMEOUT = 1.0       # s wall: the sim's lockstep_timeout once running (its default)
# s wall: in lockstep the joint state of an estimate's stamp always comes (the sim waits), so the
# controller waits for it this long, not its live 20 ms, which a loaded machine exceeds: an
# answer computed with another sample's joint state parts two same-seed runs. Below
# LOCKSTEP_TIMEOUT, so a joint state really lost is still answered before the sim steps on.
# The model filter's IMU samples wait as long for their joint state (its joint_state_wait; live
# they do not wait at all).
LOCKSTEP_PENDING_TIMEOUT = 0.5
MATCH_TIMEOUT = 20.0         # s wall time for DDS to match the launcher with the nodes
PUSH_HEIGHT = 0.15          # m above the axle, where a push hits the body (the sim's default)
SIM_DURATION_MARGIN = 0.0    # s: the sim's own `duration` is the run's plus this
DISCOVERY_PERIOD = 0.5       # s wall time between looks for new topics (status topics)
# The sim ending by itself is the end of the run only if it got there: its last /clock within
# this of the duration (waited for up to SIM_END_WAIT s wall); earlier, it is a node failure.
SIM_END_TOLERANCE = 0.05     # s of sim time
SIM_END_WAIT = 2.0           # s wall
#: Samples of each kind the launcher keeps for RunResult.series (60 s at 200 Hz; the figures
#: are computed as the samples come, whatever the run's length): memory stays flat.
SERIES_WINDOW = 12000
SOLE_SENDER_WAIT = 1.0       # s wall, teardown: for the stopped controller to leave /wheel_pwm

EXIT_OK, EXIT_FELL, EXIT_USAGE, EXIT_NODE_FAILED, EXIT_STALLED, EXIT_NOT_DONE = 0, 1, 2, 3, 4, 5
EXIT_SIGINT, EXIT_SIGTERM = 130, 143

CONTROLLER_STATUS = '/balance_controller/status'
SIM_STATUS = '/sim/status'
SIM_STATUS_PERIOD = 0.1      # s of sim time between /sim/status (its counters feed the summary)
FOXGLOVE_PORT = 8765               # --foxglove without a port
FOXGLOVE_ADDRESS = '127.0.0.1'
NODE_NAMES = ('sim', 'imu', 'encoders', 'tilt_estimator', 'balance_controller')
CONTAINER = 'container'      # --composed: the one process of every node (bb_bringup.container)
CONTAINER_FAILURE = 'container_failure.json'   # in the log folder: the node that failed


@dataclass
class RunResult:
    """What a run did: ``exit_code`` (see module docstring), why it ended, and its figures."""
    exit_code: int
    ended_by: str
    figures: dict
    summary: str
    recording: str | None = None
    plot: str | None = None
    log_dir: str | None = None
    failures: list = field(default_factory=list)
    series: object = None    # bb_bringup.launcher.monitor.Series: the newest SERIES_WINDOW samples

    @property
    def ok(self) -> bool:
        return self.exit_code == EXIT_OK


class UsageError(ValueError):
    """An option value that makes no sense (exit status 2)."""


def missing_nodes_failure(missing) -> dict:
    """The failure record of nodes that did not appear in the graph within STARTUP_TIMEOUT."""
    return {'node': ', '.join(sorted(missing)), 'exit_code': None, 'log_tail': '',
            'reason': f'not in the graph after {STARTUP_TIMEOUT:.0f} s'}


def _signal_name(signum: int) -> str:
    """``SIGKILL`` for 9; ``signal N`` for a number Python has no name for."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f'signal {signum}'


def parse_push(text: str) -> tuple[float, float, float]:
    """``TIME:IMPULSE[:HEIGHT]`` -> (s, N s, m)."""
    parts = text.split(':')
    if len(parts) not in (2, 3):
        raise UsageError(f'--push {text!r}: expected TIME:IMPULSE[:HEIGHT]')
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise UsageError(f'--push {text!r}: TIME, IMPULSE and HEIGHT must be numbers') from None
    if len(values) == 2:
        values.append(PUSH_HEIGHT)
    return tuple(values)


def parse_switch(text: str) -> tuple[float, str]:
    """``TIME:MODE`` -> (s, mode)."""
    time_text, _, mode = text.partition(':')
    try:
        t = float(time_text)
    except ValueError:
        raise UsageError(f'--switch {text!r}: expected TIME:MODE (TIME in s)') from None
    if mode not in CONTROLLERS:
        raise UsageError(f'--switch {text!r}: MODE must be one of {sorted(CONTROLLERS)}')
    return t, mode


def parse_kill(text: str) -> tuple[float, str]:
    """``TIME:NODE`` -> (s, node name)."""
    time_text, _, name = text.partition(':')
    try:
        t = float(time_text)
    except ValueError:
        raise UsageError(f'--kill {text!r}: expected TIME:NODE') from None
    if name not in NODE_NAMES:
        raise UsageError(f'--kill {text!r}: NODE must be one of {list(NODE_NAMES)}')
    return t, name


def parse_param(text: str) -> tuple[str, str, object]:
    """``NODE:NAME:=VALUE`` -> (node, parameter name, value).

    The value is read as YAML, like ``ros2 run ... -p NAME:=VALUE`` does: ``0.01`` is a
    double, ``1`` an integer (so write ``1.0`` for a double parameter), ``[1.0, 2.0]`` an array,
    ``true`` a bool, anything else a string.
    """
    import yaml
    head, sep, value_text = text.partition(':=')
    node, _, name = head.partition(':')
    if not sep or not name or not value_text:
        raise UsageError(f'--param {text!r}: expected NODE:NAME:=VALUE')
    if node not in NODE_NAMES:
        raise UsageError(f'--param {text!r}: NODE must be one of {list(NODE_NAMES)}')
    try:
        value = yaml.safe_load(value_text)
    except yaml.YAMLError:
        value = value_text
    if value is None or isinstance(value, dict):
        raise UsageError(f'--param {text!r}: VALUE must be a number, bool, string or list')
    return node, name, value


#: Parameters the launcher sets from its own options (and uses for its figures): --param and
#: --params-file may not set them, the option must be used.
LAUNCHER_OWNED = {
    'sim': {'initial_tilt': '--initial-tilt', 'lockstep': '--lockstep', 'seed': '--seed',
            'gui': '--gui', 'motor_dead_zone': '--dead-zone', 'gear_backlash': '--backlash',
            'rate_factor': '--rate-factor', 'release_time': 'Options.release_time',
            'duration': '--duration', 'push_time': '--push', 'push_impulse': '--push',
            'push_height': '--push', 'auto_reset': '--auto-reset'},
    'imu': {'seed': '--seed'},
    'balance_controller': {'fall_angle': 'Options.fall_angle', 'arm_time': '--arm-time',
                           'arm_delay': 'Options.release_time'},
}


def _owned(node: str, name: str, where: str) -> None:
    option = LAUNCHER_OWNED.get(node, {}).get(name)
    if option:
        raise UsageError(f'{where}: {node} parameter {name} is set by the launcher; '
                         f'use {option}')


def _flatten(values: dict, prefix: str = '') -> list[str]:
    out = []
    for k, v in values.items():
        out.extend(_flatten(v, f'{prefix}{k}.') if isinstance(v, dict) else [prefix + str(k)])
    return out


def check_params_file(path: str) -> None:
    """Refuse a parameter file that is not one, or that sets what the launcher owns."""
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise UsageError(f'--params-file {path}: {exc}') from None
    if not isinstance(doc, dict) or not all(
            isinstance(sec, dict) and isinstance(sec.get('ros__parameters'), dict)
            for sec in doc.values()):
        raise UsageError(f'--params-file {path}: expected "NODE: {{ros__parameters: ...}}" '
                         f'sections')
    for key, sec in doc.items():
        node = str(key).lstrip('/')
        nodes = list(LAUNCHER_OWNED) if node in ('**', '*') else [node]
        for name in _flatten(sec['ros__parameters']):
            for n in nodes:
                _owned(n, name, f'--params-file {path}')


def _check_finite(name, value, low=None, high=None):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise UsageError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(value) or (low is not None and value < low) or \
            (high is not None and value > high):
        raise UsageError(f'{name} = {value} is outside [{low}, {high}]')
    return value


@dataclass
class Options:
    """Every option of a run (the keyword arguments of :func:`run`)."""
    controller: str = CONTROLLER
    estimator: str = ESTIMATOR
    initial_tilt: float = INITIAL_TILT
    duration: float = DURATION
    lockstep: bool = False
    seed: int = SEED
    record: str | None = None
    plot: str | None = None
    summary_json: str | None = None
    summary_text: str | None = None
    gui: bool = False
    dead_zone: float = 0.0
    backlash: float = 0.0
    pushes: list = field(default_factory=list)     # [(time, impulse, height)] or 'T:I[:H]'
    switches: list = field(default_factory=list)   # [(time, mode)] or 'T:MODE'
    kills: list = field(default_factory=list)      # [(time, node)] or 'T:NODE' (fault injection)
    rate_factor: float = RATE_FACTOR
    domain_id: int | None = None
    release_time: float = RELEASE_TIME
    fall_angle: float = FALL_ANGLE
    arm_time: float = 0.0                           # s: the controller does not arm before
    stop_on_fall: bool = True
    auto_reset: bool = False                        # after a fall: the sim resets, run goes on
    progress: bool | None = None                    # None: only when stdout is a terminal
    log_dir: str | None = None                      # None: a temporary folder, kept on failure
    params: dict = field(default_factory=dict)      # extra {node: {param: value}}
    param_overrides: list = field(default_factory=list)   # ['NODE:NAME:=VALUE'] (--param)
    params_files: list = field(default_factory=list)      # user parameter files, last wins
    stall_timeout: float = STALL_TIMEOUT
    quiet: bool = False                             # no summary printed
    commands: dict | None = None                    # {node: argv} instead of the real nodes
    hardware: str | None = None                     # None (simulated sensors), 'emulated', 'real'
    foxglove: int | None = None                     # live view: Foxglove WebSocket port
    foxglove_address: str = FOXGLOVE_ADDRESS        # ... bound to this address only
    composed: bool = False                          # every node in one process (container)
    components: dict | None = None                  # composed: {node: 'module:attr'} instead

    def validate(self) -> 'Options':
        if self.controller not in CONTROLLERS:
            raise UsageError(f'controller must be one of {sorted(CONTROLLERS)}')
        if self.estimator not in ESTIMATORS:
            raise UsageError(f'estimator must be one of {sorted(ESTIMATORS)}')
        if self.hardware == 'real':
            raise UsageError('a real robot has no simulator: run scripts/robot.py')
        if self.hardware not in (None, *hardware_mod.MODES):
            raise UsageError(f'hardware must be one of {hardware_mod.MODES}')
        self._validate_composed()
        if self.foxglove is not None and not 0 <= int(self.foxglove) <= 65535:
            raise UsageError(f'foxglove port must be in [0, 65535], got {self.foxglove}')
        self.initial_tilt = _check_finite('initial_tilt', self.initial_tilt, -1.5, 1.5)
        self.duration = _check_finite('duration', self.duration, 0.0)
        if self.duration <= 0.0:
            raise UsageError('duration must be > 0 s')
        self.dead_zone = _check_finite('dead_zone', self.dead_zone, 0.0, 1.0)
        self.backlash = _check_finite('backlash', self.backlash, 0.0, 1.0)
        self.rate_factor = _check_finite('rate_factor', self.rate_factor, 1e-3, 1e3)
        self.release_time = _check_finite('release_time', self.release_time, 0.0)
        self.fall_angle = _check_finite('fall_angle', self.fall_angle, 0.01, math.pi)
        self.arm_time = _check_finite('arm_time', self.arm_time, 0.0, 1.0e6)
        if not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f'seed must be a non-negative integer, got {self.seed!r}')
        if self.domain_id is not None and not 0 <= int(self.domain_id) <= 232:
            raise UsageError(f'domain_id must be in [0, 232], got {self.domain_id}')
        self.pushes = sorted(parse_push(p) if isinstance(p, str) else tuple(map(float, p))
                             for p in self.pushes)
        self.switches = sorted(parse_switch(s) if isinstance(s, str) else (float(s[0]), s[1])
                               for s in self.switches)
        self.kills = sorted(parse_kill(k) if isinstance(k, str) else (float(k[0]), k[1])
                            for k in self.kills)
        for t, mode in self.switches:
            if mode not in CONTROLLERS:
                raise UsageError(f'switch mode {mode!r} must be one of {sorted(CONTROLLERS)}')
        for t, name in self.kills:
            if name not in NODE_NAMES:
                raise UsageError(f'kill node {name!r} must be one of {list(NODE_NAMES)}')
        for p in self.pushes:
            if len(p) != 3 or not all(math.isfinite(v) for v in p):
                raise UsageError(f'push {p}: expected (time, impulse, height)')
        self.params = {node: dict(values) for node, values in (self.params or {}).items()}
        for text in self.param_overrides:
            node, name, value = parse_param(text)
            _owned(node, name, f'--param {text!r}')
            self.params.setdefault(node, {})[name] = value
        self.param_overrides = []
        self.params_files = [os.path.abspath(f) for f in self.params_files]
        for path in self.params_files:
            check_params_file(path)
        if self.record:
            from bb_bringup.launcher.recorder import refusal
            reason = refusal(self.record)
            if reason:
                raise UsageError(f'--record: {reason}')
        return self

    def _validate_composed(self) -> None:
        if self.components and not self.composed:
            raise UsageError('components replace nodes of the container: only with composed')
        if not self.composed:
            return
        for what, given in (('--hardware', self.hardware), ('--kill', self.kills),
                            ('commands', self.commands)):
            if given:
                raise UsageError(f'{what} needs one process per node: not with --composed')
        unknown = set(self.components or {}) - set(NODE_NAMES)
        if unknown:
            raise UsageError(f'components: unknown nodes {sorted(unknown)}')


# -- the graph ------------------------------------------------------------------------------
def robot_yaml() -> str:
    """The installed robot.yaml (share/bb_description/config/robot.yaml)."""
    from bb_description.robot_params import default_path
    return default_path()


def run_parameters(opts: Options) -> dict:
    """The run's parameter file content: {node name: {parameter: value}}."""
    sim = {
        'initial_tilt': float(opts.initial_tilt),
        'lockstep': bool(opts.lockstep),
        'seed': int(opts.seed),
        'gui': bool(opts.gui),
        'motor_dead_zone': float(opts.dead_zone),
        'gear_backlash': float(opts.backlash),
        'rate_factor': float(opts.rate_factor),
        'release_time': float(opts.release_time),
        # A backstop: the sim stops itself at the end of the run (after its last sample), so
        # nothing runs on while the launcher tears the graph down.
        'duration': float(opts.duration) + SIM_DURATION_MARGIN,
        'status_period': SIM_STATUS_PERIOD,
    }
    if opts.lockstep:   # the start gate (see run()): the first sample waits for the launcher
        sim['lockstep_timeout'] = START_GATE_TIMEOUT
        sim['startup_nodes'] = ','.join(hardware_mod.startup_nodes(STARTUP_NODES,
                                                                   opts.hardware))
    if opts.auto_reset:   # the sim resets itself auto_reset_delay after a fall (/sim/episode)
        sim['auto_reset'] = True
    if opts.pushes:   # the first push by parameters (exact in sim time), later ones by service
        t, impulse, height = opts.pushes[0]
        sim.update(push_time=float(t), push_impulse=float(impulse), push_height=float(height))
    params = {
        'sim': sim,
        'imu': {'seed': int(opts.seed)},
        # the model filter predicts with the robot's drive train: the sim's, one source
        **({'tilt_estimator': {'motor_dead_zone': float(opts.dead_zone),
                               'gear_backlash': float(opts.backlash)}}
           if opts.estimator == 'model' else {}),
        # the controller arms when the sim lets go: release_time after the graph was ready
        'balance_controller': {'fall_angle': float(opts.fall_angle),
                               'arm_time': float(opts.arm_time),
                               'arm_delay': float(opts.release_time)},
    }
    if opts.lockstep:
        params['balance_controller']['pending_timeout'] = LOCKSTEP_PENDING_TIMEOUT
        if opts.estimator == 'model':   # as on the batch path: every sample with its own
            # joint state, and each command acting from its sample (the sim waits for it)
            params['tilt_estimator'].update(joint_state_wait=LOCKSTEP_PENDING_TIMEOUT,
                                            command_delay=0.0)
    for node, values in hardware_mod.parameters(opts.hardware).items():
        params.setdefault(node, {}).update(values)
    for node, values in (opts.params or {}).items():
        params.setdefault(node, {}).update(values)
    return params


def write_params_file(params: dict, directory: str) -> str:
    import yaml
    path = os.path.join(directory, 'run_params.yaml')
    doc = {node: {'ros__parameters': values} for node, values in params.items() if values}
    with open(path, 'w', encoding='utf-8') as f:
        f.write('# Parameters of one balancebot run, written by scripts/balance.py\n')
        yaml.safe_dump(doc, f, default_flow_style=False, sort_keys=True)
    return path


def node_specs(opts: Options, params_file: str) -> list[NodeSpec]:
    """The five nodes, sim last (it starts stepping only when the others are there)."""
    base = ['--params-file', robot_yaml(), '--params-file', params_file,
            *[a for f in opts.params_files for a in ('--params-file', f)],
            '-p', 'use_sim_time:=true']
    table = [
        ('imu', ('bb_imu', 'imu_node')),
        ('encoders', ('bb_imu', 'encoder_node')),
        ('tilt_estimator', ESTIMATORS[opts.estimator]),
        ('balance_controller', CONTROLLERS[opts.controller]),
        ('sim', ('bb_sim', 'sim_node')),
    ]
    table = hardware_mod.node_table(table, opts.hardware)
    if opts.composed:
        specs = [container_spec(opts, table, base, os.path.dirname(params_file))]
    else:
        specs = _process_specs(opts, table, base)
    if opts.foxglove is not None:   # one more supervised process, started before the sim
        specs.insert(-1, NodeSpec('foxglove_bridge', [
            find_executable('bb_bringup', 'foxglove_bridge'), '--ros-args', *base,
            '-p', f'port:={int(opts.foxglove)}', '-p', f'address:={opts.foxglove_address}']))
    return specs


def container_spec(opts: Options, table, base, log_dir: str) -> NodeSpec:
    """--composed: every node of ``table`` in one component container, the sim last, with
    the arguments each process would get (the container's failure file in the log folder)."""
    components = [(opts.components or {}).get(name, f'{pkg}/{exe}') for name, (pkg, exe) in table]
    return NodeSpec(CONTAINER, [find_executable('bb_bringup', 'component_container'),
                                *components, '--failure-file',
                                os.path.join(log_dir, CONTAINER_FAILURE), '--ros-args', *base])


def _process_specs(opts: Options, table, base) -> list[NodeSpec]:
    """One process per node, each as ``ros2 run`` starts it."""
    specs = []
    for name, (pkg, exe) in table:
        if opts.commands and name in opts.commands:
            specs.append(NodeSpec(name, [*opts.commands[name], '--ros-args', *base]))
            continue
        if name == 'encoders' and not opts.hardware:
            # The contract allows encoder_node in bb_sim or bb_imu.
            try:
                path = find_executable('bb_imu', exe)
            except FileNotFoundError:
                path = find_executable('bb_sim', exe)
        else:
            path = find_executable(pkg, exe)
        specs.append(NodeSpec(name, [path, '--ros-args', *base,
                                     *hardware_mod.node_arguments(name, opts.hardware)]))
    return specs


def graph_environment(domain_id: int) -> dict:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('FASTDDS_BUILTIN_TRANSPORTS', FASTDDS_TRANSPORTS)
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env


def choose_domain(opts: Options) -> int:
    if opts.domain_id is not None:
        return int(opts.domain_id)
    if os.environ.get('ROS_DOMAIN_ID', '').strip().isdigit():
        return int(os.environ['ROS_DOMAIN_ID'])
    return DEFAULT_DOMAIN_ID


def _released_at(monitor):
    """Sim time [s] at which the sim released the body (its /sim/status), None while held."""
    return monitor.series.status.get(SIM_STATUS, {}).get('data.released_at')


# -- the run --------------------------------------------------------------------------------
def run(**options) -> RunResult:
    """Run the graph once with ``options`` (see :class:`Options`); never raises for a failed
    run, only for bad options (:class:`UsageError`)."""
    opts = Options(**options).validate()
    domain_id = choose_domain(opts)
    with _environ(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                  FASTDDS_BUILTIN_TRANSPORTS=FASTDDS_TRANSPORTS):
        return _run(opts, domain_id)


@contextlib.contextmanager
def _environ(**defaults):
    """Set environment variables the user has not set, for the duration of the run."""
    added = [k for k in defaults if k not in os.environ]
    for k in added:
        os.environ[k] = defaults[k]
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _run(opts: Options, domain_id: int) -> RunResult:
    launch = _Launch(opts, domain_id)
    with contextlib.ExitStack() as stack:
        launch.open(stack)
        launch.start_graph()
        launch.supervise()
        launch.teardown()
    # After the ExitStack: recording closed, context shut down, processes gone.
    return launch.finish()


class _Launch:
    """One run's state, from the start of the nodes to the summary (used by :func:`_run`)."""

    def __init__(self, opts: Options, domain_id: int):
        self.opts = opts
        self.domain_id = domain_id
        self.own_log_dir = opts.log_dir is None
        self.log_dir = (tempfile.mkdtemp(prefix='balancebot-run-') if self.own_log_dir
                        else opts.log_dir)
        os.makedirs(self.log_dir, exist_ok=True)
        from bb_bringup.launcher.recorder import bag_location
        record = opts.record or (os.path.join(self.log_dir, 'run.mcap') if opts.plot else None)
        self.record = record                                     # as given (--record)
        self.recording = bag_location(record)[0] if record else None   # the bag folder
        for path in (self.recording, opts.plot, opts.summary_json, opts.summary_text):
            if path and os.path.dirname(os.path.abspath(path)):
                os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.flag = StopFlag()
        self.failures: list[dict] = []
        self.not_done: list[str] = []
        self.warnings: list[str] = []
        self.ended_by = 'start'
        self.mode = opts.controller
        self.monitor = None
        self.graph = None
        self.executor = None
        self.specs: list[NodeSpec] = []
        self.pushes_done: list[dict] = []
        self.first_release = None    # sim time of the first episode's release (figures from it)
        show_progress = opts.progress if opts.progress is not None else sys.stdout.isatty()
        self.progress = Progress(show_progress and not opts.quiet, opts.duration)

    # -- resources ---------------------------------------------------------------------------
    def open(self, stack: contextlib.ExitStack) -> None:
        """Signals, recorder, the launcher's rclpy context, node and executor, the graph."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from bb_bringup.launcher.monitor import Monitor
        from bb_bringup.launcher.recorder import open_bag
        opts = self.opts
        stack.enter_context(catch_signals(self.flag))
        recorder = stack.enter_context(open_bag(self.record)) if self.record else None
        ctx = Context()
        rclpy.init(context=ctx, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        stack.callback(ctx.try_shutdown)
        self.monitor = Monitor(ctx, recorder, series_window=SERIES_WINDOW,
                               figures=summary_mod.TiltFigures(opts.duration, opts.fall_angle))
        stack.callback(self.monitor.close)
        if os.environ.get('BB_EXECUTOR', 'events') == 'single':
            self.executor = SingleThreadedExecutor(context=ctx)
        else:   # about half the CPU per message of the single-threaded executor
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=ctx)
        self.executor.add_node(self.monitor.node)
        stack.callback(self.executor.shutdown)
        stack.callback(self.progress.close)
        params_file = write_params_file(run_parameters(opts), self.log_dir)
        self.graph = stack.enter_context(NodeGraph(graph_environment(self.domain_id),
                                                   self.log_dir))
        try:
            self.specs = node_specs(opts, params_file)
        except FileNotFoundError as exc:
            self.specs = []
            self.failures.append({'node': 'launcher', 'exit_code': None, 'reason': str(exc),
                                  'log_tail': ''})
            self.ended_by = 'node_failed'

    def spin(self, seconds: float, until_end: bool = False) -> None:
        """Serve the launcher's node for ``seconds`` of wall time (less once the run is over)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))
            if until_end and self.monitor.sim_time >= self.opts.duration:
                return

    def check_dead(self) -> bool:
        """Note every node that exited although nobody asked it to; True if there is one."""
        dead = self.graph.unexpected_exits()
        for p in dead:
            if any(f['node'] == p.name for f in self.failures):
                continue
            code = p.poll()
            if p.name == CONTAINER and self._container_failure(p, code):
                continue
            why = (f'refused its parameters (exit status {code})' if code == 2 else
                   f'killed by signal {-code} ({_signal_name(-code)})'
                   if code is not None and code < 0 else
                   f'exited with status {code} at t = {self.monitor.sim_time:.2f} s, before '
                   f'the end of the run (stopped by a signal or by itself)' if code == 0 else
                   f'exited with status {code}')
            self.failures.append({'node': p.name, 'exit_code': code, 'reason': why,
                                  'log_tail': p.log_tail(),
                                  'sim_time': self.monitor.sim_time})
        return bool(dead)

    def _container_failure(self, proc, code) -> bool:
        """A node the container reported (its failure file) as the failure; False if none."""
        try:
            with open(os.path.join(self.log_dir, CONTAINER_FAILURE), encoding='utf-8') as f:
                failure = json.load(f)
        except (OSError, ValueError):
            return False
        node = failure.get('node') or failure.get('component') or CONTAINER
        self.failures.append({'node': node, 'exit_code': code,
                              'reason': f"{failure.get('reason')} (in the component container, "
                                        f"which stopped every node)",
                              'log_tail': proc.log_tail(), 'sim_time': self.monitor.sim_time})
        return True

    # -- start-up ----------------------------------------------------------------------------
    def start_node(self, spec: NodeSpec) -> bool:
        try:
            self.graph.start(spec)
            return True
        except OSError as exc:
            self.failures.append({'node': spec.name, 'exit_code': None, 'log_tail': '',
                                  'reason': f'could not start {spec.cmd[0]}: {exc}'})
            return False

    def sim_process(self):
        """The process the sim runs in: its own, or the container of every node."""
        return self.graph.get(CONTAINER if self.opts.composed else 'sim')

    def start_graph(self) -> None:
        """Start everything but the sim, wait until the nodes are in the graph, then the sim
        (and, in lockstep, the start gate). Composed: the container builds the sim last
        itself, so everything starts at once."""
        first = self.specs if self.opts.composed else self.specs[:-1]
        if self.specs and not all(self.start_node(spec) for spec in first):
            self.ended_by = 'node_failed'
        if self.ended_by == 'start':
            self.ended_by = self._wait_for_nodes()
            if self.ended_by == 'start' and self.flag.signum is None:
                self.ended_by = ('running' if self.opts.composed
                                 or self.start_node(self.specs[-1]) else 'node_failed')
                if self.ended_by == 'running' and self.opts.lockstep:
                    self.ended_by = self.start_gate()
        if self.flag.signum is not None:
            self.ended_by = 'interrupted'

    def _wait_for_nodes(self) -> str:
        """Wait for the four nodes in the graph and the monitor matched with them: 'start'
        (go on), or 'node_failed'."""
        monitor = self.monitor
        deadline = time.monotonic() + STARTUP_TIMEOUT
        match_deadline = time.monotonic() + MATCH_TIMEOUT
        wanted = {'imu', 'encoders', 'tilt_estimator', 'balance_controller'}
        while self.flag.signum is None:
            self.spin(0.05)
            if self.check_dead():
                return 'node_failed'
            names = set(monitor.node.get_node_names())
            if wanted <= names and not monitor.unmatched(NODE_TOPICS):
                break
            if wanted <= names and time.monotonic() > match_deadline:
                # DDS has not matched every endpoint yet: go on, the summary counts tell.
                self.warnings.append('the launcher was not connected to '
                                     + ', '.join(monitor.unmatched(NODE_TOPICS))
                                     + f' after {MATCH_TIMEOUT:.0f} s')
                break
            if time.monotonic() > deadline:
                self.failures.append(missing_nodes_failure(wanted - names))
                return 'node_failed'
        return 'start'

    def start_gate(self) -> str:
        """Lockstep start: the sim publishes its first sample once its topics are matched
        with every known peer, and waits (lockstep_timeout = START_GATE_TIMEOUT) for the
        controller's answer. Once the launcher and the sim are matched (and GATE_SETTLE s
        more), the timeout goes back to LOCKSTEP_TIMEOUT."""
        monitor = self.monitor
        deadline = time.monotonic() + START_GATE_TIMEOUT - 5.0
        sim = self.sim_process()
        bypassed = False
        while not monitor.sim_connected():
            self.spin(0.05)
            if monitor.sim_time > 0.0:
                # Other nodes' samples flow: the sim runs without the launcher hearing it.
                self.warnings.append('lockstep start: the graph started before the launcher '
                                     'heard the sim')
                bypassed = True
                break
            if sim.poll() == 0:
                sim.expected_exit = True
                return 'sim_unheard'   # it ran its whole duration without the launcher
            if self.check_dead():
                return 'node_failed'
            if self.flag.signum is not None:
                return 'interrupted'
            if time.monotonic() > deadline:
                self.warnings.append('lockstep start: the launcher never connected to the sim')
                bypassed = True
                break
        if not bypassed:
            self.spin(GATE_SETTLE)
        for _ in range(3):   # in every case: a 20 s timeout must not outlive the start
            if monitor.set_sim_parameter('lockstep_timeout', LOCKSTEP_TIMEOUT, spin=self.spin):
                break
        else:
            self.warnings.append('lockstep start: could not set the sim\'s lockstep_timeout '
                                 f'back to {LOCKSTEP_TIMEOUT:g} s')
        # The first sample is the controller's to answer (with the estimator's /imu/data of
        # it, or at once while it has heard none): a zero from here could arrive after that
        # sample was answered and be taken by the sim as the answer to the next one.
        return 'running'

    # -- the run -----------------------------------------------------------------------------
    def supervise(self) -> None:
        """The run itself: until the duration, a fall, a failure, a stall or a signal."""
        opts, monitor = self.opts, self.monitor
        self.switches = list(opts.switches)
        self.kills = list(opts.kills)
        self.later_pushes = list(opts.pushes[1:])
        if opts.pushes:
            self.pushes_done.append({'time': opts.pushes[0][0], 'impulse': opts.pushes[0][1],
                                     'height': opts.pushes[0][2], 'how': 'sim parameters'})
        self._last_discovery = 0.0
        self._revived: dict[str, int] = {}
        last_progress_time = time.monotonic()
        last_sim_time = -1.0
        self._scanned = 0
        self.fell_at = None
        while self.ended_by == 'running':
            self.spin(0.05, until_end=True)
            now = time.monotonic()
            t = monitor.sim_time
            ended = self._check_end(now, t)
            if ended:
                self.ended_by = ended
                break
            self._scheduled(t)
            if t >= opts.duration:
                self.ended_by = 'duration'
                break
            if t != last_sim_time:
                last_sim_time = t
                last_progress_time = now
            elif now - last_progress_time > opts.stall_timeout:
                self.ended_by = 'stalled'
                break
            true_tilt = monitor.series.true_tilt
            tilt = true_tilt[-1][1] if true_tilt else None
            self.mode = monitor.series.status.get(CONTROLLER_STATUS, {}).get('data.mode',
                                                                               self.mode)
            held = (None if _released_at(monitor) is not None
                    else monitor.series.status.get(SIM_STATUS, {}).get('data.release'))
            self.progress.update(t, tilt, self.mode, held=held)
        if monitor.clock_received:
            self.progress.update(monitor.sim_time, monitor.series.true_tilt[-1][1]
                                 if monitor.series.true_tilt else None, self.mode, force=True)

    def _check_end(self, now: float, t: float) -> str | None:
        """Why the run ends now (signal, the sim's own end, a node failure, a fall), or None;
        also looks for new topics and revives silent subscriptions."""
        monitor = self.monitor
        if self.flag.signum is not None:
            return 'interrupted'
        sim = self.sim_process()
        if sim.poll() == 0 and not sim.expected_exit:
            return self._sim_ended()
        if self.check_dead():
            return 'node_failed'
        if now - self._last_discovery > DISCOVERY_PERIOD:
            monitor.discover()
            self.graph.note_shm()
            if monitor.recorder is not None:
                monitor.recorder.maybe_flush()
            self._last_discovery = now
            for topic in (monitor.revive() if len(self.kills) == len(self.opts.kills) else []):
                self._revived[topic] = self._revived.get(topic, 0) + 1
                if self._revived[topic] == 1:
                    self.warnings.append(f'heard nothing on {topic} at t = '
                                         f'{monitor.sim_time:.2f} s although connected: '
                                         f'subscribed again')
        true_tilt = monitor.series.true_tilt
        released_at = _released_at(monitor)
        if released_at is not None and self.fell_at is None:
            for ts, th in true_tilt.since(self._scanned):
                if ts >= released_at and abs(th) >= self.opts.fall_angle:
                    self.fell_at = ts
                    break
            self._scanned = true_tilt.total
        if released_at is not None and self.first_release is None:
            self.first_release = released_at
        if self.fell_at is not None and self.opts.stop_on_fall and not self.opts.auto_reset \
                and t >= self.fell_at + FALL_GRACE:
            return 'fell'
        return None

    def _sim_ended(self) -> str:
        """The sim exited with status 0: at its `duration` (a normal end), or before it (a
        signal such as SIGTERM, which rclpy answers with a clean exit, or its own decision):
        a node failure, never a clean run."""
        sim, monitor = self.sim_process(), self.monitor
        sim.expected_exit = True
        end = self.opts.duration - SIM_END_TOLERANCE
        deadline = time.monotonic() + SIM_END_WAIT
        self.spin(0.2)
        def heard_end() -> bool:
            # its last /clock, or the last /sim/status it sends just before it exits
            status_time = monitor.series.status.get(SIM_STATUS, {}).get('data.sim_time')
            return monitor.sim_time >= end or (status_time is not None and status_time >= end)
        while not heard_end() and time.monotonic() < deadline:
            self.spin(0.05)   # its last /clock (reliable) may still be on its way
        if not monitor.clock_received and not monitor.series.true_tilt:
            return 'sim_unheard'
        if heard_end():
            return 'duration'
        self.failures.append({
            'node': 'sim', 'exit_code': 0, 'log_tail': sim.log_tail(),
            'sim_time': monitor.sim_time,
            'reason': f'exited (status 0) at t = {monitor.sim_time:.2f} s, before the end of '
                      f'the run ({self.opts.duration:g} s): stopped by a signal or by itself'})
        return 'node_failed'

    def _scheduled(self, t: float) -> None:
        """The switches, scheduled stops and later pushes due at sim time ``t``."""
        while self.switches and t >= self.switches[0][0]:
            at, new_mode = self.switches.pop(0)
            self.monitor.set_mode(new_mode, t)
            self.mode = new_mode
        while self.kills and t >= self.kills[0][0]:
            at, name = self.kills.pop(0)
            self.graph.stop(self.graph.get(name))
        while self.later_pushes and t >= self.later_pushes[0][0]:
            at, impulse, height = self.later_pushes.pop(0)
            self.pushes_done.append({'time': t, 'impulse': impulse, 'height': height,
                                     'how': '/sim/push'})
            if not self.monitor.push(impulse, height):
                self.not_done.append(f'push at {at:g} s: /sim/push not available')

    def teardown(self) -> None:
        """Motors at zero in a way the sim's command arbitration accepts: the controller stops
        first (its last command on the way out is a zero labelled as all its commands); once
        it is gone from /wheel_pwm, the launcher is the only sender and its unlabelled zero is
        taken (the sim's rule for a sole publisher) -- also after a controller that died with a
        non-zero last command; the sim's command_timeout is the backstop. Then everybody else.
        Composed (--composed), the container goes first: it destroys its nodes, the
        controller's zero included."""
        monitor = self.monitor
        if monitor is None or self.graph is None:
            return

        def zero_as_sole_sender():
            deadline = time.monotonic() + SOLE_SENDER_WAIT
            while monitor.command_senders() > 1 and time.monotonic() < deadline:
                self.spin(0.02)
            deadline = time.monotonic() + SOLE_SENDER_WAIT
            while True:   # until the zero is heard back (it is then on the wire and recorded)
                monitor.publish_zero()
                self.spin(0.1)
                if monitor.last_command == ('', [0.0, 0.0]) or time.monotonic() > deadline:
                    break
        self.graph.stop_all(first=(CONTAINER, 'balance_controller'), between=zero_as_sole_sender)
        self.spin(0.05)   # what was still in flight goes into the recording
        for s in monitor.switch_results:
            if s['ok'] is None:
                self.spin(0.2)
            if not s['ok']:
                self.not_done.append(f"switch to {s['mode']} at {s['time']:.2f} s: "
                                     f"{s['reason']}")
        self.check_dead()  # (expected exits are not failures)

    # -- the result --------------------------------------------------------------------------
    def exit_code(self, figures: dict) -> int:
        if self.ended_by == 'interrupted':
            return EXIT_SIGTERM if self.flag.signum == signal.SIGTERM else EXIT_SIGINT
        if self.ended_by == 'node_failed' or self.failures:
            return EXIT_NODE_FAILED
        if self.ended_by in ('stalled', 'sim_unheard'):
            return EXIT_STALLED
        if not figures['stayed_up']:
            return EXIT_FELL
        if self.not_done:
            return EXIT_NOT_DONE
        return EXIT_OK

    def figures(self) -> dict:
        """The run's figures (the summary's and --summary-json's content)."""
        opts, monitor = self.opts, self.monitor
        released_at = self.first_release if self.first_release is not None \
            else _released_at(monitor)
        figures = monitor.figures.figures(
            release_time=math.inf if released_at is None else released_at,
            sim_time=monitor.sim_time)
        figures['released_at'] = released_at
        if released_at is None:
            self.warnings.append('the robot was never released: '
                                 + str(monitor.series.status.get(SIM_STATUS, {}).get(
                                     'data.release', 'no /sim/status heard')))
        figures.update(_status_figures(monitor))
        figures.update(_reset_figures(monitor, opts))
        if figures['falls']:   # a run with a fall (and resets after it) did not stay up
            figures['stayed_up'] = False
        if self.ended_by == 'sim_unheard':
            self.warnings.append('the sim ran its whole duration but the launcher heard none '
                                 'of its samples (DDS matching failed): no figures')
        heard = monitor.series.true_tilt[0][0] if monitor.series.true_tilt else None
        if heard is not None and heard > LATE_SAMPLE:
            self.warnings.append(f'the launcher heard the sim only from t = {heard:.3f} s on '
                                 f'(DDS discovery was late): the figures start there')
        exit_code = self.exit_code(figures)
        figures.update({
            'controller': opts.controller, 'estimator': opts.estimator,
            'initial_tilt': opts.initial_tilt, 'lockstep': opts.lockstep, 'seed': opts.seed,
            'composed': opts.composed,
            'domain_id': self.domain_id, 'ended_by': self.ended_by, 'exit_code': exit_code,
            'switches': monitor.switch_results, 'pushes': self.pushes_done,
            'kills': opts.kills, 'failures': self.failures, 'not_done': self.not_done,
            'warnings': self.warnings, 'first_sample_heard': heard,
            'message_counts': dict(monitor.counts),
            'shm_files_removed': len(self.graph.shm_removed) if self.graph else 0,
            'recording': self.recording, 'log_dir': None,
        })
        return figures

    def plot(self) -> str | None:
        """The plot of the recording (--plot), or None; a failed plot is a NOT DONE line."""
        opts = self.opts
        if not (opts.plot and self.recording and os.path.isdir(self.recording)):
            return None
        try:
            from bb_bringup.launcher import plot as plot_mod
            events = [(s['time'], f"-> {s['mode']}") for s in self.monitor.switch_results]
            events += [(p['time'], f"push {p['impulse']:g} N s") for p in self.pushes_done]
            events += [(t, f'stop {name}') for t, name in opts.kills]
            plot_mod.run(self.recording, opts.plot, events=events,
                         title=f'{opts.controller} + {opts.estimator}, initial tilt '
                               f'{opts.initial_tilt:g} rad, seed {opts.seed}')
            return opts.plot
        except Exception as exc:  # noqa: BLE001 - a failed plot must not hide the run's result
            self.not_done.append(f'plot: {exc}')
            return None

    def finish(self) -> RunResult:
        """Figures, plot, logs kept or removed, the summary printed and written."""
        opts = self.opts
        figures = self.figures()
        exit_code = figures['exit_code']
        plot_path = figures['plot'] = self.plot()
        keep_logs = not self.own_log_dir or exit_code != EXIT_OK
        if keep_logs:
            figures['log_dir'] = self.log_dir
        else:
            shutil.rmtree(self.log_dir, ignore_errors=True)
        text = summary_mod.format_summary(figures)
        if opts.summary_text:
            with open(opts.summary_text, 'w', encoding='utf-8') as f:
                f.write(text + '\n')
        if opts.summary_json:
            with open(opts.summary_json, 'w', encoding='utf-8') as f:
                json.dump(figures, f, indent=2, default=str)
        if not opts.quiet:
            print(text, flush=True)
        return RunResult(exit_code=exit_code, ended_by=self.ended_by, figures=figures,
                         summary=text, recording=self.recording, plot=plot_path,
                         log_dir=self.log_dir if keep_logs else None, failures=self.failures,
                         series=self.monitor.series)


#: A node's counter of bad input: an integer whose name (the last part of its key in a status
#: topic or a /diagnostics entry) starts with one of these words, or contains one of the first
#: three (``dropped_stale_stamp``, ``malformed_joint_states``, ``imu_dropped``; not the
#: controller's ``zero_stale_estimate``, a timeout).
BAD_INPUT_WORDS = ('dropped', 'refused', 'rejected', 'clipped', 'foreign', 'invalid',
                   'malformed', 'nonfinite', 'free_fall', 'freefall', 'stale')


def bad_input_counters(status: dict, diagnostics: dict) -> dict:
    """{source: {counter: n}} of every bad-input counter the nodes report (newest values).

    ``status`` is topic -> flattened newest message (``/diagnostics`` left out: each of its
    entries is a source of its own, by status name, from ``diagnostics``).
    """
    sources = {t: v for t, v in status.items() if t != '/diagnostics'}
    sources.update({f'/diagnostics {name}': v for name, v in diagnostics.items()})
    out = {}
    for source, values in sources.items():
        found = {}
        for key, value in values.items():
            name = key.rsplit('.', 1)[-1].lower()
            if isinstance(value, int) and not isinstance(value, bool) and (
                    any(name.startswith(w) for w in BAD_INPUT_WORDS)
                    or any(w in name for w in BAD_INPUT_WORDS[:3])):
                found[key.rsplit('.', 1)[-1]] = value
        if found:
            out[source] = found
    return out


def _reset_figures(monitor, opts) -> dict:
    """Falls and resets the sim counted (its /sim/status), and whether the robot was up at
    the end of the run (its last true tilt within the fall angle)."""
    sim = monitor.series.status.get(SIM_STATUS, {})
    last = monitor.series.true_tilt[-1][1] if monitor.series.true_tilt else None
    return {'auto_reset': bool(opts.auto_reset), 'falls': int(sim.get('data.falls') or 0),
            'resets': int(sim.get('data.resets') or 0),
            'auto_resets': int(sim.get('data.auto_resets') or 0),
            'episode': sim.get('data.episode'),
            'up_at_end': None if last is None else abs(last) < opts.fall_angle}


def _loop_figures(status: dict) -> dict:
    """Real time: the samples answered late (after the next one, the sim's count), the times
    the sim let its clock slip (it fell behind the wall clock), the estimates the controller
    carried forward for their age and by how many periods at most, and its stale-estimate
    cuts (None where a status is absent)."""
    sim = status.get(SIM_STATUS, {})
    ctrl = status.get('/balance_controller/status', {})

    def count(values, *keys):
        found = [values[k] for k in keys if isinstance(values.get(k), (int, float))]
        return int(sum(found)) if found else (0 if values else None)
    return {'samples': sim.get('data.loop.total.samples'),
            'late_answers': sim.get('data.loop.total.missed'),
            'pace_slips': sim.get('data.pace_slips'),
            'carried_forward': ctrl.get('data.counters.predicted'),
            'latency_periods_max': ctrl.get('data.latency_periods_max'),
            'stale_cuts': count(ctrl, 'data.counters.zero_stale_estimate',
                                'data.counters.watchdog_cuts')}


def _status_figures(monitor) -> dict:
    """Lockstep timeouts, dropped messages and every bad input from the nodes' status topics
    (None if absent), and the stamps off sim time the launcher heard."""
    timeouts = monitor.series.status.get('/sim/status', {}).get('data.lockstep_timeouts')
    dropped = 0
    found = False
    for topic, values in monitor.series.status.items():
        for key, value in values.items():
            if 'drop' in key.lower() and isinstance(value, (int, float)) \
                    and not isinstance(value, bool):
                dropped += value
                found = True
    bad = bad_input_counters(monitor.series.status, monitor.series.diagnostics)
    strange = dict(monitor.strange_stamps)
    return {'lockstep_timeouts': timeouts, 'messages_dropped': dropped if found else None,
            **_loop_figures(monitor.series.status),
            'status': {k: v for k, v in monitor.series.status.items()},
            'bad_inputs': bad,
            'bad_inputs_total': sum(sum(c.values()) for c in bad.values()) if bad else None,
            'strange_stamps': strange, 'strange_stamps_total': sum(strange.values())}


# -- command line ---------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description='Run the balancebot graph (sim, imu, encoders, estimator, controller).',
        epilog='Exit status: 0 ok and stayed up, 1 fell, 2 bad options, 3 a node failed, '
               '4 stalled, 5 a switch/push/kill failed, 130/143 interrupted.')
    p.add_argument('--controller', choices=sorted(CONTROLLERS), default=CONTROLLER,
                   help=f'controller the run starts with (default {CONTROLLER})')
    p.add_argument('--estimator', choices=sorted(ESTIMATORS), default=ESTIMATOR,
                   help=f'tilt estimator (default {ESTIMATOR})')
    p.add_argument('--initial-tilt', type=float, default=INITIAL_TILT, metavar='RAD',
                   help=f'tilt at release, rad (default {INITIAL_TILT})')
    p.add_argument('--duration', type=float, default=DURATION, metavar='SIM_SECONDS',
                   help=f'sim time the run lasts, s (default {DURATION})')
    p.add_argument('--lockstep', action='store_true',
                   help='step the sim only when the controller answered (deterministic)')
    p.add_argument('--seed', type=int, default=SEED, help=f'random seed (default {SEED})')
    p.add_argument('--record', metavar='FILE.mcap',
                   help='record every topic to a rosbag2 bag folder (MCAP): out/run.mcap '
                        'writes out/run/run.mcap and out/run/metadata.yaml')
    p.add_argument('--plot', metavar='FILE.png', help='plot the run to a PNG at the end')
    p.add_argument('--summary-json', metavar='FILE', help='write the figures as JSON')
    p.add_argument('--summary-text', metavar='FILE', help='write the printed summary to FILE')
    p.add_argument('--gui', action='store_true', help='PyBullet GUI window')
    p.add_argument('--dead-zone', type=float, default=0.0, metavar='DUTY',
                   help='motor dead zone, duty magnitude (default 0)')
    p.add_argument('--backlash', type=float, default=0.0, metavar='RAD',
                   help='gearbox backlash, rad (default 0)')
    p.add_argument('--push', action='append', default=[], metavar='TIME:IMPULSE[:HEIGHT]',
                   help=f'push the body forward at sim TIME s with IMPULSE N s at HEIGHT m above '
                        f'the axle (default {PUSH_HEIGHT}); repeatable')
    p.add_argument('--switch', action='append', default=[], metavar='TIME:MODE',
                   help='switch the controller mode (lqr|pid) at sim TIME s; repeatable')
    p.add_argument('--kill', action='append', default=[], metavar='TIME:NODE',
                   help='fault injection: stop NODE (e.g. imu) at sim TIME s and keep running')
    p.add_argument('--arm-time', type=float, default=0.0, metavar='SIM_SECONDS',
                   help='the controller does not arm before this sim time (default 0: as soon '
                        f'as upright; {RELEASE_TIME:g}, the release, keeps it from driving '
                        'against the hold)')
    p.add_argument('--param', dest='param_overrides', action='append', default=[],
                   metavar='NODE:NAME:=VALUE',
                   help='set a parameter of one node (NODE: sim, imu, encoders, tilt_estimator, '
                        'balance_controller), e.g. imu:gyro_bias_random_walk:=0.01; VALUE is '
                        'YAML as for ros2 -p (write 1.0 for a double); repeatable')
    p.add_argument('--params-file', dest='params_files', action='append', default=[],
                   metavar='FILE.yaml',
                   help='a ROS 2 parameter file given to every node after the run\'s own '
                        '(so it overrides it; "/**:" sections reach all nodes, e.g. '
                        'robot.imu_height); repeatable')
    p.add_argument('--rate-factor', type=float, default=RATE_FACTOR,
                   help=f'real-time mode: sim seconds per wall second (default {RATE_FACTOR})')
    p.add_argument('--domain-id', type=int, default=None,
                   help=f'ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else {DEFAULT_DOMAIN_ID})')
    p.add_argument('--no-stop-on-fall', dest='stop_on_fall', action='store_false',
                   help=f'keep running after a fall (default: stop {FALL_GRACE} s after it)')
    p.add_argument('--auto-reset', action='store_true',
                   help='long unattended runs: after a fall the sim resets itself (its '
                        'auto_reset), the graph starts again as at the start, the run goes on; '
                        'the summary counts falls and resets (exit status 1 if it ever fell)')
    p.add_argument('--progress', action='store_true', default=None,
                   help='show the progress line even when stdout is not a terminal')
    p.add_argument('--log-dir', help='keep the node logs and parameter file here')
    p.add_argument('--composed', action='store_true',
                   help='every node in one process with one executor (bb_bringup '
                        'component_container): same names, topics, parameters, services')
    p.add_argument('--hardware', choices=hardware_mod.MODES, default=None,
                   help='emulated: the bb_hardware driver nodes on emulated devices bridged to '
                        'the sim (docs/hardware.md); real: see scripts/robot.py')
    p.add_argument('--foxglove', nargs='?', type=int, const=FOXGLOVE_PORT, default=None,
                   metavar='PORT', help='serve the live graph to Foxglove over WebSocket '
                   f'(default port {FOXGLOVE_PORT}; docs/foxglove.md)')
    p.add_argument('--foxglove-address', default=FOXGLOVE_ADDRESS, metavar='ADDR',
                   help=f'address the Foxglove server binds to (default {FOXGLOVE_ADDRESS}: '
                        'this machine only)')
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.hardware == 'real':   # a real robot: scripts/robot.py and its own options
        from bb_bringup.launcher import robot
        return robot.main(robot.without_hardware_option(sys.argv[1:] if argv is None else argv))
    options = vars(args)
    options['pushes'] = options.pop('push')
    options['switches'] = options.pop('switch')
    options['kills'] = options.pop('kill')
    try:
        return run(**options).exit_code
    except UsageError as exc:
        print(f'balance.py: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return EXIT_SIGINT


if __name__ == '__main__':
    sys.exit(main())
