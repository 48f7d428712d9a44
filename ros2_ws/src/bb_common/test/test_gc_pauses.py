"""bb_common.gc_pauses: the frozen start-up and the timed collections."""

import gc

import pytest

from bb_common import gc_pauses


@pytest.fixture
def unfrozen():
    yield
    gc.unfreeze()


def test_freeze_takes_everything_alive_out_of_the_collectors_walk(unfrozen):
    keep = [[i] for i in range(2000)]          # containers the collector tracks
    assert any(o is keep for o in gc.get_objects())
    frozen = gc_pauses.freeze()
    assert frozen == gc.get_freeze_count() >= len(keep)
    # A full collection now walks only what was made after the freeze.
    walked = gc.get_objects()
    assert not any(o is keep for o in walked)
    after = [[i] for i in range(10)]
    assert any(o is after for o in gc.get_objects())
    assert keep[1999] == [1999]                 # still alive: frozen, not freed


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_monitor_times_each_collection_by_generation_and_counts_the_slow_ones():
    clock = FakeClock()
    seen = []
    mon = gc_pauses.PauseMonitor(slow=0.01, clock=clock, on_slow=lambda g, s: seen.append((g, s)))
    for gen, took in ((0, 0.0001), (2, 0.018), (1, 0.002), (2, 0.004)):
        mon('start', {'generation': gen})
        clock.t += took
        mon('stop', {'generation': gen, 'collected': 0, 'uncollectable': 0})
    assert mon.counts == [1, 1, 2]
    assert mon.longest == pytest.approx([0.0001, 0.002, 0.018])
    assert mon.slow_count == 1
    assert len(seen) == 1 and seen[0][0] == 2 and seen[0][1] == pytest.approx(0.018)
    assert mon.summary() == {'gc_collections': [1, 1, 2], 'gc_longest_ms': [0.1, 2.0, 18.0],
                             'gc_slow': 1}


def test_monitor_ignores_a_stop_without_its_start():
    mon = gc_pauses.PauseMonitor(clock=FakeClock())
    mon('stop', {'generation': 2})
    assert mon.counts == [0, 0, 0]


def test_monitor_installed_sees_the_real_collector():
    mon = gc_pauses.PauseMonitor().install()
    try:
        assert mon in gc.callbacks
        gc.collect()
        assert mon.counts[2] >= 1 and mon.longest[2] > 0
    finally:
        mon.uninstall()
    assert mon not in gc.callbacks
    mon.uninstall()                             # twice is harmless


@pytest.mark.parametrize('slow', [0, -1, 'x'])
def test_monitor_refuses_a_threshold_that_is_not_a_positive_number(slow):
    with pytest.raises(ValueError, match='slow must be'):
        gc_pauses.PauseMonitor(slow=slow)
