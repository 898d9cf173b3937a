"""The generalized-momentum fault observer (De Luca and Mattone, ICRA 2003; a classic of robot
collision and actuator-fault detection), as a design of its own package.

With p = M(q) dq, the arm's momentum obeys p' = u + N f - beta(q, dq), with
beta = g(q) - C(q, dq)^T dq (Property 2.2: M' = C + C^T). The residual

    r(t) = K [ p(t) - p(t0) - int_t0^t (u + r - beta(q, dq)) ds ]

then obeys r' = K (N f - r): a first-order filter of the fault torque with bandwidth K [1/s],
from the measured q, dq and the torque alone (no acceleration, no model inversion). The
estimate is f_hat = N^+ r; r is published as the observer's residual [N m]. On samples: the
integral by the left point (beta and r of the earlier sample) and the torque as the plant
applied it (the earlier sample's for input_step, then the later one's). The discrete filter
needs K h < 2 for a sample period h (K = 50 1/s at 5 ms: 0.25).
"""
from __future__ import annotations

import numpy as np

from fault_observer.plugin import PluginObserver
from ftc_common.paramspec import Param


class MomentumObserver(PluginObserver):
    """r = K (p - p0 - int (u + r - beta)), f_hat = N^+ r."""

    PARAMS = (Param('K', 50.0, 'bandwidth of the momentum residual', '1/s', 0.1, 1e4),)

    def restart(self) -> None:
        self._last = None  # (t, p, beta, u) of the previous sample
        self._N_pinv = np.linalg.pinv(self.N)  # once, not at every sample

    def estimate(self, t, q, dq, u) -> np.ndarray:
        arm = self.arm
        p = arm.mass_matrix(q) @ dq
        beta = arm.gravity(q) - arm.coriolis_matrix(q, dq).T @ dq
        if self._last is None:
            self._p0, self._integral, self._r = p, np.zeros(2), np.zeros(2)
        else:
            t0, _, beta0, u0 = self._last
            h = t - t0
            held = min(self.input_step, h)
            applied = held * u0 + (h - held) * u
            self._integral = self._integral + applied + h * (self._r - beta0)
            self._r = self.K * (p - self._p0 - self._integral)
        self._last = (t, p, beta, u)
        self.residual = self._r
        return self._N_pinv @ self._r

    def on_jump(self, delta) -> None:
        # the residual moved with the estimate, and p0 so that r = K (p - p0 - int) still holds
        step = self.N @ delta
        self._r = self._r + step
        self._p0 = self._p0 - step / self.K


class RaisingObserver(PluginObserver):
    """An observer that raises at every sample: what a buggy plugin does to the diagnosis (the
    tests show it is contained: each sample dropped with the reason, nothing dies)."""

    def estimate(self, t, q, dq, u) -> np.ndarray:
        raise RuntimeError('this example observer always fails')
