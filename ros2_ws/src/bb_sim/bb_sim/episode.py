"""The sim's episode: hold and release, pushes, falls, the command timeout (no rclpy, no pybullet).

``sim_node`` and the batch path (``bb_bringup.batch``) run the same :class:`Episode` over their
:class:`~bb_sim.plant.Plant`; the node adds only what is ROS (parameters, readiness topics,
services, logging). Its release rule is :class:`ReleaseGate`:

A person holds a real robot still until its IMU is calibrated and the controller is running,
then lets go. The sim does the same: the body is held at ``initial_tilt`` from the start of an
episode until every party it waits for (by default the estimator and the controller, through
their ``~/ready`` topics, see :mod:`bb_common.readiness`) is ready, then for ``release_time``
more, then released. Times are episode times [s] (0 at the start or reset of an episode): the
stamp of the sample at which a party became ready, so that a lockstep run releases at the same
sample however late the message arrives (as long as it arrives within ``release_time``).

With no party to wait for the body is released at ``release_time``, as before the handshake.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
from typing import Callable, Iterable, Sequence


class ReleaseGate:
    """The release rule of one episode.

    Parameters
    ----------
    release_time : float
        s held after the last party became ready (>= 0).
    parties : iterable of str
        Names of what the release waits for (topics in the sim node, roles on the batch path).
    """

    def __init__(self, release_time: float, parties: Iterable[str] = ()):
        if not release_time >= 0.0:
            raise ValueError(f'release_time must be >= 0, got {release_time!r}')
        self.release_time = float(release_time)
        self.parties = tuple(parties)
        self.reset()

    def reset(self) -> None:
        """A new episode: nobody is ready yet, the body is held."""
        self._ready_at: dict[str, float | None] = dict.fromkeys(self.parties)
        self._why: dict[str, str] = dict.fromkeys(self.parties, 'not heard yet')
        self.released_at: float | None = None

    @property
    def holds(self) -> bool:
        """Whether the body is held at the start of the episode (released later)."""
        return bool(self.parties) or self.release_time > 0.0

    def update(self, party: str, ready: bool, t: float, why: str = '') -> None:
        """``party`` is ready (or not, because ``why``) as of episode time ``t`` [s].

        Readiness that started before this episode counts from its start (t clipped to 0); a
        party that stops being ready before the release delays it again. A party the gate does
        not wait for is ignored.
        """
        if party not in self._ready_at:
            return
        if ready:
            if self._ready_at[party] is None:
                self._ready_at[party] = max(0.0, float(t))
            self._why[party] = ''
        else:
            self._ready_at[party] = None
            self._why[party] = why or 'not ready'

    def waiting_for(self) -> dict[str, str]:
        """``{party: why}`` of the parties not ready yet (empty when all are)."""
        return {p: self._why[p] for p, t in self._ready_at.items() if t is None}

    def release_at(self) -> float | None:
        """Episode time of the release, or None while some party is not ready."""
        if any(t is None for t in self._ready_at.values()):
            return None
        return max(self._ready_at.values(), default=0.0) + self.release_time

    def due(self, t: float, half_period: float = 0.0) -> bool:
        """Whether a held body is to be released at episode time ``t`` (within half a period)."""
        if self.released_at is not None:
            return False
        at = self.release_at()
        return at is not None and t >= at - half_period

    def mark_released(self, t: float) -> None:
        self.released_at = float(t)

    def describe(self) -> str:
        """What the hold waits for, for a status or a progress line."""
        if self.released_at is not None:
            return f'released at {self.released_at:.3f} s'
        waiting = self.waiting_for()
        if waiting:
            return 'held: waiting for ' + '; '.join(f'{p} ({why})' for p, why in waiting.items())
        return f'held: ready, release at {self.release_at():.3f} s'


def stamp_ns(step_count: int, physics_rate: float, offset_ns: int = 0) -> int:
    """Sim time [ns] after ``step_count`` physics steps of an episode starting at ``offset_ns``."""
    return offset_ns + int(round(step_count * 1.0e9 / physics_rate))


@dataclasses.dataclass(frozen=True)
class Push:
    """A horizontal impulse [N s] (+x forward) at ``height`` [m] above the axle, at episode
    time ``t`` [s]."""

    t: float
    impulse: float
    height: float = 0.1


@dataclasses.dataclass(frozen=True)
class EpisodeSettings:
    """What an episode does (SI units; the sim node's parameters of the same names).

    ``rig`` ``(profile, amplitude, period)``: rig mode (axle in the air, tilt driven from the
    start; with ``rig_hold`` held still at 0 until ``release_time``, then driven); None:
    balance mode, held at ``initial_tilt`` until the :class:`ReleaseGate` lets go. ``pushes``
    are applied at their episode times (a push of impulse 0 is skipped). ``fall_angle``: a
    released body (balance mode) beyond it has fallen; with ``auto_reset`` the episode asks
    for a reset once it has lain there ``auto_reset_delay``. ``command_timeout``: the duty is
    0 once the last command is older.
    """

    initial_tilt: float = 0.0
    release_time: float = 0.3
    rig: tuple | None = None
    rig_hold: bool = False
    pushes: Sequence[Push] = ()
    command_timeout: float = 0.1
    fall_angle: float = 0.785
    auto_reset: bool = False
    auto_reset_delay: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'pushes', tuple(sorted(self.pushes, key=lambda p: p.t)))


def _no_note(level: str, text: str) -> None:
    pass


class Episode:
    """One sim's episodes over a plant: call :meth:`start`, then per sensor period
    :meth:`before_period`, the sample (:meth:`stamp`), :meth:`observe` its tilt, and
    :meth:`command` for the duty of each physics step; :meth:`take_command` (or, when the
    physics of its moment is not computed yet, :meth:`queue_command`) for each valid
    ``/wheel_pwm``.

    Parameters
    ----------
    plant : bb_sim.plant.Plant
        Or anything with its ``reset``, ``hold``, ``held``, ``set_rig``, ``push``, ``t``,
        ``dt``, ``step_count``, ``physics_rate`` and ``sensor_rate``.
    gate : ReleaseGate
        The release rule (the node updates its parties from another thread, under ``lock``).
    settings : EpisodeSettings
        Read at every use: assign a new one to change them at run time.
    note : callable, optional
        ``note(level, text)``: what a node logs; level ``'info'``, ``'warn'`` or
        ``'timeout'`` (a command timeout: a warning that may repeat, to be throttled).
    """

    def __init__(self, plant, gate: ReleaseGate, settings: EpisodeSettings,
                 note: Callable[[str, str], None] | None = None, lock=None):
        self.plant = plant
        self.gate = gate
        self.settings = settings
        self.note = note or _no_note
        self.lock = lock if lock is not None else contextlib.nullcontext()
        self.counters = dict(pushes=0, falls=0, auto_resets=0, command_timeouts=0)
        self.offset_ns = 0
        self._started = False
        self._command = ((0.0, 0.0), None)       # (duty, sim time ns of the command)
        self._queued = collections.deque()       # (duty, sim time ns it acts from), in order

    # ------------------------------------------------------------------ episode
    def start(self, last_sample_ns: int | None = None) -> None:
        """A new episode: the plant back to its initial state, held (or the rig started),
        pushes re-armed, no command. After ``last_sample_ns`` (the previous episode's last
        sample) the new episode's first sample comes one period later: sim time never runs
        backwards."""
        plant, cfg = self.plant, self.settings
        if last_sample_ns is not None:
            self.offset_ns = last_sample_ns + int(round(1e9 / plant.sensor_rate))
        self._rig_pending = False
        if cfg.rig is not None:
            plant.reset(0.0)
            if cfg.rig_hold and cfg.release_time > 0.0:
                plant.hold(True)
                self._rig_pending = True
            else:
                plant.set_rig(*cfg.rig)
        else:
            plant.reset(cfg.initial_tilt)
            with self.lock:
                self.gate.release_time = cfg.release_time
                holds = self.gate.holds
                if not holds:
                    self.gate.mark_released(0.0)      # never held: free from the start
            plant.hold(holds)
        self._next_push = 0
        self._fallen_since = None        # episode time the released body fell [s]
        self.fell_at = None              # episode time of this episode's first fall [s]
        self._reset_asked = False
        self.clear_command()

    def stamp(self) -> int:
        """Sim time [ns] of the plant's present state."""
        return stamp_ns(self.plant.step_count, self.plant.physics_rate, self.offset_ns)

    def before_period(self, request: Push | None = None) -> None:
        """At a sensor period boundary: a held rig's start or the release when due, then the
        pushes due (and ``request``, a push asked for now, e.g. by a service)."""
        plant, cfg = self.plant, self.settings
        half = 0.5 * plant.dt
        if self._rig_pending and plant.t >= cfg.release_time - half:
            plant.hold(False)
            self._rig_pending = False
            plant.set_rig(*cfg.rig)
        elif plant.held and self._release_due(half):
            plant.hold(False)
            self.note('info', f'released at episode time {plant.t:.3f} s (sim time '
                              f'{self.stamp() * 1e-9:.3f} s), {cfg.release_time:g} s after '
                              f'the graph was ready')
        pushes = cfg.pushes
        due = []
        while self._next_push < len(pushes) and plant.t >= pushes[self._next_push].t - half:
            due.append(pushes[self._next_push])
            self._next_push += 1
        for push in due + ([] if request is None else [request]):
            if push.impulse != 0.0:
                plant.push(push.impulse, push.height)
                self.counters['pushes'] += 1
                self.note('info', f'push {push.impulse:g} N s at {push.height:g} m, sim time '
                                  f'{self.stamp() * 1e-9:.3f} s')

    def _release_due(self, half: float) -> bool:
        with self.lock:
            gate = self.gate
            gate.release_time = self.settings.release_time
            due = gate.due(self.plant.t, half)
            if due:
                gate.mark_released(self.plant.t)
        return due

    def observe(self, tilt: float) -> bool:
        """The true ``tilt`` [rad] of the sample just taken; True when the episode asks for a
        reset (``auto_reset``, once per episode)."""
        plant, cfg = self.plant, self.settings
        if cfg.rig is not None or plant.held or self.gate.released_at is None:
            return False
        t = plant.t
        if abs(tilt) <= cfg.fall_angle:
            self._fallen_since = None
            return False
        if self._fallen_since is None:
            self._fallen_since = t
            if self.fell_at is None:
                self.fell_at = t
                self.counters['falls'] += 1
                self.note('warn', f'fell: tilt {tilt:.3f} rad at episode time {t:.3f} s (sim '
                                  f'time {self.stamp() * 1e-9:.3f} s); falls so far: '
                                  f'{self.counters["falls"]}')
        if cfg.auto_reset and not self._reset_asked and \
                t - self._fallen_since >= cfg.auto_reset_delay - 0.5 * plant.dt:
            self._reset_asked = True
            self.counters['auto_resets'] += 1
            self.note('info', f'auto-reset {self.counters["auto_resets"]} after the fall')
            return True
        return False

    # ------------------------------------------------------------------ commands
    def take_command(self, duty: tuple, now_ns: int) -> None:
        """A valid command ``(left, right)`` received at sim time ``now_ns``."""
        self._command = ((float(duty[0]), float(duty[1])), now_ns)

    def queue_command(self, duty: tuple, at_ns: int) -> None:
        """A valid command that acts from sim time ``at_ns`` on: :meth:`command` takes it at
        the first step of that time or later. For a command that arrives before the physics
        of its moment is computed (a real-time sim steps a period at its end); call it from one
        thread, in the order of ``at_ns``."""
        self._queued.append(((float(duty[0]), float(duty[1])), at_ns))

    def stamp_after(self, steps: int) -> int:
        """Sim time [ns] ``steps`` physics steps after the plant's present state."""
        return stamp_ns(self.plant.step_count + steps, self.plant.physics_rate, self.offset_ns)

    def clear_command(self) -> None:
        """No command: motors off, not counted as a timeout; queued commands dropped."""
        self._queued.clear()
        self._command = ((0.0, 0.0), None)
        self._timed_out = True

    def command(self, now_ns: int) -> tuple:
        """The duty ``(left, right)`` to apply at sim time ``now_ns``: the last valid command,
        zero once it is older than ``command_timeout`` (counted once per timeout)."""
        queued = self._queued
        while queued and queued[0][1] <= now_ns:
            self._command = queued.popleft()
        duty, at = self._command
        if at is None:
            return 0.0, 0.0
        if (now_ns - at) * 1e-9 > self.settings.command_timeout:
            if not self._timed_out:
                self._timed_out = True
                self.counters['command_timeouts'] += 1
                self.note('timeout', f'no valid /wheel_pwm for more than '
                                  f'{self.settings.command_timeout:g} s: motors off')
            return 0.0, 0.0
        self._timed_out = False
        return duty
