"""The delay line alone: release times, order, loss and jitter statistics, the bound."""
from __future__ import annotations

import numpy as np
import pytest

from netdelay_relay.delay_line import DelayLine, DelayLineError, default_max_queue


def _feed(line: DelayLine, n: int, period: float = 1e-3):
    """Push n items at a fixed period, popping as time advances; returns (item, release) pairs."""
    out = []
    t = 0.0
    for k in range(n):
        t = k * period
        line.push(k, t)
        out.extend((item, t) for item in line.pop_due(t))
    t_end = t + line.delay + line.jitter + 1.0
    while len(line):
        t = line.next_release()
        out.extend((item, t) for item in line.pop_due(t))
    assert t <= t_end
    return out


def test_exact_release_times_without_jitter():
    line = DelayLine(delay=0.5)
    for k in range(1000):
        assert line.push(k, k * 1e-4) == pytest.approx(k * 1e-4 + 0.5, abs=1e-12)
    assert line.pop_due(0.4999) == []
    assert line.pop_due(0.5) == [0]
    assert line.pop_due(0.50105) == list(range(1, 11))
    assert line.pop_due(0.6) == list(range(11, 1000))


def test_order_kept_and_nothing_lost_with_jitter():
    line = DelayLine(delay=0.5, jitter=0.05, seed=1)
    released = [item for item, _ in _feed(line, 5000)]
    assert released == list(range(5000))
    assert line.counters.released == 5000 and line.counters.dropped_by_model == 0


def test_jitter_statistics_within_tolerance():
    line = DelayLine(delay=0.5, jitter=0.05, preserve_order=False, seed=7)
    delays = np.array([line.push(k, k * 1e-3) - k * 1e-3 for k in range(20000)])
    assert delays.min() >= 0.45 and delays.max() <= 0.55
    assert abs(delays.mean() - 0.5) < 0.001               # uniform on [-j, j]: mean td
    assert abs(delays.std() - 0.05 / np.sqrt(3)) < 0.001  # and std j / sqrt(3)


def test_jitter_can_reorder_only_when_allowed():
    line = DelayLine(delay=0.5, jitter=0.2, preserve_order=False, seed=3)
    released = [item for item, _ in _feed(line, 2000)]
    assert sorted(released) == list(range(2000)) and released != list(range(2000))


def test_drop_rate_matches_probability():
    line = DelayLine(delay=0.1, drop_probability=0.2, seed=11)
    released = _feed(line, 20000)
    rate = line.counters.dropped_by_model / 20000
    assert abs(rate - 0.2) < 0.01
    assert len(released) + line.counters.dropped_by_model == 20000


def test_seeded_model_is_reproducible():
    a = DelayLine(delay=0.5, jitter=0.1, drop_probability=0.1, seed=5)
    b = DelayLine(delay=0.5, jitter=0.1, drop_probability=0.1, seed=5)
    assert [a.push(k, k * 1e-3) for k in range(500)] == [b.push(k, k * 1e-3) for k in range(500)]


def test_queue_bound_drops_oldest_and_counts():
    line = DelayLine(delay=10.0, max_queue=100)
    for k in range(250):
        line.push(k, k * 1e-3)
    assert len(line) == 100 and line.counters.dropped_by_bound == 150
    assert line.pop_due(100.0) == list(range(150, 250))
    assert default_max_queue(0.5, 0.0, 1000.0) == 1100


def test_time_going_backwards_clears_the_queue():
    line = DelayLine(delay=0.5)
    for k in range(100):
        line.push(k, 10.0 + k * 1e-3)
    line.push('after reset', 0.0)
    assert line.counters.time_resets == 1 and line.counters.cleared_by_time_reset == 100
    assert line.pop_due(0.5) == ['after reset']


@pytest.mark.parametrize('kw', [dict(delay=-1.0), dict(delay=0.1, jitter=0.2),
                                dict(drop_probability=1.5), dict(max_queue=0),
                                dict(delay=float('nan'))])
def test_invalid_models_rejected(kw):
    with pytest.raises(DelayLineError):
        DelayLine(**kw)


@pytest.mark.parametrize('jitter, drop', [(0.0, 0.0), (0.02, 0.0), (0.02, 0.3), (0.0, 0.3)])
def test_releases_drawn_at_once_are_those_of_the_pushes(jitter, drop):
    """The compiled reference loop draws every release ahead; one push at a time gives the
    same times (and drops) from the same seed."""
    arrivals = np.arange(500) * 0.001
    one = DelayLine(delay=0.05, jitter=jitter, drop_probability=drop, seed=11, max_queue=10**6)
    batch = DelayLine(delay=0.05, jitter=jitter, drop_probability=drop, seed=11)
    pushed = np.array([np.nan if (r := one.push(k, t)) is None else r
                       for k, t in enumerate(arrivals)])
    drawn = batch.draw_releases(arrivals)
    assert np.array_equal(np.isnan(pushed), np.isnan(drawn))
    assert np.array_equal(pushed[~np.isnan(pushed)], drawn[~np.isnan(drawn)])
    assert np.all(np.diff(drawn[~np.isnan(drawn)]) >= 0.0)
    assert one.counters.dropped_by_model == batch.counters.dropped_by_model == \
        int(np.isnan(drawn).sum())
    if drop:
        assert 0 < np.isnan(drawn).sum() < 500
