"""The throttled log: one line per period, a count of what it held back, and cheap when
holding back (the reason it exists: rclpy's own throttle costs ~0.2 ms per call)."""
import time

from ftc_common.throttle import Throttled


def test_one_line_per_period_with_the_count_held_back():
    lines = []
    log = Throttled(lines.append, period=0.2)
    for i in range(50):
        log(f'dropped {i}')
    assert lines == ['dropped 0'] and log.held_back == 49
    time.sleep(0.25)
    log('dropped 50')
    assert lines[1] == 'dropped 50 (+49 like it in the last 0.2 s)' and log.held_back == 0


def test_holding_back_is_cheap():
    log = Throttled(lambda m: None, period=60.0)
    log('first')
    n, t0 = 20000, time.perf_counter()
    for _ in range(n):
        log('held back')
    # rclpy's throttle_duration_sec takes ~200 us per call here; a bound 20x below it
    assert (time.perf_counter() - t0) / n < 10e-6
