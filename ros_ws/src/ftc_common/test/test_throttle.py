"""The throttled log: one line per period, a count of what it held back, and cheap when
holding back (the reason it exists: rclpy's own throttle inspects the caller's frame, ~0.2 ms
per call). The cost itself is a figure, printed by bench/throttle.py; what is asserted here is
what makes it cheap: a held-back call reads the clock once and calls nothing else."""
from ftc_common import throttle
from ftc_common.throttle import Throttled


class FakeClock:
    def __init__(self):
        self.now, self.reads = 100.0, 0

    def __call__(self):
        self.reads += 1
        return self.now


def test_one_line_per_period_with_the_count_held_back(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(throttle.time, 'monotonic', clock)
    lines = []
    log = Throttled(lines.append, period=0.2)
    for i in range(50):
        log(f'dropped {i}')
        clock.now += 0.001
    assert lines == ['dropped 0'] and log.held_back == 49
    clock.now = 100.0 + 0.2  # the period is over
    log('dropped 50')
    assert lines[1] == 'dropped 50 (+49 like it in the last 0.2 s)' and log.held_back == 0


def test_holding_back_reads_the_clock_once_and_calls_nothing(monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(throttle.time, 'monotonic', clock)
    calls = []
    log = Throttled(calls.append, period=60.0)
    log('first')
    reads = clock.reads
    for _ in range(1000):
        log('held back')
    assert calls == ['first'] and log.held_back == 1000
    assert clock.reads - reads == 1000
