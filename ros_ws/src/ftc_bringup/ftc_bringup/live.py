"""What the live view forwards, ROS-free: which topics, and at most how often each.

Times are float seconds of a monotonic clock.
"""
from __future__ import annotations

import math

SKIPPED_BY_DEFAULT = ('/rosout', '/parameter_events')


def parse_topic_rates(entries) -> dict[str, float]:
    """['TOPIC=HZ', ...] (empty strings ignored) -> {topic: Hz}; raises ValueError with the
    reason on a malformed entry."""
    out = {}
    for e in entries:
        if not e:
            continue
        topic, sep, rate = e.partition('=')
        try:
            hz = float(rate)
        except ValueError:
            hz = math.nan
        if not sep or not topic.startswith('/') or not (math.isfinite(hz) and hz >= 0.0):
            raise ValueError(f"topic_max_rates entries are 'TOPIC=HZ' with HZ >= 0, got {e!r}")
        out[topic] = hz
    return out


def offered(topic: str, wanted: list[str]) -> bool:
    """Whether a graph topic is offered to clients: named in `wanted`, or, when `wanted` is
    empty, any topic but the graph's plumbing."""
    return topic in wanted if wanted else topic not in SKIPPED_BY_DEFAULT


class RateLimit:
    """At most `rate` [Hz] messages through (0 = all); `skipped` counts the rest. A message is
    let through when a period has passed since the last one let through, so a burst after a
    stall is not replayed at full rate."""

    def __init__(self, rate: float) -> None:
        self.period = 1.0 / rate if rate > 0.0 else 0.0
        self._next = -math.inf
        self.passed = 0
        self.skipped = 0

    @property
    def next_allowed(self) -> float:
        """The earliest time [s] the next message may pass."""
        return self._next

    def allow(self, now: float) -> bool:
        if now < self._next:
            self.skipped += 1
            return False
        self._next = now + self.period
        self.passed += 1
        return True
