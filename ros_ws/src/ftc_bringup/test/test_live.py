"""What the live view forwards (ftc_bringup.live): the per-topic rate limit, the topic rules."""
import pytest
from hypothesis import given, strategies as st

from ftc_bringup.live import RateLimit, offered, parse_topic_rates


@given(rate=st.floats(1.0, 1000.0), gaps=st.lists(st.floats(0.0, 0.05), min_size=1,
                                                  max_size=400))
def test_rate_limit_never_exceeds_its_rate(rate, gaps):
    limit, t, times = RateLimit(rate), 0.0, []
    for g in gaps:
        t += g
        if limit.allow(t):
            times.append(t)
    assert limit.passed + limit.skipped == len(gaps)
    # consecutive messages let through are at least a period apart: at most rate * T + 1
    assert all(b - a >= 1.0 / rate - 1e-12 for a, b in zip(times, times[1:]))


def test_rate_zero_lets_everything_through():
    limit = RateLimit(0.0)
    assert all(limit.allow(0.0) for _ in range(100)) and limit.skipped == 0


def test_topic_rates_are_parsed_or_refused_with_the_reason():
    assert parse_topic_rates(['', '/joint_states=10', '/clock=0']) == {
        '/joint_states': 10.0, '/clock': 0.0}
    for bad in ('joint_states=10', '/a', '/a=-1', '/a=fast', '/a=nan'):
        with pytest.raises(ValueError, match='TOPIC=HZ'):
            parse_topic_rates([bad])


def test_offered_topics():
    assert offered('/joint_states', []) and not offered('/rosout', [])
    assert offered('/a', ['/a']) and not offered('/b', ['/a'])
