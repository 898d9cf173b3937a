"""The adaptive fault observer of section 3 on delayed samples. Pure: seconds, rad, N m.

    x_hat' = A x_hat + B(x_hat, u) + N(x_hat) f_hat + L (y - C x_hat)            (5)
    f_hat' = Gamma_a Ra (y - C x_hat)                                             (10)

with N(x_hat) = [0; M(q_hat)^-1 N] and B(x_hat, u) = [0; M^-1 (u - C qdot_hat - g)].
Each delayed sample carries y(t_k) = q(t_k) and the torque u(t_k) the plant held from t_k
(DESIGN.md section 1), so both are aligned by construction; the observer integrates from one
sample to the next with forward Euler in substeps of at most `max_substep` (1 ms), y
interpolated linearly between the two samples, and u as the plant applied it: the effort of the
earlier sample for `input_step` (the plant's physics step: a command acts from the step after
its tick), then the effort the later sample reports. At 1 kHz samples that is one step with y
and u held; at 200 Hz it lets Gamma_a = 1000 work (one 5 ms Euler step needs Gamma_a h <= 1,
and holding the earlier effort over the whole interval is a model error that makes it
diverge; measured in the reference simulation, case 2: RMS error 1.1 % with substeps against
1.2 % at 1 kHz). The observer runs in the delayed frame: its estimate at a sample refers to
that sample's time.

Gamma_a (not given by the paper) defaults to 1000: on the td = 0 loop at 1 kHz it brings the
slow-sine RMS error to 1 % of the amplitude (10 % at 100); 3000 makes forward Euler at 1 kHz
unstable. f_hat is projected onto ||f_hat|| <= fmax. A non-finite state resets the observer to the
sample (with f_hat = 0) and counts it. Detection: |f_hat| above `threshold` [N m] for
`hold_time` [s] (in sample time) declares a fault, with its onset at the first crossing;
`first_onset` keeps the earliest onset of the run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from manip_model import ParameterError, TwoLinkArm, as_vector

from .lmi import PAPER_L, PAPER_RA

NO_FAULT, FAULT_DETECTED, SATURATED = 'no_fault', 'fault_detected', 'estimate_saturated'


@dataclass
class ObserverGains:
    L: np.ndarray = field(default_factory=lambda: PAPER_L.copy())
    Ra: np.ndarray = field(default_factory=lambda: PAPER_RA.copy())
    gamma_a: float = 1000.0

    def __post_init__(self) -> None:
        self.L = np.asarray(self.L, float)
        self.Ra = np.atleast_2d(np.asarray(self.Ra, float))
        if self.L.shape != (4, 2):
            raise ParameterError(f'L must be 4x2, got {self.L.shape}')
        if self.Ra.shape[1] != 2:
            raise ParameterError(f'Ra must be p x 2, got {self.Ra.shape}')
        if not (math.isfinite(self.gamma_a) and self.gamma_a > 0):
            raise ParameterError(f'Gamma_a must be > 0, got {self.gamma_a}')
        if not (np.all(np.isfinite(self.L)) and np.all(np.isfinite(self.Ra))):
            raise ParameterError('L and Ra must be finite')


@dataclass
class Detection:
    threshold: float = 1.0
    hold_time: float = 0.1
    status: str = NO_FAULT
    onset: float | None = None
    first_onset: float | None = None
    _above_since: float | None = None

    def update(self, t: float, f_hat: np.ndarray, saturated: bool) -> None:
        above = float(np.max(np.abs(f_hat))) > self.threshold
        if above and self._above_since is None:
            self._above_since = t
        elif not above:
            self._above_since = None
        if self._above_since is not None and t - self._above_since >= self.hold_time:
            if self.onset is None:
                self.onset = self._above_since
                if self.first_onset is None:
                    self.first_onset = self.onset
            self.status = SATURATED if saturated else FAULT_DETECTED
        elif not above:
            self.status = NO_FAULT
            self.onset = None


class FaultObserver:
    """Call `update(t, q, u)` with each delayed sample, in time order."""

    def __init__(self, arm: TwoLinkArm | None = None, N=None, gains: ObserverGains | None = None,
                 fmax: float = 50.0, threshold: float = 1.0, hold_time: float = 0.1,
                 max_step: float = 0.05, max_substep: float = 1e-3,
                 input_step: float = 1e-3) -> None:
        self.arm = arm or TwoLinkArm()
        self.N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
        self.gains = gains or ObserverGains()
        if self.gains.Ra.shape[0] != self.N.shape[1]:
            raise ParameterError(f'Ra has {self.gains.Ra.shape[0]} rows, N has '
                                 f'{self.N.shape[1]} columns')
        if not fmax > 0:
            raise ParameterError(f'fmax must be > 0, got {fmax}')
        self.fmax = fmax
        if not (max_substep > 0 and input_step >= 0):
            raise ParameterError(f'need max_substep > 0 and input_step >= 0, got {max_substep}, '
                                 f'{input_step}')
        self.max_substep = max_substep
        self.input_step = input_step
        self.max_step = max_step
        self.detection = Detection(threshold, hold_time)
        self.x_hat: np.ndarray | None = None
        self.f_hat = np.zeros(self.N.shape[1])
        self.residual = np.zeros(2)
        self.saturated = False
        self.resets = 0
        self.gaps = 0
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None

    def reset(self, q: np.ndarray) -> None:
        self.x_hat = np.concatenate([q, np.zeros(2)])
        self.f_hat = np.zeros(self.N.shape[1])
        self._last = None

    def apply_jump(self, delta, dq=None) -> None:
        """A fault jump reported by a detector (fault_observer.jump_detector): f_hat += delta
        (projected onto ||f_hat|| <= fmax); with the measured velocity dq of the last sample,
        x_hat is re-anchored to that sample ([q; dq]) so the error starts near 0. Not called
        by update(): without it the observer behaves exactly as before."""
        delta = as_vector(delta, self.N.shape[1], 'delta')
        f = self.f_hat + delta
        norm = float(np.linalg.norm(f))
        self.saturated = norm > self.fmax
        self.f_hat = f * (self.fmax / norm) if self.saturated else f
        if dq is not None and self._last is not None:
            self.x_hat = np.concatenate([self._last[1], as_vector(dq, 2, 'dq')])

    def _derivatives(self, x_hat, f_hat, y, u):
        arm, L = self.arm, self.gains.L
        q, qd = x_hat[:2], x_hat[2:]
        eps = y - q
        M = arm.mass_matrix(q)
        rhs = u - arm.coriolis_matrix(q, qd) @ qd - arm.gravity(q) + self.N @ f_hat
        qdd = np.linalg.solve(M, rhs)
        x_dot = np.concatenate([qd, qdd]) + L @ eps
        f_dot = self.gains.gamma_a * (self.gains.Ra @ eps)
        return x_dot, f_dot, eps

    def _integrate(self, t0: float, dt: float, y0, u0, y1, u1) -> None:
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        x, f = self.x_hat, self.f_hat
        for i in range(n):
            a = i * h
            y = y0 + (a / dt) * (y1 - y0)
            u = u0 if a < self.input_step - 1e-12 else u1
            x_dot, f_dot, _ = self._derivatives(x, f, y, u)
            x = x + h * x_dot
            f = f + h * f_dot
            norm = float(np.linalg.norm(f))
            self.saturated = norm > self.fmax
            if self.saturated:
                f = f * (self.fmax / norm)
        if np.all(np.isfinite(x)) and np.all(np.isfinite(f)):
            self.x_hat, self.f_hat = x, f
        else:
            self.resets += 1
            self.reset(y1)

    def update(self, t: float, q, u) -> np.ndarray:
        """Integrate from the previous sample to this one; returns f_hat at time t."""
        q = as_vector(q, 2, 'q')
        u = as_vector(u, 2, 'u')
        if self.x_hat is None:
            self.reset(q)
        if self._last is not None:
            t0, y0, u0 = self._last
            dt = t - t0
            if dt <= 0.0 or dt > self.max_step:
                self.gaps += 1  # a gap: do not integrate across it
            else:
                self._integrate(t0, dt, y0, u0, q, u)
        self.residual = q - self.x_hat[:2]
        self._last = (t, q, u)
        self.detection.update(t, self.f_hat, self.saturated)
        return self.f_hat
