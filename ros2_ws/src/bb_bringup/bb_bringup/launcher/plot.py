#!/usr/bin/env python3
"""Plot a balancebot recording (MCAP from ``scripts/balance.py --record``) to one PNG.

    scripts/plot.py out/run out/run.png       # the bag folder of --record out/run.mcap

Panels, against sim time: true tilt (/sim/tilt), every estimate in the recording (/tilt and any
other ``*tilt`` Float64 topic) and the accelerometer angle atan2(-ax, az) of /imu/data_raw; the
estimator's gyro bias (topics under /tilt_estimator/); the wheel duties (/wheel_pwm); the wheel
travel x = r (mean wheel angle + theta) from the truth and from the encoders; and the
controller's mode and motor cut-offs (/balance_controller/status), with scheduled events as
vertical lines.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from bb_bringup.launcher import recording as rec

DPI = 110
FIGSIZE = (10.0, 11.0)   # inches
WHEEL_RADIUS = None      # None: from the installed robot.yaml (bb_description.robot_params)


def _wheel_radius() -> float:
    if WHEEL_RADIUS is not None:
        return WHEEL_RADIUS
    try:
        from bb_description.robot_params import load_robot_params
        return float(load_robot_params().wheel_radius)
    except Exception:  # noqa: BLE001 - the plot still works without the workspace
        return 0.04


def _numbers(msg, prefix=''):
    """(name, value) of every number field of a message (nested fields dotted)."""
    out = []
    for name in msg.__slots__ if hasattr(msg, '__slots__') else vars(msg):
        name = name.lstrip('_')
        value = getattr(msg, name, None)
        if isinstance(value, bool):
            out.append((prefix + name, float(value)))
        elif isinstance(value, (int, float)):
            out.append((prefix + name, float(value)))
        elif hasattr(value, '__slots__') or hasattr(value, '__dict__'):
            if not isinstance(value, (str, bytes, list, tuple)):
                out.extend(_numbers(value, prefix + name + '.'))
    return out


def _status_entries(msg) -> dict:
    """A status message as a flat dict: KeyValue lists, JSON strings and plain fields."""
    import json
    out = {}
    for name in getattr(msg, '__slots__', []) or list(vars(msg)):
        name = name.lstrip('_')
        value = getattr(msg, name, None)
        if isinstance(value, str):
            try:
                parsed = json.loads(value)
                if isinstance(parsed, dict):
                    out.update(parsed)
                    continue
            except ValueError:
                pass
            out[name] = value
        elif isinstance(value, (list, tuple)):
            for item in value:
                if hasattr(item, 'key') and hasattr(item, 'value'):
                    out[item.key] = item.value
                elif hasattr(item, 'values'):   # diagnostic_msgs/DiagnosticStatus
                    out.update(_status_entries(item))
        elif isinstance(value, (int, float, bool)):
            out[name] = value
    return out


def _plot_tilt(ax, data, types) -> None:
    """True tilt, every estimate (``*tilt`` Float64 topics) and the accelerometer angle."""
    deg = math.degrees
    true = data.get('/sim/tilt', [])
    if true:
        ax.plot([r.log_time for r in true], [deg(r.msg.data) for r in true],
                'k-', lw=1.5, label='true (/sim/tilt)')
    raw = data.get('/imu/data_raw', [])
    if raw:
        acc = [r.msg.linear_acceleration for r in raw]
        ax.plot([rec.stamp(r.msg) for r in raw],
                [deg(math.atan2(-a.x, a.z)) for a in acc],   # accelerometer pitch
                '.', ms=1.5, color='0.6', label='accelerometer atan2(-ax, az)')
    for topic in sorted(data):
        if topic != '/sim/tilt' and topic.endswith('tilt') and \
                types.get(topic) == 'std_msgs/msg/Float64':
            ax.plot([r.log_time for r in data[topic]],
                    [deg(r.msg.data) for r in data[topic]], lw=1.0,
                    label=f'estimate ({topic})')
    ax.set_ylabel('tilt [deg]')
    ax.legend(loc='upper right', fontsize=8)


def _plot_bias(ax, data) -> None:
    """Every number the estimator publishes under /tilt_estimator/ (its gyro bias)."""
    deg = math.degrees
    bias_topics = [t for t in sorted(data) if t.startswith('/tilt_estimator/')]
    for topic in bias_topics:
        recs = data[topic]
        for name, _ in _numbers(recs[0].msg):
            if 'stamp' in name or name.startswith('header'):
                continue
            values = [dict(_numbers(r.msg)).get(name) for r in recs]
            times = [rec.stamp(r.msg) if hasattr(r.msg, 'header') else r.log_time for r in recs]
            ax.plot(times, [deg(v) if v is not None else float('nan') for v in values],
                    lw=1.0, label=f'{topic} {name}')
    if bias_topics:
        ax.legend(loc='upper right', fontsize=8)
    ax.set_ylabel('gyro bias [deg/s]')


def _plot_duty(ax, data) -> None:
    """The wheel duties of /wheel_pwm."""
    pwm = data.get('/wheel_pwm', [])
    if pwm:
        t = [r.log_time for r in pwm]
        ax.plot(t, [r.msg.data[0] if len(r.msg.data) else 0.0 for r in pwm], lw=1.0,
                label='left')
        ax.plot(t, [r.msg.data[1] if len(r.msg.data) > 1 else 0.0 for r in pwm], lw=1.0,
                ls='--', label='right')
        ax.legend(loc='upper right', fontsize=8)
    ax.set_ylabel('duty [-1, 1]')


def _plot_travel(ax, data) -> None:
    """Wheel travel x = r (mean wheel angle + theta), from the truth and from the encoders."""
    radius = _wheel_radius()
    theta_by_time = {round(r.log_time, 6): r.msg.data for r in data.get('/sim/tilt', [])}
    for topic, style, label in (('/sim/joint_states', 'k-', 'true'),
                                ('/joint_states', 'C1-', 'encoders')):
        js = data.get(topic, [])
        xs, ts = [], []
        for r in js:
            if len(r.msg.position) < 2:
                continue
            t = rec.stamp(r.msg)
            theta = theta_by_time.get(round(t, 6))
            if theta is None:
                continue
            # x = r (mean joint angle + theta): joint angles are relative to the body
            xs.append(radius * (0.5 * (r.msg.position[0] + r.msg.position[1]) + theta))
            ts.append(t)
        if xs:
            ax.plot(ts, xs, style, lw=1.0, label=label)
    if ax.lines:
        ax.legend(loc='upper right', fontsize=8)
    ax.set_ylabel('wheel travel [m]')


def _plot_mode(ax, data) -> None:
    """The controller's mode and its motor cut-offs (/balance_controller/status)."""
    status = data.get('/balance_controller/status', [])
    if status:
        modes, cuts, times = [], [], []
        for r in status:
            entries = _status_entries(r.msg)
            times.append(rec.stamp(r.msg) if hasattr(r.msg, 'header') else r.log_time)
            modes.append(str(entries.get('mode', '?')))
            cut = entries.get('motors_cut')
            if cut is None and 'motors_enabled' in entries:
                cut = not _truthy(entries['motors_enabled'])
            cuts.append(None if cut is None else _truthy(cut))
        names = sorted(set(modes))
        ax.step(times, [names.index(m) for m in modes], where='post', label='mode')
        ax.set_yticks(range(len(names)), names)
        cut_times = [t for t, c in zip(times, cuts) if c]
        if cut_times:
            ax.plot(cut_times, [-0.3] * len(cut_times), 'r|', ms=8, label='motors cut')
            ax.legend(loc='upper right', fontsize=8)
    ax.set_ylabel('controller')
    ax.set_xlabel('sim time [s]')


