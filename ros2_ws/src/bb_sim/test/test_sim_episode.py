"""The hold-until-ready rule (bb_sim.episode.ReleaseGate)."""

import pytest

from bb_sim.episode import ReleaseGate


def test_released_release_time_after_the_last_party_is_ready():
    g = ReleaseGate(0.3, ('estimator', 'controller'))
    assert g.holds and g.release_at() is None
    assert g.waiting_for() == {'estimator': 'not heard yet', 'controller': 'not heard yet'}
    g.update('estimator', False, 0.1, 'calibrating')
    g.update('estimator', True, 0.26)
    assert g.release_at() is None and list(g.waiting_for()) == ['controller']
    assert not g.due(10.0)
    g.update('controller', True, 0.27)
    assert g.release_at() == pytest.approx(0.57)
    assert not g.due(0.56) and g.due(0.568, half_period=0.0025) and g.due(0.571)
    g.update('controller', True, 0.5)          # still ready: the first time counts
    assert g.release_at() == pytest.approx(0.57)
    g.mark_released(0.57)
    assert not g.due(1.0) and g.describe() == 'released at 0.570 s'


def test_a_party_that_stops_being_ready_holds_again():
    g = ReleaseGate(0.3, ('estimator',))
    g.update('estimator', True, 0.2)
    g.update('estimator', False, 0.3, 'calibrating')
    assert g.release_at() is None and 'estimator (calibrating)' in g.describe()
    g.update('estimator', True, 0.6)
    assert g.release_at() == pytest.approx(0.9)


def test_a_new_episode_forgets_and_earlier_readiness_counts_from_its_start():
    g = ReleaseGate(0.3, ('estimator',))
    g.update('estimator', True, 0.2)
    g.mark_released(0.5)
    g.reset()
    assert g.released_at is None and g.release_at() is None
    g.update('estimator', True, -4.0)          # ready since before the reset
    assert g.release_at() == pytest.approx(0.3)


def test_without_parties_it_is_the_fixed_release():
    assert ReleaseGate(0.3).release_at() == 0.3 and ReleaseGate(0.3).holds
    assert not ReleaseGate(0.0).holds and ReleaseGate(0.0).due(0.0)
    ReleaseGate(0.3).update('anyone', True, 0.0)      # not waited for: ignored
    with pytest.raises(ValueError):
        ReleaseGate(-1.0)
