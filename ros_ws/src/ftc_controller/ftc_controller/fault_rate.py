"""The slope of a fault estimate in the delayed frame, to carry it across the delay.

The observer's f_hat at a sample refers to the sample's time, td old when the controller uses
it; on the 0.7 N m/s ramp of fault case 3 that alone is a 0.35 N m lag at td = 0.5 s, which
the loop turns into 0.1-0.2 rad of tracking error (measured in the reference simulation).
A least-squares slope over a short window of recent estimates, clipped to a bound, lets the
controller compensate f_hat(t_s) + rate (t - t_s) instead. Pure: seconds, the estimate's
units per second.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from manip_model import ParameterError


@njit(cache=True, fastmath=False)
def line_fit(ts, fs):
    """The least-squares line through the points (ts[i], fs[i]) (ts (n,), n >= 2 distinct
    times; fs (n, m)): returns (slope (m,), the line's value at ts[-1] (m,)). Compiled (numba,
    cached): a plain loop over the window instead of a dozen numpy calls per estimate."""
    n, m = fs.shape
    t_mean = 0.0
    f_mean = np.zeros(m)
    for i in range(n):
        t_mean += ts[i]
        for j in range(m):
            f_mean[j] += fs[i, j]
    t_mean /= n
    f_mean /= n
    stt = 0.0
    stf = np.zeros(m)
    for i in range(n):
        dt = ts[i] - t_mean
        stt += dt * dt
        for j in range(m):
            stf[j] += dt * (fs[i, j] - f_mean[j])
    slope = stf / stt
    return slope, f_mean + slope * (ts[n - 1] - t_mean)


class _Window:
    """The (t, f) points of the slope window in time order, kept in one array each so that a
    fit reads a contiguous slice instead of building arrays from a deque per call: every
    point is written twice, at i and i + capacity, so the live points are always one slice
    (`live`), which the compiled fit reads in place."""

    def __init__(self, dim: int, capacity: int = 256) -> None:
        self._t = np.empty(2 * capacity)
        self._f = np.empty((2 * capacity, dim))
        self._cap = capacity
        self._start = 0
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        self._start = self._n = 0

    def append(self, t: float, f: np.ndarray) -> None:
        if self._n == self._cap:
            self._grow()
        i = (self._start + self._n) % self._cap
        self._t[i] = self._t[i + self._cap] = t
        self._f[i] = self._f[i + self._cap] = f
        self._n += 1

    def popleft(self) -> None:
        self._start = (self._start + 1) % self._cap
        self._n -= 1

    def first_t(self) -> float:
        return float(self._t[self._start])

    def last(self) -> tuple[float, np.ndarray]:
        i = self._start + self._n - 1
        return float(self._t[i]), self._f[i]

    def live(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, f) of the live points, oldest first: views, valid until the next change."""
        a, b = self._start, self._start + self._n
        return self._t[a:b], self._f[a:b]

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, f) of the live points, oldest first, as fresh arrays."""
        t, f = self.live()
        return t.copy(), f.copy()

    def _grow(self) -> None:
        t, f = self.arrays()
        self.__init__(self._f.shape[1], 2 * self._cap)
        for ti, fi in zip(t, f):
            self.append(ti, fi)


class FaultRateEstimator:
    """Least-squares slope of (t, f_hat) over the last `window` seconds, each component
    clipped to +-max_rate. Until `window` / 2 of history exists the slope is 0.

    A jump is not a ramp: an estimate further than `jump_threshold` from the line through the
    window (extrapolated to its time) restarts the window at it, so a step in f yields slope
    0 until the new level has history, instead of a clipped slope for a whole window
    (`jumps` counts them). jump_threshold = inf keeps every point."""

    def __init__(self, dim: int, window: float = 0.5, max_rate: float = 5.0,
                 jump_threshold: float = math.inf) -> None:
        if not window > 0.0 or not max_rate >= 0.0 or not jump_threshold > 0.0:
            raise ParameterError(f'need window > 0, max_rate >= 0 and jump_threshold > 0, '
                                 f'got {window}, {max_rate}, {jump_threshold}')
        self.window = window
        self.max_rate = max_rate
        self.jump_threshold = jump_threshold
        self.jumps = 0
        self._line = None  # (t0, f0, slope) of the last fit, to extrapolate
        self._points = _Window(dim)
        self._rate = np.zeros(dim)
        line_fit(np.arange(2.0), np.zeros((2, dim)))  # compile (or load the cache) now

    @property
    def rate(self) -> np.ndarray:
        return self._rate

    def update(self, t: float, f_hat) -> np.ndarray:
        points = self._points
        t_last = points.last()[0] if points else -math.inf
        if t <= t_last:
            if t < t_last:
                self.reset()
            else:
                return self._rate
        f = np.asarray(f_hat, float)
        if self._line is not None or points:
            t0, f0, slope = self._line if self._line is not None else (*points.last(), 0.0)
            if np.max(np.abs(f - (f0 + slope * (t - t0)))) > self.jump_threshold:
                self.jumps += 1
                self.reset()
        points.append(float(t), f)
        while points.first_t() < t - self.window:
            points.popleft()
        if len(points) >= 3 and float(t) - points.first_t() >= 0.5 * self.window:
            slope, value = line_fit(*points.live())
            self._rate = np.clip(slope, -self.max_rate, self.max_rate)
            self._line = (t, value, self._rate)
        return self._rate

    def reset(self) -> None:
        self._points.clear()
        self._rate = np.zeros_like(self._rate)
        self._line = None
