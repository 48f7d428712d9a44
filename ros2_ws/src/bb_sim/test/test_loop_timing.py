"""LoopTiming: the answer latency per sample, as the sim node measures it (no DDS here)."""

import threading

import pytest

from bb_sim.loop_timing import CSV_HEADER, LoopTiming, Wake, latencies_ms, read_log

MS = 1_000_000


def test_first_answer_after_publication_counts_later_ones_do_not(tmp_path):
    path = tmp_path / 'timing.csv'
    lt = LoopTiming(str(path))
    lt.answered(5 * MS)                       # before any sample: ignored
    lt.published(10 * MS, 0)
    lt.answered(9 * MS)                       # older than the publication: not its answer
    lt.answered(12 * MS)                      # the answer: 2 ms
    lt.answered(13 * MS)                      # a second answer: ignored
    lt.published(15 * MS, 5 * MS)             # sample 2: never answered -> missed
    lt.published(20 * MS, 10 * MS)
    lt.answered(20 * MS + 500_000)            # 0.5 ms
    w = lt.window()
    assert w['n'] == 1 and w['missed'] == 1 and w['max_ms'] == pytest.approx(2.0)
    assert w['total'] == {'samples': 2, 'answered': 1, 'missed': 1}
    lt.close()                                # finishes the open (answered) sample
    lt.close()
    rows = read_log(str(path))
    assert rows == [(0, 10 * MS, 12 * MS), (5 * MS, 15 * MS, None),
                    (10 * MS, 20 * MS, 20 * MS + 500_000)]
    assert latencies_ms(rows) == pytest.approx([2.0, 0.5])
    assert path.read_text().startswith(CSV_HEADER)


def test_window_resets_and_summarises():
    lt = LoopTiming()
    for k in range(100):
        lt.published(k * 5 * MS, k * 5 * MS)
        lt.answered(k * 5 * MS + (k + 1) * 10_000)     # 0.01 .. 1.0 ms
    lt.published(1000 * MS, 500 * MS)
    w = lt.window()
    assert w['n'] == 100 and w['missed'] == 0
    assert w['p50_ms'] == pytest.approx(0.505, abs=1e-3)
    assert w['p99_ms'] == pytest.approx(0.9901, abs=1e-3) and w['max_ms'] == pytest.approx(1.0)
    empty = lt.window()
    assert empty['n'] == 0 and empty['p50_ms'] is None and empty['total']['samples'] == 100


def test_two_threads_never_give_a_negative_or_double_answer():
    lt = LoopTiming()
    stop = threading.Event()
    clock = [0]

    def receiver():
        while not stop.is_set():
            clock[0] += 1
            lt.answered(clock[0])

    t = threading.Thread(target=receiver)
    t.start()
    try:
        for k in range(20000):
            clock[0] += 1
            lt.published(clock[0], k)
    finally:
        stop.set()
        t.join()
    lt.close()
    w = lt.window()
    assert w['total']['samples'] == 20000
    assert w['total']['answered'] + w['total']['missed'] == 20000
    assert w['n'] == w['total']['answered'] and (w['n'] == 0 or w['p50_ms'] >= 0.0)


def test_bad_log_is_refused(tmp_path):
    p = tmp_path / 'x.csv'
    p.write_text('a,b\n1,2\n')
    with pytest.raises(ValueError, match='not a loop timing log'):
        read_log(str(p))


def test_wake_is_an_event_whose_wait_clears_it():
    wake = Wake()
    assert not wake.is_set() and not wake.wait_clear(0.01)      # not set: times out
    wake.set()
    wake.set()                                                  # twice: still one wake-up
    assert wake.is_set() and wake.wait_clear(0.0)
    assert not wake.is_set() and not wake.wait_clear(0.0)       # the wait cleared it
    wake.set()
    wake.clear()
    assert not wake.wait_clear(0.0)
    woken = []
    waiter = threading.Thread(target=lambda: woken.append(wake.wait_clear(10.0)))
    waiter.start()
    wake.set()                                                  # from another thread
    waiter.join(10.0)
    assert woken == [True] and not wake.is_set()
