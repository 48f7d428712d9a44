"""The sim-episode announcement and the /joint_states check (bb_common.episode, .joint_states)."""

import math

from bb_common import episode as episodes
from bb_common.joint_states import joint_state_error, wheel_means
from bb_common.readiness import Readiness, from_message, to_message

WHEELS = ['left_wheel_joint', 'right_wheel_joint']


def test_the_first_episode_is_adopted_a_new_one_restarts_and_older_samples_are_old():
    tr = episodes.EpisodeTracker()
    assert not tr.is_old(0)                       # no sim heard: nothing is old (a real robot)
    assert not tr.heard(episodes.Episode(3, 5_000_000_000, 'reset'))   # joined late: adopt
    assert tr.number == 3 and tr.restarts == 0
    assert not tr.heard(episodes.Episode(3, 5_000_000_000))          # the same again
    assert tr.is_old(4_995_000_000) and not tr.is_old(5_000_000_000)
    assert tr.heard(episodes.Episode(4, 9_000_000_000, 'auto_reset'))
    assert tr.restarts == 1 and tr.is_old(8_000_000_000) and tr.old_samples == 2
    assert tr.heard(episodes.Episode(0, 0, 'start'))        # a sim started again
    assert not tr.heard(None)


def test_episode_and_readiness_messages_round_trip():
    ep = episodes.Episode(7, 12_345_000_000, 'reset')
    assert episodes.from_message(episodes.to_message(ep)) == ep
    st = Readiness(False, 12_345_000_000, 'new episode 7: calibrating', 7)
    assert from_message(to_message('/tilt_estimator', st)) == st
    legacy = Readiness(True, 5, 'estimating')             # a node that does not follow episodes
    assert from_message(to_message('/x', legacy)).episode is None


def test_joint_state_check_names_the_reason():
    assert joint_state_error(WHEELS, [0.1, 0.2], [0.0, 1.0]) is None
    assert joint_state_error(WHEELS[::-1] + ['caster'], [1, 2, 3], [0, 0, 0]) is None
    assert joint_state_error(WHEELS, [0.1], [0.0, 1.0]) == 'length_mismatch'
    assert joint_state_error(WHEELS, [0.1, 0.2], [0.0]) == 'length_mismatch'
    assert joint_state_error(WHEELS, [0.1, 0.2], [], need_velocity=False) is None
    assert joint_state_error(['a', 'b'], [0.1, 0.2], [0.0, 0.0]) == 'unknown_names'
    assert joint_state_error(WHEELS, [math.nan, 0.2], [0.0, 0.0]) == 'nonfinite'
    assert joint_state_error(WHEELS, [0.1, 0.2], [0.0, math.inf]) == 'nonfinite'
    assert wheel_means(WHEELS[::-1], [1.0, 3.0], [2.0, 4.0]) == (2.0, 3.0)
