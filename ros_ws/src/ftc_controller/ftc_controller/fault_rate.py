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
from collections import deque

import numpy as np

from manip_model import ParameterError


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
        self._t: deque[float] = deque()
        self._f: deque[np.ndarray] = deque()
        self._rate = np.zeros(dim)

    @property
    def rate(self) -> np.ndarray:
        return self._rate

    def update(self, t: float, f_hat) -> np.ndarray:
        if self._t and t <= self._t[-1]:
            if t < self._t[-1]:
                self.reset()
            else:
                return self._rate
        f = np.asarray(f_hat, float)
        if self._line is not None or self._f:
            t0, f0, slope = self._line if self._line is not None else (self._t[-1],
                                                                        self._f[-1], 0.0)
            if np.max(np.abs(f - (f0 + slope * (t - t0)))) > self.jump_threshold:
                self.jumps += 1
                self.reset()
        self._t.append(float(t))
        self._f.append(f.copy())
        while self._t[0] < t - self.window:
            self._t.popleft()
            self._f.popleft()
        if len(self._t) >= 3 and self._t[-1] - self._t[0] >= 0.5 * self.window:
            ts = np.fromiter(self._t, float)
            ts -= ts.mean()
            fs = np.array(self._f)
            slope = ts @ (fs - fs.mean(axis=0)) / (ts @ ts)
            self._rate = np.clip(slope, -self.max_rate, self.max_rate)
            self._line = (t, fs.mean(axis=0) + slope * ts[-1], self._rate)
        return self._rate

    def reset(self) -> None:
        self._t.clear()
        self._f.clear()
        self._rate = np.zeros_like(self._rate)
        self._line = None
