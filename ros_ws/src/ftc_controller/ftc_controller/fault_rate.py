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
from numba.extending import register_jitable

from manip_model import ParameterError


@njit(cache=True, fastmath=False)
def line_fit(ts, fs):
    """The least-squares line through the points (ts[i], fs[i]) (ts (n,), n >= 2 distinct
    times; fs (n, m)): returns (slope (m,), the line's value at ts[-1] (m,)). Compiled (numba,
    cached): a plain loop over the window instead of a dozen numpy calls per estimate."""
    n, m = fs.shape
    slope, value = np.empty(m), np.empty(m)
    for j in range(m):
        # per component, two passes of two independent scalar sums each (the time sums are
        # the same for every component): each sum in index order
        t_mean = f_mean = 0.0
        for i in range(n):
            t_mean += ts[i]
            f_mean += fs[i, j]
        t_mean /= n
        f_mean /= n
        stt = stf = 0.0
        for i in range(n):
            dt = ts[i] - t_mean
            stt += dt * dt
            stf += dt * (fs[i, j] - f_mean)
        slope[j] = stf / stt
        value[j] = f_mean + slope[j] * (ts[n - 1] - t_mean)
    return slope, value


# The estimator's state, for the compiled update (one implementation, run by
# FaultRateEstimator and by compiled loops alike):
#   T (2 cap,), F (2 cap, m): the window's points, each written at i and i + cap so that the
#       live points are always the one slice [start, start + n) (line_fit reads it in place);
#   I int64 (4,): start, n, has_line, jumps;
#   line (1 + 2 m,): t0, f0 (m), slope (m) of the last fit, to extrapolate;
#   rate (m,): the clipped slope, updated in place.
START, COUNT, HAS_LINE, JUMPS = 0, 1, 2, 3


@register_jitable
def rate_reset(I, rate):
    I[START] = 0
    I[COUNT] = 0
    I[HAS_LINE] = 0
    rate[:] = 0.0


@register_jitable
def rate_update(window, max_rate, jump_threshold, T, F, I, line, rate, t, f):
    """One estimate f (m,) at t [s] (FaultRateEstimator.update); the window must have room
    for one more point (I[COUNT] < cap)."""
    cap, m = T.shape[0] // 2, F.shape[1]
    n = I[COUNT]
    t_last = T[I[START] + n - 1] if n else -math.inf
    if t <= t_last:
        if t < t_last:
            rate_reset(I, rate)
        else:
            return
    n = I[COUNT]
    if I[HAS_LINE] or n:
        # the reference: the last fit's line at t, else the last point (a flat line)
        worst = 0.0
        for j in range(m):
            ref = (line[1 + j] + line[1 + m + j] * (t - line[0]) if I[HAS_LINE]
                   else F[I[START] + n - 1, j])
            worst = max(worst, abs(f[j] - ref))
        if worst > jump_threshold:
            I[JUMPS] += 1
            rate_reset(I, rate)
    i = (I[START] + I[COUNT]) % cap
    T[i] = T[i + cap] = t
    for j in range(m):
        F[i, j] = F[i + cap, j] = f[j]
    I[COUNT] += 1
    while T[I[START]] < t - window:
        I[START] = (I[START] + 1) % cap
        I[COUNT] -= 1
    a, b = I[START], I[START] + I[COUNT]
    if I[COUNT] >= 3 and t - T[a] >= 0.5 * window:
        slope, value = line_fit(T[a:b], F[a:b])
        line[0] = t
        for j in range(m):
            rate[j] = min(max(slope[j], -max_rate), max_rate)
            line[1 + j] = value[j]
            line[1 + m + j] = rate[j]
        I[HAS_LINE] = 1


@njit(cache=True, fastmath=False)
def rate_update_jit(window, max_rate, jump_threshold, T, F, I, line, rate, t, f):
    rate_update(window, max_rate, jump_threshold, T, F, I, line, rate, t, f)


class FaultRateEstimator:
    """Least-squares slope of (t, f_hat) over the last `window` seconds, each component
    clipped to +-max_rate. Until `window` / 2 of history exists the slope is 0.

    A jump is not a ramp: an estimate further than `jump_threshold` from the line through the
    window (extrapolated to its time) restarts the window at it, so a step in f yields slope
    0 until the new level has history, instead of a clipped slope for a whole window
    (`jumps` counts them). jump_threshold = inf keeps every point. The update is the compiled
    rate_update on the state arrays above."""

    def __init__(self, dim: int, window: float = 0.5, max_rate: float = 5.0,
                 jump_threshold: float = math.inf, capacity: int = 256) -> None:
        if not window > 0.0 or not max_rate >= 0.0 or not jump_threshold > 0.0:
            raise ParameterError(f'need window > 0, max_rate >= 0 and jump_threshold > 0, '
                                 f'got {window}, {max_rate}, {jump_threshold}')
        self.window = window
        self.max_rate = max_rate
        self.jump_threshold = jump_threshold
        self.T, self.F = np.empty(2 * capacity), np.empty((2 * capacity, dim))
        self.I = np.zeros(4, np.int64)
        self.line = np.zeros(1 + 2 * dim)
        self._rate = np.zeros(dim)
        # compile (or load the cache) now, on a scratch state
        rate_update_jit(window, max_rate, jump_threshold, np.empty(8), np.empty((8, dim)),
                        np.zeros(4, np.int64), np.zeros(1 + 2 * dim), np.zeros(dim), 0.0,
                        np.zeros(dim))

    @property
    def rate(self) -> np.ndarray:
        return self._rate.copy()

    @property
    def jumps(self) -> int:
        return int(self.I[JUMPS])

    def update(self, t: float, f_hat) -> np.ndarray:
        if self.I[COUNT] == self.T.shape[0] // 2:
            self._grow()
        rate_update_jit(self.window, self.max_rate, self.jump_threshold, self.T, self.F,
                        self.I, self.line, self._rate, float(t),
                        np.ascontiguousarray(f_hat, dtype=float))
        return self.rate

    def reset(self) -> None:
        rate_reset(self.I, self._rate)

    def _grow(self) -> None:
        """Twice the room, the live points kept in order."""
        cap, (a, n) = self.T.shape[0] // 2, self.I[:2]
        T, F = np.empty(4 * cap), np.empty((4 * cap, self.F.shape[1]))
        for dst in (0, 2 * cap):
            T[dst:dst + n], F[dst:dst + n] = self.T[a:a + n], self.F[a:a + n]
        self.T, self.F, self.I[START] = T, F, 0
