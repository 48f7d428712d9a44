"""The sim's episode (bb_sim.episode.Episode) and pacing (bb_sim.loop_timing.Pacer), over a
stand-in plant: no pybullet, no graph."""

from __future__ import annotations

import pytest

from bb_sim.episode import Episode, EpisodeSettings, Push, ReleaseGate, stamp_ns
from bb_sim.loop_timing import Pacer

PHYSICS, SENSOR = 1000.0, 200.0


class FakePlant:
    """What Episode uses of bb_sim.plant.Plant, recording the calls."""

    def __init__(self):
        self.physics_rate, self.sensor_rate = PHYSICS, SENSOR
        self.dt = 1.0 / PHYSICS
        self.steps_per_sample = int(PHYSICS / SENSOR)
        self.calls = []
        self.reset()

    @property
    def t(self):
        return self.step_count * self.dt

    def reset(self, initial_tilt=0.0):
        self.step_count, self.held, self.tilt = 0, False, initial_tilt
        self.calls.append(('reset', initial_tilt))

    def hold(self, held):
        self.held = bool(held)
        self.calls.append(('hold', self.held, round(self.t, 6)))

    def set_rig(self, *rig):
        self.calls.append(('rig', rig, round(self.t, 6)))

    def push(self, impulse, height):
        self.calls.append(('push', impulse, height, round(self.t, 6)))

    def period(self):
        self.step_count += self.steps_per_sample


def run(episode, plant, periods, ready=None, tilt=lambda t: 0.0):
    """``periods`` sensor periods; ``ready``: {party: episode time it says ready}."""
    resets = []
    for _ in range(periods):
        for party, at in (ready or {}).items():
            if plant.t >= at - 1e-9:
                episode.gate.update(party, True, at)
        episode.before_period()
        if episode.observe(tilt(plant.t)):
            resets.append(round(plant.t, 6))
        plant.period()
    return resets


def test_stamps_are_the_physics_steps_in_integer_nanoseconds():
    assert stamp_ns(3, 1000.0) == 3_000_000 and stamp_ns(1, 3000.0, 7) == 333_340
    plant = FakePlant()
    ep = Episode(plant, ReleaseGate(0.3), EpisodeSettings())
    ep.start()
    plant.period()
    assert ep.stamp() == 5_000_000
    ep.start(last_sample_ns=ep.stamp())       # a reset: one period after the last sample
    assert ep.offset_ns == 10_000_000 and ep.stamp() == 10_000_000


def test_held_until_release_time_after_the_last_party_is_ready():
    plant = FakePlant()
    ep = Episode(plant, ReleaseGate(0.3, ('estimator', 'controller')),
                 EpisodeSettings(initial_tilt=0.1, release_time=0.3))
    ep.start()
    assert plant.calls[-2:] == [('reset', 0.1), ('hold', True, 0.0)]
    run(ep, plant, 200, ready={'estimator': 0.25, 'controller': 0.26})
    assert [c for c in plant.calls if c[0] == 'hold'][-1] == ('hold', False, 0.56)
    assert ep.gate.released_at == pytest.approx(0.56)


def test_without_a_hold_the_body_is_free_from_the_start():
    plant = FakePlant()
    ep = Episode(plant, ReleaseGate(0.0), EpisodeSettings(release_time=0.0))
    ep.start()
    assert plant.calls[-1] == ('hold', False, 0.0) and ep.gate.released_at == 0.0


def test_pushes_at_their_times_in_order_and_a_request_at_once():
    plant = FakePlant()
    pushes = [Push(0.5, 0.3, 0.1), Push(0.2, -0.1, 0.2), Push(0.3, 0.0)]   # 0: skipped
    ep = Episode(plant, ReleaseGate(0.0), EpisodeSettings(release_time=0.0, pushes=pushes))
    ep.start()
    run(ep, plant, 120)                          # up to 0.595 s
    ep.before_period(request=Push(plant.t, 1.0, 0.15))
    assert [c for c in plant.calls if c[0] == 'push'] == [
        ('push', -0.1, 0.2, 0.2), ('push', 0.3, 0.1, 0.5), ('push', 1.0, 0.15, 0.6)]
    assert ep.counters['pushes'] == 3
    ep.start()                                  # a new episode re-arms the schedule
    run(ep, plant, 41)
    assert sum(c[0] == 'push' for c in plant.calls) == 4