def run(recording: str, output_png: str, title: str | None = None,
        events: list | None = None) -> str:
    """Write the figure of ``recording`` to ``output_png``; returns the PNG path.

    ``events``: optional [(time, label)] drawn as vertical lines (switches, pushes, kills).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    data = rec.load(recording)
    fig, axes = plt.subplots(5, 1, figsize=FIGSIZE, sharex=True)
    ax_tilt, ax_bias, ax_duty, ax_travel, ax_mode = axes
    _plot_tilt(ax_tilt, data, rec.channel_types(recording))
    _plot_bias(ax_bias, data)
    _plot_duty(ax_duty, data)
    _plot_travel(ax_travel, data)
    _plot_mode(ax_mode, data)
    for t, label in events or []:
        for ax in axes:
            ax.axvline(t, color='C3', lw=0.8, ls=':')
        ax_tilt.annotate(label, (t, 0), fontsize=7, rotation=90, color='C3')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or os.path.basename(recording))
    fig.tight_layout()
    out_dir = os.path.dirname(os.path.abspath(output_png))
    os.makedirs(out_dir, exist_ok=True)
    fig.savefig(output_png, dpi=DPI)
    plt.close(fig)
    return output_png


def _truthy(value) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ('1', 'true', 'yes', 'on')
    return bool(value)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description='Plot a balancebot MCAP recording to a PNG.')
    p.add_argument('recording',
                   help='recording of scripts/balance.py --record (its bag folder or MCAP file)')
    p.add_argument('output_png', help='PNG to write')
    p.add_argument('--title', help='figure title (default: the recording file name)')
    args = p.parse_args(argv)
    print(run(args.recording, args.output_png, title=args.title))
    return 0


if __name__ == '__main__':
    sys.exit(main())
