"""Unit tests of bb_kalman.joint_match: which encoder reading an IMU sample takes, and when."""

import pytest

from bb_kalman.joint_match import MAX_AGE_NS, RESET_JUMP_NS, JointMatcher

MS = 1_000_000
T0 = 10_000 * MS


def test_a_reading_that_comes_first_is_its_samples_with_age_zero():
    m = JointMatcher()
    assert m.add(T0, 0.1) is None                    # no sample stepped yet: kept
    assert m.for_sample(T0) == (0.1, 0.0)
    assert m.for_sample(T0 + 5 * MS) is None         # used once only
    assert m.has(T0) and not m.has(T0 + 5 * MS)


def test_a_reading_after_its_sample_is_returned_to_be_used_late_once():
    m = JointMatcher()
    assert m.for_sample(T0) is None                  # the sample goes without it
    assert m.add(T0, 0.2) == (0.2, 0.0)              # ... and it is used when it comes
    assert m.for_sample(T0 + 5 * MS) is None         # not again
    # two samples stepped before the first reading comes: the older reading is aged
    assert m.for_sample(T0 + 10 * MS) is None
    assert m.for_sample(T0 + 15 * MS) is None
    late = m.add(T0 + 10 * MS, 0.3)
    assert late[0] == 0.3 and late[1] == pytest.approx(0.005)
    assert m.add(T0 + 5 * MS, 0.25) is None          # older than one used: out of order


def test_a_driver_with_its_own_clock_gives_the_newest_reading_before_the_sample():
    m = JointMatcher()
    m.add(T0 + 1 * MS, 0.1)
    m.add(T0 + 6 * MS, 0.2)
    m.add(T0 + 11 * MS, 0.3)                         # read after the sample: waits
    phi, age = m.for_sample(T0 + 8 * MS)
    assert phi == 0.2 and age == pytest.approx(0.002)
    phi, age = m.for_sample(T0 + 13 * MS)
    assert phi == 0.3 and age == pytest.approx(0.002)


def test_readings_older_than_max_age_are_not_used():
    m = JointMatcher(max_age_ns=10 * MS)
    m.add(T0, 0.1)
    assert m.for_sample(T0 + 11 * MS) is None
    m = JointMatcher(max_age_ns=10 * MS)
    m.for_sample(T0 + 11 * MS)
    assert m.add(T0, 0.1) is None                    # too old to be used late
    assert JointMatcher().max_age_ns == MAX_AGE_NS


def test_flowing_and_a_jump_back_in_time():
    m = JointMatcher()
    assert not m.flowing(T0, 100 * MS)               # nothing heard
    m.add(T0, 0.1)
    assert m.flowing(T0 + 100 * MS, 100 * MS) and not m.flowing(T0 + 101 * MS, 100 * MS)
    assert not m.flowing(T0 - RESET_JUMP_NS - 1, 100 * MS)       # from a later episode
    m.for_sample(T0)
    back = T0 - 2 * RESET_JUMP_NS                    # a sim reset: stamps start again
    assert m.add(back, 0.5) is None and m.for_sample(back) == (0.5, 0.0)
    assert not m.has(T0)


def test_bad_construction_is_refused():
    with pytest.raises(ValueError, match='max_age_ns'):
        JointMatcher(max_age_ns=-1)
    with pytest.raises(ValueError, match='history'):
        JointMatcher(history=0)
