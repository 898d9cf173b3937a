"""A time-ordered release queue modelling a network link: fixed delay, bounded jitter, loss.

Pure: times are float seconds on any one clock (wall or sim), items are opaque. A message that
arrives at time a is released at a + delay + j, where j is the jitter sample:

* j ~ Uniform[-jitter, +jitter] (seeded), so the mean delay stays `delay` and the delay is
  always within [delay - jitter, delay + jitter]; jitter may not exceed delay.
* preserve_order (default): a release time is never earlier than the previous one, so jitter
  delays but never reorders (release = max(a + delay + j, previous release)).
* drop_probability: each message is lost with this probability (seeded), before queueing.
* max_queue: at most this many messages wait; beyond it the oldest (earliest due) is dropped.
* A time that goes backwards (a sim-time reset) clears the queue and returns what it dropped.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


# Times within a nanosecond are equal: ROS stamps are integer nanoseconds, and a stamp plus a
# delay in float seconds may land a rounding error past the clock tick it is due at.
TIME_EPS = 1e-9


class DelayLineError(ValueError):
    """Invalid delay-line parameter."""


def default_max_queue(delay: float, jitter: float, expected_rate: float) -> int:
    """Room for twice the messages in flight at the expected rate, plus 100."""
    return int(math.ceil(2.0 * (delay + jitter) * expected_rate)) + 100


@dataclass
class DelayLineCounters:
    received: int = 0
    released: int = 0
    dropped_by_model: int = 0
    dropped_by_bound: int = 0
    cleared_by_time_reset: int = 0
    time_resets: int = 0
    # how late [s] released messages went out after their release time, as the clock read by
    # pop_due saw it: never below -TIME_EPS (nothing leaves early); the largest is how far the
    # clock or the process ran behind
    release_late_min: float = math.inf
    release_late_max: float = -math.inf


@dataclass
class DelayLine:
    delay: float = 0.5
    jitter: float = 0.0
    drop_probability: float = 0.0
    preserve_order: bool = True
    max_queue: int = 1100
    seed: int = 0
    counters: DelayLineCounters = field(default_factory=DelayLineCounters)

    def __post_init__(self) -> None:
        validate_delay_model(self.delay, self.jitter, self.drop_probability, self.max_queue)
        self._rng = np.random.default_rng(self.seed)
        self._heap: list[tuple[float, int, Any]] = []
        self._seq = 0
        self._last_release = -math.inf
        self._last_time = -math.inf

    def __len__(self) -> int:
        return len(self._heap)

    def next_release(self) -> float | None:
        """Release time [s] of the next message due, or None when empty."""
        return self._heap[0][0] if self._heap else None

    def last_release(self) -> float | None:
        """Release time [s] of the last message held, or None when empty."""
        return max(entry[0] for entry in self._heap) if self._heap else None

    def draw_releases(self, arrivals) -> np.ndarray:
        """The release times [s] of messages arriving at `arrivals` [s] (in arrival order),
        NaN for those the model drops: the model's draws in the order push makes them (the
        loss, then the jitter of a kept message) and the order preservation; counted as
        received and dropped. push() is this for one message; a caller that knows its
        arrival times ahead (the compiled reference loop) draws them all at once."""
        release = np.asarray(arrivals, dtype=float).reshape(-1) + self.delay
        n = release.shape[0]
        self.counters.received += n
        if self.drop_probability > 0.0:
            for i in range(n):
                if self._rng.random() < self.drop_probability:
                    release[i] = math.nan
                    self.counters.dropped_by_model += 1
                elif self.jitter > 0.0:
                    release[i] += self._rng.uniform(-self.jitter, self.jitter)
        elif self.jitter > 0.0:
            release += self._rng.uniform(-self.jitter, self.jitter, n)
        if self.preserve_order:
            kept = ~np.isnan(release)
            ordered = np.maximum.accumulate(np.concatenate(([self._last_release],
                                                            release[kept])))[1:]
            release[kept] = ordered
            if ordered.size:
                self._last_release = float(ordered[-1])
        return release

    def push(self, item: Any, arrival_time: float) -> float | None:
        """Queue `item` that arrived at `arrival_time` [s]; returns its release time, or None
        if the model dropped it."""
        self._check_time(arrival_time)
        release = float(self.draw_releases((arrival_time,))[0])
        if math.isnan(release):
            return None
        heapq.heappush(self._heap, (release, self._seq, item))
        self._seq += 1
        while len(self._heap) > self.max_queue:
            heapq.heappop(self._heap)
            self.counters.dropped_by_bound += 1
        return release

    def has_due(self, now: float) -> bool:
        """Whether pop_due(now) would release anything."""
        return bool(self._heap) and self._heap[0][0] <= now + TIME_EPS

    def pop_due(self, now: float) -> list[Any]:
        """Every item whose release time is <= now (to TIME_EPS), in release order. Only
        arrival times can reset the line: a clock read a little stale here releases nothing
        early and loses nothing."""
        out = []
        heap = self._heap
        c = self.counters
        while heap and heap[0][0] <= now + TIME_EPS:
            release, _, item = heapq.heappop(heap)
            late = now - release
            if late < c.release_late_min:
                c.release_late_min = late
            if late > c.release_late_max:
                c.release_late_max = late
            out.append(item)
        c.released += len(out)
        return out

    def clear(self) -> int:
        n = len(self._heap)
        self._heap.clear()
        self._last_release = -math.inf
        return n

    def _check_time(self, t: float) -> None:
        if t < self._last_time:
            self.counters.time_resets += 1
            self.counters.cleared_by_time_reset += self.clear()
        self._last_time = t


def validate_delay_model(delay: float, jitter: float, drop_probability: float,
                         max_queue: int) -> None:
    """Raise DelayLineError with the reason if the parameters do not make a delay model."""
    if not (math.isfinite(delay) and delay >= 0.0):
        raise DelayLineError(f'delay must be finite and >= 0 s, got {delay}')
    if not (math.isfinite(jitter) and 0.0 <= jitter <= delay):
        raise DelayLineError(f'jitter must be in [0, delay] = [0, {delay}] s, got {jitter}')
    if not 0.0 <= drop_probability <= 1.0:
        raise DelayLineError(f'drop_probability must be in [0, 1], got {drop_probability}')
    if int(max_queue) < 1:
        raise DelayLineError(f'max_queue must be >= 1, got {max_queue}')
