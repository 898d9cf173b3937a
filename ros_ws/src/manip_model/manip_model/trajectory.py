"""Desired joint trajectory of section 5.2: q_des(t) = [5.4 sin 0.3t, 3.6 sin 0.2t] rad."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError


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

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_des, dq_des, ddq_des) at time t [s]: rad, rad/s, rad/s^2."""
        a = np.asarray(self.amplitude)
        w = np.asarray(self.omega)
        arg = w * t + np.asarray(self.phase)
        s = np.sin(arg)
        return a * s, a * w * np.cos(arg), -a * w * w * s
