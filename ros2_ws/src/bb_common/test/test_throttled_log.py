"""bb_common.throttled_log: once per period per call site, decided before the logger is called."""

from bb_common.throttled_log import ThrottledLogger


class FakeLogger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))

    def info(self, text):
        self.lines.append(('info', text))


def test_once_per_period_per_call_site_on_its_clock():
    now = [100.0]
    fake = FakeLogger()
    log = ThrottledLogger(fake, clock=lambda: now[0])

    def site_a(i):
        log.warning(f'a {i}', 5.0)

    def site_b(i):
        log.error(f'b {i}', 1.0)

    for i in range(10):              # 10 calls within 0.9 s
        site_a(i)
        site_b(i)
        now[0] += 0.1
    assert fake.lines == [('warning', 'a 0'), ('error', 'b 0')]   # each site once
    now[0] = 101.0                   # b's second is due, a's not before 105
    site_a(10)
    site_b(10)
    now[0] = 105.0
    site_a(11)
    assert fake.lines[2:] == [('error', 'b 10'), ('warning', 'a 11')]
    assert log.suppressed == 19
    for _ in range(2):               # period 0: every call goes out
        log.info('info', 0.0)
    assert fake.lines[-2:] == [('info', 'info'), ('info', 'info')]