def test_a_held_rig_starts_its_profile_at_release_time():
    plant = FakePlant()
    ep = Episode(plant, ReleaseGate(0.3), EpisodeSettings(rig=('sine', 0.2, 1.0),
                                                          rig_hold=True, release_time=0.3))
    ep.start()
    run(ep, plant, 100, tilt=lambda t: 1.0)    # rig mode: never a fall
    assert ('rig', ('sine', 0.2, 1.0), 0.3) in plant.calls and ep.fell_at is None


def test_command_timeout_zeroes_the_duty_and_counts_each_timeout_once():
    ep = Episode(FakePlant(), ReleaseGate(0.0), EpisodeSettings(command_timeout=0.1))
    ep.start()
    assert ep.command(0) == (0.0, 0.0)
    ep.take_command((0.2, 0.3), 1_000_000_000)
    assert ep.command(1_100_000_000) == (0.2, 0.3)           # exactly 0.1 s: still applied
    assert ep.command(1_100_000_001) == (0.0, 0.0)
    assert ep.command(1_200_000_000) == (0.0, 0.0) and ep.counters['command_timeouts'] == 1
    ep.take_command((0.1, 0.1), 2_000_000_000)
    assert ep.command(2_000_000_000) == (0.1, 0.1)
    assert ep.command(3_000_000_000) == (0.0, 0.0) and ep.counters['command_timeouts'] == 2
    ep.clear_command()
    assert ep.command(3_000_000_000) == (0.0, 0.0) and ep.counters['command_timeouts'] == 2


def test_a_queued_command_acts_from_its_time_in_the_order_received():
    """Real time: a command that arrives before the physics of its moment is computed acts
    from the first step at or after its time; one queued for a later step waits."""
    ep = Episode(FakePlant(), ReleaseGate(0.0), EpisodeSettings(command_timeout=0.1))
    ep.start()
    ep.take_command((0.1, 0.1), 0)
    ep.queue_command((0.2, 0.3), 1_300_000)          # arrived 1.3 ms into the period
    ep.queue_command((0.4, 0.5), 3_000_000)          # and another exactly at a step's time
    steps = [ep.command(t) for t in range(0, 5_000_000, 1_000_000)]
    assert steps == [(0.1, 0.1), (0.1, 0.1), (0.2, 0.3), (0.4, 0.5), (0.4, 0.5)]
    # the timeout counts from the command's own time, not from when it was queued
    assert ep.command(103_000_000) == (0.4, 0.5)
    assert ep.command(103_000_001) == (0.0, 0.0) and ep.counters['command_timeouts'] == 1
    ep.queue_command((0.6, 0.6), 200_000_000)
    ep.clear_command()                                # a reset drops what was queued
    assert ep.command(300_000_000) == (0.0, 0.0)
    ep.queue_command((-0.2, 0.2), 400_000_000)
    assert ep.command(399_999_999) == (0.0, 0.0) and ep.command(400_000_000) == (-0.2, 0.2)
    assert ep.stamp_after(0) == ep.stamp() and ep.stamp_after(5) == ep.stamp() + 5_000_000


