"""Fault-jump detection on a residual, for either observer. Pure: s, rad, N m.

The residual
------------
`MomentumInnovation` measures the fault directly from two consecutive samples with the
generalised momentum p = M(q) dq, whose rate is exact in the nonlinear terms
(M' = C + C' for the Christoffel C of manip_model):

    p' = u + N f + C(q, dq)' dq - g(q)                                                  (GM)
    N f_bar_k = (p_k - p_{k-1} - int u - int (C'dq - g)) / T_k

over the interval T_k = t_k - t_{k-1}: int u exactly (the earlier effort for `input_step`,
then the later one, as the plant applies them), the rest by the trapezoid rule; f_bar is the
least-squares solution (N has full column rank). It is the interval mean of f (up to the
trapezoid error, O(T^2)), one sample late and unfiltered: the deadbeat limit of the momentum
observer r = K (p - int (u + C'dq - g + r)) at K = 1/T. What N cannot explain
(`consistency`) is a model / disturbance check.

The residual the detector watches is the one-step change of that measurement,
r_k = f_bar_k - f_bar_{k-1} (reference='measurement', the default), or its difference from
the observer's estimate before the sample, r_k = f_bar_k - f_hat_{k-1} (reference='estimate',
the one-step prediction error of a constant-fault model). A jump Delta makes r jump by Delta
at the first sample after it (split over two samples if it falls inside an interval). A slow
fault moves f_bar by T |f'| per sample: 0.034 N m for case 2 at 200 Hz, so the default
residual does not depend on the observer at all; the 'estimate' residual carries the
observer's own tracking error and transients as well (the paper's gains overshoot by 2.9 N m
when the sine of case 2 stops at t = 75 s; with 'estimate' that is an alarm).

The detector
------------
Two-sided CUSUM per fault component, with the drift kappa = jump_min / 4 and the threshold
H = jump_min / 2 [N m x samples]:

    S+_k = max(0, S+_{k-1} + r_k - kappa),   S-_k = max(0, S-_{k-1} - r_k - kappa),
    alarm when S+ or S- > H.

No false alarm is possible while |r| <= kappa (both sums stay 0): that is the design rule
(case 2: |r| <= 0.85 N m, the 0.9 N m step of its onset included, against kappa = 1.5 N m
at the default jump_min = 6 N m). A jump Delta crosses H at once if |Delta| - kappa > H
(|Delta| > 3/4 jump_min), and within two samples if it is split over two intervals and
|Delta| - 2 kappa > H (|Delta| > jump_min): every jump of at least jump_min is flagged. The
new level is f_bar of the first sample after the crossing that is not the run's first (that
one may hold a jump inside its interval): so the event comes one sample after the crossing
at most; for an 18 N m step at 200 Hz, 10 ms after the step. The onset reported is the first
sample of the run (the jump happened in the interval before it). Smaller jumps are left to
the observer (the certified one converges in tens of ms anyway).

How to use it (the observer node / the reference loop)
-------------------------------------------------------
    inn = MomentumInnovation(arm, N, input_step)
    det = JumpDetector(p)
    ...for each delayed sample (t, q, dq, u), in time order:
    f_hat = observer.update(t, q, u, dq)          # FaultObserver: observer.update(t, q, u)
    f_bar = inn.update(t, q, dq, u)
    event = det.update(t, f_bar) if f_bar is not None else None
    if event is not None:
        observer.apply_jump(event.level - observer.f_hat)   # FaultObserver: (..., dq=dq)
        # the estimate is at the new level now; a delay predictor should re-propagate its
        # whole horizon with it (event.onset says from when)

apply_jump sets f_hat to the new level and re-anchors the observer's state to the sample, so
it re-converges from a small error instead of from the whole jump: for the paper's gains that
removes the 0.7 s slow mode from the step response, for the certified observer its tens of
ms. Between alarms the observer runs unchanged; after an alarm the sums restart from 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manip_model import ParameterError, TwoLinkArm, as_vector
from manip_model.arm import coriolis_coefficient, gravity_terms, mass_terms


class MomentumInnovation:
    """f_bar over each sample interval from the momentum balance (GM)."""

    def __init__(self, arm: TwoLinkArm | None = None, N=None, input_step: float = 1e-3,
                 max_step: float = 0.05) -> None:
        self.arm = arm or TwoLinkArm()
        self.N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
        if np.linalg.matrix_rank(self.N) < self.N.shape[1]:
            raise ParameterError('N must have full column rank')
        if not (input_step >= 0 and max_step > 0):
            raise ParameterError('need input_step >= 0 and max_step > 0')
        self._pinv = np.linalg.pinv(self.N)
        self._params = self.arm.params
        self.input_step = input_step
        self.max_step = max_step
        self.consistency = np.zeros(2)
        self.gaps = 0
        self._last: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None

    def _momentum(self, q, dq):
        """(p, beta) = (M(q) dq, C(q, dq)' dq - g(q)) from eq. (1)'s scalar terms (q, dq
        checked by update)."""
        P = self._params
        q1, q2, dq1, dq2 = float(q[0]), float(q[1]), float(dq[0]), float(dq[1])
        m11, m12, m22 = mass_terms(P, math.cos(q2))
        h = coriolis_coefficient(P, math.sin(q2))
        g1, g2 = gravity_terms(P, q1, q2)
        # C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]] (manip_model.arm)
        return (np.array([m11 * dq1 + m12 * dq2, m12 * dq1 + m22 * dq2]),
                np.array([-h * dq2 * dq1 + h * dq1 * dq2 - g1, -h * (dq1 + dq2) * dq1 - g2]))

    def update(self, t: float, q, dq, u) -> np.ndarray | None:
        """f_bar over (t_prev, t]; None at the first sample and after a gap."""
        q, dq, u = as_vector(q, 2, 'q'), as_vector(dq, 2, 'dq'), as_vector(u, 2, 'u')
        p, beta = self._momentum(q, dq)
        out = None
        if self._last is not None:
            t0, p0, beta0, u0 = self._last
            T = t - t0
            if 0.0 < T <= self.max_step:
                a = min(self.input_step, T)
                w = (p - p0 - (a * u0 + (T - a) * u) - 0.5 * T * (beta0 + beta)) / T
                out = self._pinv @ w
                self.consistency = w - self.N @ out
            else:
                self.gaps += 1
        self._last = (t, p, beta, u)
        return out


@dataclass
class JumpEvent:
    t: float              # time of the sample the event is emitted at [s]
    onset: float          # first sample of the alarm run: the jump is in the interval before
    level: np.ndarray     # the new fault level: f_bar of the event's sample [N m]
    delta: np.ndarray     # level minus the reference before the run [N m]
    samples: int          # samples from onset to the event


REFERENCES = ('measurement', 'estimate')


class JumpDetector:
    """Two-sided CUSUM on r = f_bar - reference (see the module docstring)."""

    def __init__(self, p: int = 1, jump_min: float = 6.0, threshold: float | None = None,
                 reference: str = 'measurement') -> None:
        if not (math.isfinite(jump_min) and jump_min > 0):
            raise ParameterError(f'jump_min must be > 0, got {jump_min}')
        if reference not in REFERENCES:
            raise ParameterError(f'reference must be one of {REFERENCES}, got {reference!r}')
        self.p = p
        self.reference = reference
        self.kappa = 0.25 * jump_min
        self.threshold = 0.5 * jump_min if threshold is None else threshold
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ParameterError(f'threshold must be > 0, got {threshold}')
        self.alarms = 0
        self.events: list[JumpEvent] = []
        self._prev: np.ndarray | None = None
        self._restart()

    def _restart(self) -> None:
        self.s_pos = np.zeros(self.p)
        self.s_neg = np.zeros(self.p)
        self._armed = False
        self._run: list[tuple[float, np.ndarray, np.ndarray]] = []  # since the sums left 0

    def update(self, t: float, f_bar, f_hat_prior=None) -> JumpEvent | None:
        """One sample of the measured fault f_bar (and, for reference='estimate', the
        observer's estimate before this sample); returns the event, else None."""
        f_bar = as_vector(f_bar, self.p, 'f_bar')
        if self.reference == 'estimate':
            if f_hat_prior is None:
                raise ParameterError("reference='estimate' needs f_hat_prior")
            ref = as_vector(f_hat_prior, self.p, 'f_hat_prior')
        else:
            ref, self._prev = self._prev, f_bar
            if ref is None:
                return None
        r = f_bar - ref
        self.s_pos = np.maximum(0.0, self.s_pos + r - self.kappa)
        self.s_neg = np.maximum(0.0, self.s_neg - r - self.kappa)
        if not self._armed and np.all(self.s_pos == 0.0) and np.all(self.s_neg == 0.0):
            self._run = []
            return None
        self._run.append((t, f_bar, ref))
        self._armed = self._armed or max(self.s_pos.max(), self.s_neg.max()) > self.threshold
        if not self._armed or len(self._run) < 2:
            return None
        ev = JumpEvent(t=t, onset=self._run[0][0], level=f_bar.copy(),
                       delta=f_bar - self._run[0][2], samples=len(self._run))
        self.alarms += 1
        self.events.append(ev)
        self._restart()
        return ev
