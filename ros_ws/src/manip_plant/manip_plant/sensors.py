"""What the arm's joint sensors report: encoder positions quantized to their resolution and
velocities with white noise, as a real driver publishes them on /joint_states. The truth
(the simulated state) goes apart, on ~/true_joint_states, for the analysis.

`measure` is the one implementation: the plant runtime calls it per sample with a draw of its
seeded generator, the compiled reference loop (ftc_analysis.fastloop) with the same draws made
ahead. Units: rad, rad/s.
"""
from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from manip_model import ParameterError


@register_jitable
def measure(x, resolution, sigma, z, out):
    """out[:] = the reported (q1, q2, dq1, dq2) of the true state x: q rounded to the nearest
    multiple of `resolution` [rad] (0 = exact), dq + sigma z [rad/s] (z standard normal)."""
    for i in range(2):
        out[i] = x[i] if resolution == 0.0 else resolution * math.floor(x[i] / resolution + 0.5)
        out[2 + i] = x[2 + i] if sigma == 0.0 else x[2 + i] + sigma * z[i]


class JointSensors:
    """Encoders of `position_resolution` [rad] (0: exact) and velocity noise of standard
    deviation `velocity_noise` [rad/s] (0: none), seeded: the same run gives the same noise."""

    def __init__(self, position_resolution: float = 0.0, velocity_noise: float = 0.0,
                 seed: int = 0) -> None:
        for name, v in (('position_resolution', position_resolution),
                        ('velocity_noise', velocity_noise)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f'{name} must be finite and >= 0, got {v}')
        self.resolution, self.sigma, self.seed = float(position_resolution), \
            float(velocity_noise), int(seed)
        self.exact = self.resolution == 0.0 and self.sigma == 0.0
        self._rng = np.random.default_rng(self.seed)
        self._z = np.zeros(2)

    def draws(self, n: int) -> np.ndarray:
        """The (n, 2) standard normal draws of the next n samples, as `read` takes them (a
        fresh generator of the same seed: for the compiled loop)."""
        if self.sigma == 0.0:
            return np.zeros((n, 2))
        return np.random.default_rng(self.seed).standard_normal((n, 2))

    def read(self, x: np.ndarray) -> np.ndarray:
        """The reported state of the true state x (one sample: one draw)."""
        z = self._rng.standard_normal(2) if self.sigma != 0.0 else self._z
        out = np.empty(4)
        measure(x, self.resolution, self.sigma, z, out)
        return out