def test_the_pace_maps_a_wall_time_to_the_sim_time_due_then():
    """sim_ns_at is delay's inverse: the sim time a wall time is due at, at any factor."""
    pacer = Pacer(2.0, wall=10.0, sim_ns=1_000_000_000)
    assert pacer.sim_ns_at(10.0) == 1_000_000_000
    assert pacer.sim_ns_at(10.25) == 1_500_000_000
    for sim_ns in (1_000_000_000, 1_004_000_000, 3_000_000_000):
        wall = 9.0 + pacer.delay(9.0, sim_ns)       # from before the start: never too early
        assert abs(pacer.sim_ns_at(wall) - sim_ns) <= 1
    pacer.set_factor(0.5, 11.0, 2_000_000_000)       # a new pace restarts the reference
    assert pacer.sim_ns_at(13.0) == 3_000_000_000
    assert Pacer(0.0).sim_ns_at(5.0) is None         # as fast as possible: no clock to map to


def test_a_released_body_beyond_fall_angle_falls_once_and_auto_resets_after_the_delay():
    plant = FakePlant()
    notes = []
    ep = Episode(plant, ReleaseGate(0.1), EpisodeSettings(
        release_time=0.1, fall_angle=0.5, auto_reset=True, auto_reset_delay=0.2),
        note=lambda level, text: notes.append(level))
    ep.start()
    # beyond the fall angle while held (0 - 0.1 s): not a fall; from 0.3 s on: fallen
    resets = run(ep, plant, 200, tilt=lambda t: 1.0 if t < 0.1 or t >= 0.3 else 0.0)
    assert ep.fell_at == pytest.approx(0.3) and ep.counters['falls'] == 1
    assert resets == [0.5] and ep.counters['auto_resets'] == 1     # asked once
    assert 'warn' in notes


def test_the_pace_is_sim_time_over_the_rate_factor_without_catching_up():
    pacer = Pacer(2.0, wall=10.0, sim_ns=0, behind_max=0.5)
    assert pacer.delay(10.0, 1_000_000_000) == pytest.approx(0.5)       # 1 s sim at x2
    assert pacer.delay(10.4999, 1_000_000_000) == 0.0                   # < SLEEP_MIN
    assert pacer.delay(11.0, 1_000_000_000) == 0.0                      # behind: no wait
    assert pacer.slips == 0
    assert pacer.delay(11.6, 1_000_000_000) == 0.0                      # far behind:
    assert pacer.delay(11.6, 1_200_000_000) == pytest.approx(0.1)       # ... from here
    assert pacer.slips == 1 and pacer.slipped_s == pytest.approx(1.1)  # wall s behind
    pacer.set_factor(1.0, 20.0, 5_000_000_000)
    assert pacer.delay(20.0, 6_000_000_000) == pytest.approx(1.0)
    pacer.set_factor(0.0, 20.0, 6_000_000_000)
    assert pacer.delay(20.0, 9_000_000_000) == 0.0                      # as fast as it can
    with pytest.raises(ValueError):
        Pacer(-1.0)
    with pytest.raises(ValueError, match='behind_max'):
        Pacer(1.0, behind_max=0.0)


def test_a_stall_longer_than_the_catch_up_limit_slips_instead_of_bursting():
    """x1 at 1 kHz physics: after a 45 ms stall the default pacer resumes from where it is
    (one step without a wait, then paced), where catching up would run 45 steps unpaced."""
    def unpaced_steps(pacer, stall):
        wall, ns, unpaced = 0.0, 0, 0
        for k in range(200):
            ns += 1_000_000
            if k == 100:
                wall += stall                    # the process got no core for a while
            wait = pacer.delay(wall, ns)
            unpaced += wait == 0.0
            wall += max(wait, 0.0)
        return unpaced
    default = Pacer(1.0)
    assert default.behind_max == Pacer.BEHIND_MAX == 0.005
    assert unpaced_steps(default, 0.045) <= 2 and default.slips == 1
    assert default.slipped_s == pytest.approx(0.045, abs=0.002)
    catching_up = Pacer(1.0, behind_max=0.5)
    assert unpaced_steps(catching_up, 0.045) >= 44 and catching_up.slips == 0
    small = Pacer(1.0)
    assert unpaced_steps(small, 0.003) <= 4 and small.slips == 0   # jitter: caught up
