"""Desired joint trajectory of section 5.2: q_des(t) = [5.4 sin 0.3t, 3.6 sin 0.2t] rad."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numba.extending import register_jitable

from .errors import ParameterError


@register_jitable
def sinusoid_sample(A, t, out):
    """The sinusoid's (q_des, dq_des, ddq_des) at t [s] into the rows of out (3, 2); A (3, 2)
    holds the rows amplitude [rad], omega [rad/s], phase [rad]. The one implementation,
    compiled into sample_jit."""
    for j in range(2):
        a, w = A[0, j], A[1, j]
        arg = w * t + A[2, j]
        s = math.sin(arg)
        out[0, j] = a * s
        out[1, j] = a * w * math.cos(arg)
        out[2, j] = -a * w * w * s


@njit(cache=True, fastmath=False)
def sample_jit(A, t):
    """sinusoid_sample into a new (3, 2) array."""
    out = np.empty((3, 2))
    sinusoid_sample(A, t, out)
    return out


@njit(cache=True, fastmath=False)
def sample_many_jit(A, ts):
    """sinusoid_sample at each of ts (n,): a new (n, 3, 2) array."""
    out = np.empty((ts.shape[0], 3, 2))
    for i in range(ts.shape[0]):
        sinusoid_sample(A, ts[i], out[i])
    return out


@dataclass(frozen=True)
class SinusoidalTrajectory:
    """q_des_i(t) = amplitude_i sin(omega_i t + phase_i); amplitude [rad], omega [rad/s]."""

    amplitude: tuple[float, float] = (5.4, 3.6)
    omega: tuple[float, float] = (0.3, 0.2)
    phase: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ('amplitude', 'omega', 'phase'):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (2,) or not np.all(np.isfinite(v)):
                raise ParameterError(f'{name} must be 2 finite numbers, got {getattr(self, name)}')
            object.__setattr__(self, name, tuple(float(e) for e in v))
        object.__setattr__(self, 'rows', np.array([self.amplitude, self.omega, self.phase]))

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_des, dq_des, ddq_des) at time t [s]: rad, rad/s, rad/s^2."""
        out = sample_jit(self.rows, float(t))
        return out[0], out[1], out[2]

    def sample_many(self, ts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """sample() at each time of ts (n,) [s]: three (n, 2) arrays."""
        out = sample_many_jit(self.rows, np.ascontiguousarray(ts, dtype=float).reshape(-1))
        return out[:, 0], out[:, 1], out[:, 2]


@dataclass(frozen=True)
class RejoinedTrajectory:
    """`base` with an offset that starts at (e0, de0) at time t0 and fades to zero over
    `duration` [s]: a quintic per joint matching the offset's position and velocity at t0 and
    ending at rest with zero acceleration. A controller that resumes far from `base` (after an
    outage) tracks this instead of demanding a step back onto `base`."""

    base: SinusoidalTrajectory
    t0: float
    e0: tuple[float, float]
    de0: tuple[float, float]
    duration: float

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, dq, ddq = self.base.sample(t)
        T = self.duration
        s = min(max((t - self.t0) / T, 0.0), 1.0)
        if s >= 1.0:
            return q, dq, ddq
        e0, de0 = np.asarray(self.e0), np.asarray(self.de0)
        # g: 1 -> 0 with zero slope and curvature at both ends; h: slope 1 at 0, rest at 1
        g, dg, ddg = (1 - 10 * s**3 + 15 * s**4 - 6 * s**5, -30 * s**2 + 60 * s**3 - 30 * s**4,
                      -60 * s + 180 * s**2 - 120 * s**3)
        h, dh, ddh = (s - 6 * s**3 + 8 * s**4 - 3 * s**5, 1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
                      -36 * s + 96 * s**2 - 60 * s**3)
        return (q + e0 * g + de0 * T * h, dq + e0 * dg / T + de0 * dh,
                ddq + e0 * ddg / T**2 + de0 * ddh / T)
