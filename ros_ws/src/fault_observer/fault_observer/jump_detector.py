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
H = jump_min / 2 [N m x samples] (a window of one sample and noiseless data; the window and
the noise floor below generalise both):

    S+_k = max(0, S+_{k-1} + r_k - kappa),   S-_k = max(0, S-_{k-1} - r_k - kappa),
    alarm when S+ or S- > H.

No false alarm is possible while |r| <= kappa (both sums stay 0): that is the design rule
(case 2: |r| <= 0.85 N m, the 0.9 N m step of its onset included, against kappa = 1.5 N m
at the default jump_min = 6 N m). A jump Delta crosses H at once if |Delta| - kappa > H
(|Delta| > 3/4 jump_min), and within two samples if it is split over two intervals and
|Delta| - 2 kappa > H (|Delta| > jump_min): every jump of at least jump_min is flagged. The
new level is f_bar of the first sample after the crossing that is not the run's first (that
one may hold a jump inside its interval): so the event comes one sample after the crossing
at most; for an 18 N m step at 200 Hz, 10 ms after the step. The onset reported is the change
point, the sample at which the crossing sum last left 0 (the jump happened in the interval
before it). Smaller jumps are left to
the observer (the certified one converges in tens of ms anyway).

Noisy sensors: the window and the noise floor
---------------------------------------------
f_bar differentiates the momentum over one sample, so white velocity noise of std s_v
reaches it as about M s_v sqrt(2) / T: 7 N m rms at 200 Hz for s_v = 0.01 rad/s, far above
kappa. Two things keep the rules above true on such data:

- the noise floor: the detector learns the std of f_bar's one-step change (a plain mean of
  |f_bar_k - f_bar_k-1| over its first SCALE_WARMUP changes, during which it raises nothing,
  then a running mean over ~100 samples whose input is clipped at SCALE_CLIP times it, so
  that a jump does not count as noise), and H is never below NOISE_FLOOR = 6 such stds (of
  the window's mean, below): on Gaussian noise, no false alarm in about 1e9 samples.
  Noiseless, the floor is far below jump_min / 2 and nothing changes;
- the window (`window`, the observer's jump_window): the CUSUM watches the mean of the last
  w samples of f_bar, whose noise is w times lower (the momentum difference over w samples),
  with kappa = jump_min / (4 w) per sample (a jump of jump_min moves the mean by jump_min / w
  on each of w samples). The event then waits until the window holds only samples after the
  crossing: w samples. A window of 10 at 200 Hz reported case 3's 18 N m step 55 ms after it
  on s_v = 0.01 rad/s (ftc-sim, docs/real_arm.md), where a window of one needs a jump of about
  60 N m to clear its floor.

The change point the event reports is where the crossing sum last left 0 (with noise, the
sums are seldom both 0, so a run is counted per sum), and delta is against the reference
there.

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
import sys
from dataclasses import dataclass

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import ParameterError, TwoLinkArm, as_vector
from manip_model.arm import coriolis_coefficient, friction_terms, gravity_terms, mass_terms
from manip_model.kernels import arm_params, source_key

# -- on floats and small arrays: the one implementation, compiled into the kernels below ----
# p = TwoLinkArm.params (manip_model.kernels.arm_params).
#
# MomentumInnovation's state S (INN_SIZE,): has_last, t, p (2), beta (2), u (2) of the last
# sample, then consistency (2), the gap count, and the last sample's q (2), dq (2).
# JumpDetector's state: sums (WINDOW_ROW + window, m) (below), prev (m,) the last window
# mean, run (1 + m,) the armed alarm's change point and each component's reference there,
# flags int64 (N_FLAGS,) (below).
INN_HAS_LAST, INN_T, INN_P, INN_BETA, INN_U, INN_CONSISTENCY, INN_GAPS = 0, 1, 2, 4, 6, 8, 10
INN_X, INN_SIZE = 11, 15  # the last sample's (q, dq), to re-express p and beta (remodel)
ARMED, HAS_PREV, RUN_N, ALARMS, RING_POS, RING_N, SCALE_N, ARMED_BY, SINCE_ARMED = range(9)
N_FLAGS = 9
# JumpDetector's sums (WINDOW_ROW + window, m): rows S+, S-; the noise scale (a running mean
# of |f_bar_k - f_bar_k-1|); per side (+, -) the time each sum last left 0 (its change
# point), the reference then, and the samples since; then the ring of the last `window` f_bar
SCALE_ROW, CHANGE_T, CHANGE_REF, CHANGE_N, WINDOW_ROW = 2, 3, 5, 7, 9
SCALE_GAIN = 0.01     # the noise scale's running mean: over ~100 samples (0.5 s at 200 Hz)
SCALE_WARMUP = 100    # samples it is learnt on before the first alarm (0.5 s at 200 Hz)
SCALE_CLIP = 5.0      # to this many times the scale: a jump's own change is not noise
# mean |d| -> std of d for Gaussian noise
SCALE_TO_STD = math.sqrt(math.pi / 2.0)
# the threshold's floor in stds of the change of the window's mean: no false alarm on
# Gaussian noise in ~1e9 samples (a 6-sigma excursion)
NOISE_FLOOR = 6.0


@register_jitable
def momentum_terms(p, q1, q2, dq1, dq2):
    """(p1, p2, beta1, beta2): p = M(q) dq, beta = C(q, dq)' dq - g(q) - F(dq) from eq. (1)'s
    scalar terms; C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]] (manip_model.arm); F the model's
    friction (0 for the paper's arm)."""
    m11, m12, m22 = mass_terms(p, math.cos(q2))
    h = coriolis_coefficient(p, math.sin(q2))
    g1, g2 = gravity_terms(p, q1, q2)
    fr1, fr2 = friction_terms(p, dq1, dq2)
    return (m11 * dq1 + m12 * dq2, m12 * dq1 + m22 * dq2,
            -h * dq2 * dq1 + h * dq1 * dq2 - g1 - fr1, -h * (dq1 + dq2) * dq1 - g2 - fr2)


@register_jitable
def innovation_update(p, N, pinv, input_step, max_step, S, t, q, dq, u, f_bar):
    """(GM) over (t_prev, t] into f_bar (m,); False at the first sample and after a gap."""
    p1, p2, b1, b2 = momentum_terms(p, q[0], q[1], dq[0], dq[1])
    out = False
    if S[INN_HAS_LAST] != 0.0:
        T = t - S[INN_T]
        if 0.0 < T <= max_step:
            a = min(input_step, T)
            w0 = (p1 - S[INN_P] - (a * S[INN_U] + (T - a) * u[0])
                  - 0.5 * T * (S[INN_BETA] + b1)) / T
            w1 = (p2 - S[INN_P + 1] - (a * S[INN_U + 1] + (T - a) * u[1])
                  - 0.5 * T * (S[INN_BETA + 1] + b2)) / T
            for j in range(pinv.shape[0]):
                f_bar[j] = pinv[j, 0] * w0 + pinv[j, 1] * w1
            n0, n1 = 0.0, 0.0
            for j in range(N.shape[1]):
                n0 += N[0, j] * f_bar[j]
                n1 += N[1, j] * f_bar[j]
            S[INN_CONSISTENCY], S[INN_CONSISTENCY + 1] = w0 - n0, w1 - n1
            out = True
        else:
            S[INN_GAPS] += 1.0
    S[INN_HAS_LAST], S[INN_T] = 1.0, t
    S[INN_P], S[INN_P + 1], S[INN_BETA], S[INN_BETA + 1] = p1, p2, b1, b2
    S[INN_U], S[INN_U + 1] = u[0], u[1]
    S[INN_X], S[INN_X + 1], S[INN_X + 2], S[INN_X + 3] = q[0], q[1], dq[0], dq[1]
    return out


@register_jitable
def innovation_remodel(p, S):
    """The last sample's p and beta under the model p from now on (a learned model that
    changed): the next interval's momentum balance then holds one model at both ends, so a
    model that moves is not read as a jump of the fault."""
    if S[INN_HAS_LAST] != 0.0:
        p1, p2, b1, b2 = momentum_terms(p, S[INN_X], S[INN_X + 1], S[INN_X + 2], S[INN_X + 3])
        S[INN_P], S[INN_P + 1], S[INN_BETA], S[INN_BETA + 1] = p1, p2, b1, b2


@register_jitable
def jump_update(kappa, threshold, use_estimate, sums, prev, run, flags, t, f_bar, f_hat_prior,
                delta):
    """One sample of the CUSUM (JumpDetector.update; `use_estimate`: reference='estimate',
    against f_hat_prior). Returns (samples, onset): the alarm's length in samples from its
    change point (0: no event) and the change point's sample time [s]; with an event, f_bar
    (m,) is set to the new level (the window's mean) and delta (m,) to it minus the reference
    at the change point."""
    m = f_bar.shape[0]
    b = sums.shape[0] - WINDOW_ROW
    pos, n = flags[RING_POS], flags[RING_N]
    # the noise scale, from the raw measurement's one-step change: the plain mean over the
    # first SCALE_WARMUP changes, then a running mean whose input is clipped (a jump's own
    # change is not noise)
    warm = flags[SCALE_N] >= SCALE_WARMUP
    gain = SCALE_GAIN if warm else 1.0 / (flags[SCALE_N] + 1)
    for j in range(m):
        if n > 0:
            d = abs(f_bar[j] - sums[WINDOW_ROW + (pos - 1) % b, j])
            if warm:
                d = min(d, SCALE_CLIP * sums[SCALE_ROW, j])
            sums[SCALE_ROW, j] += gain * (d - sums[SCALE_ROW, j])
        sums[WINDOW_ROW + pos, j] = f_bar[j]
    if n > 0:
        flags[SCALE_N] += 1
    flags[RING_POS] = (pos + 1) % b
    flags[RING_N] = min(n + 1, b)
    if flags[RING_N] < b:
        return 0, 0.0
    y = np.empty(m)
    for j in range(m):
        acc = 0.0
        for i in range(b):
            acc += sums[WINDOW_ROW + i, j]
        y[j] = acc / b if b > 1 else acc
    ref = np.empty(m)
    if use_estimate:
        ref[:] = f_hat_prior
    else:
        had = flags[HAS_PREV]
        ref[:] = prev
        prev[:] = y
        flags[HAS_PREV] = 1
        if not had:
            return 0, 0.0
    if not warm:
        return 0, 0.0  # no alarm before the noise is known
    H = threshold
    for j in range(m):
        # the noise floor: NOISE_FLOOR std of the change of the window's mean between windows
        H = max(H, NOISE_FLOOR * SCALE_TO_STD * sums[SCALE_ROW, j] / b)
    for j in range(m):
        r = y[j] - ref[j]
        for side in range(2):
            s = max(0.0, sums[side, j] + (r if side == 0 else -r) - kappa)
            if s > 0.0 and sums[side, j] == 0.0:
                # the sum leaves 0: this sample is its change point
                sums[CHANGE_T + side, j], sums[CHANGE_REF + side, j] = t, ref[j]
                sums[CHANGE_N + side, j] = 0.0
            sums[side, j] = s
            if s > 0.0:
                sums[CHANGE_N + side, j] += 1.0
            if not flags[ARMED] and s > H:
                flags[ARMED], flags[ARMED_BY] = 1, side * m + j
                flags[RUN_N], flags[SINCE_ARMED] = int(sums[CHANGE_N + side, j]), -1
    if flags[ARMED] and flags[SINCE_ARMED] == -1:
        # armed at this sample: the change point and the references there, kept until the
        # event (the sums may leave 0 again while it waits)
        side, jj = flags[ARMED_BY] // m, flags[ARMED_BY] % m
        run[0] = sums[CHANGE_T + side, jj]
        for j in range(m):
            k = 0 if sums[0, j] >= sums[1, j] else 1
            run[1 + j] = ref[j] if sums[k, j] == 0.0 else sums[CHANGE_REF + k, j]
        run[1 + jj] = sums[CHANGE_REF + side, jj]
    if not flags[ARMED]:
        return 0, 0.0
    flags[SINCE_ARMED] += 1
    # the level once the window holds only samples after the jump: for a window of one,
    # one sample past the change point (whose interval may hold the jump), so at the crossing
    # unless it is the change point itself; for a window of w, w samples past the crossing
    if b == 1:
        if flags[RUN_N] + flags[SINCE_ARMED] < 2:
            return 0, 0.0
    elif flags[SINCE_ARMED] < b:
        return 0, 0.0
    onset = run[0]
    for j in range(m):
        # each component against its reference at the change point (the arming one's), or
        # at its own in the direction of its larger sum (none: the reference then)
        f_bar[j] = y[j]
        delta[j] = y[j] - run[1 + j]
    samples = flags[RUN_N] + flags[SINCE_ARMED]
    flags[ALARMS] += 1
    jump_restart(sums, flags)
    return samples, onset


@register_jitable
def jump_restart(sums, flags):
    """The sums from 0 after an alarm (the window and the noise scale go on)."""
    sums[0, :] = 0.0
    sums[1, :] = 0.0
    flags[ARMED] = 0
    flags[RUN_N] = 0
    flags[SINCE_ARMED] = 0


def _build(key: int):
    """The cached kernels; `key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False)
    def innovation_jit(p, N, pinv, input_step, max_step, S, t, q, dq, u, f_bar):
        key  # noqa: B018  (keys the cache on the arm's and this module's source)
        return innovation_update(p, N, pinv, input_step, max_step, S, t, q, dq, u, f_bar)

    @njit(cache=True, fastmath=False)
    def jump_jit(kappa, threshold, use_estimate, sums, prev, run, flags, t, f_bar,
                 f_hat_prior, delta):
        key  # noqa: B018
        return jump_update(kappa, threshold, use_estimate, sums, prev, run, flags, t, f_bar,
                           f_hat_prior, delta)

    return innovation_jit, jump_jit


innovation_jit, jump_jit = _build(source_key(sys.modules[__name__]))


class MomentumInnovation:
    """f_bar over each sample interval from the momentum balance (GM): the compiled
    innovation_update on the state S."""

    def __init__(self, arm: TwoLinkArm | None = None, N=None, input_step: float = 1e-3,
                 max_step: float = 0.05) -> None:
        self.arm = arm or TwoLinkArm()
        self.N = np.ascontiguousarray(np.ones((2, 1)) if N is None
                                      else np.asarray(N, float).reshape(2, -1))
        if np.linalg.matrix_rank(self.N) < self.N.shape[1]:
            raise ParameterError('N must have full column rank')
        if not (input_step >= 0 and max_step > 0):
            raise ParameterError('need input_step >= 0 and max_step > 0')
        self._pinv = np.ascontiguousarray(np.linalg.pinv(self.N))
        self._p = arm_params(self.arm)
        self.input_step = input_step
        self.max_step = max_step
        self.S = np.zeros(INN_SIZE)
        # compile (or load from numba's cache) now, on a scratch state
        z = np.zeros(2)
        innovation_jit(self._p, self.N, self._pinv, input_step, max_step, np.zeros(INN_SIZE), 0.0,
                       z, z, z, np.zeros(self.N.shape[1]))

    @property
    def consistency(self) -> np.ndarray:
        return self.S[INN_CONSISTENCY:INN_CONSISTENCY + 2].copy()

    @property
    def gaps(self) -> int:
        return int(self.S[INN_GAPS])

    def remodel(self, arm: TwoLinkArm) -> None:
        """The model from now on, the last sample's momentum re-expressed in it
        (innovation_remodel)."""
        self.arm = arm
        self._p[:] = arm.params
        innovation_remodel(self._p, self.S)

    def _momentum(self, q, dq):
        """(p, beta) = (M(q) dq, C(q, dq)' dq - g(q) - F(dq)) (momentum_terms)."""
        p1, p2, b1, b2 = momentum_terms(self._p, float(q[0]), float(q[1]), float(dq[0]),
                                        float(dq[1]))
        return np.array([p1, p2]), np.array([b1, b2])

    def update(self, t: float, q, dq, u) -> np.ndarray | None:
        """f_bar over (t_prev, t]; None at the first sample and after a gap."""
        q, dq, u = as_vector(q, 2, 'q'), as_vector(dq, 2, 'dq'), as_vector(u, 2, 'u')
        f_bar = np.empty(self.N.shape[1])
        return f_bar if innovation_jit(self._p, self.N, self._pinv, self.input_step,
                                       self.max_step, self.S, float(t), q, dq, u,
                                       f_bar) else None


@dataclass
class JumpEvent:
    t: float              # time of the sample the event is emitted at [s]
    onset: float          # the change point (the crossing sum left 0): the jump is just before
    level: np.ndarray     # the new fault level: the window's mean f_bar at the event [N m]
    delta: np.ndarray     # level minus the reference before the run [N m]
    samples: int          # samples from onset to the event


REFERENCES = ('measurement', 'estimate')


class JumpDetector:
    """Two-sided CUSUM on r = f_bar - reference (see the module docstring): the compiled
    jump_update on the state arrays."""

    def __init__(self, p: int = 1, jump_min: float = 6.0, threshold: float | None = None,
                 reference: str = 'measurement', window: int = 1) -> None:
        if not (math.isfinite(jump_min) and jump_min > 0):
            raise ParameterError(f'jump_min must be > 0, got {jump_min}')
        if not (isinstance(window, int) and window >= 1):
            raise ParameterError(f'window must be an integer >= 1, got {window!r}')
        self.window = window
        if reference not in REFERENCES:
            raise ParameterError(f'reference must be one of {REFERENCES}, got {reference!r}')
        self.p = p
        self.reference = reference
        # per sample: a step of jump_min moves the window's mean by jump_min / window over
        # `window` samples
        self.kappa = 0.25 * jump_min / window
        self.threshold = 0.5 * jump_min if threshold is None else threshold
        if not (math.isfinite(self.threshold) and self.threshold > 0):
            raise ParameterError(f'threshold must be > 0, got {threshold}')
        self.events: list[JumpEvent] = []
        self.sums, self.prev = np.zeros((WINDOW_ROW + window, p)), np.zeros(p)
        self.run, self.flags = np.zeros(1 + p), np.zeros(N_FLAGS, np.int64)
        z = np.zeros(p)
        # compile (or load from numba's cache) now, on a scratch state
        jump_jit(self.kappa, self.threshold, False, np.zeros((WINDOW_ROW + window, p)),
                 z.copy(), np.zeros(1 + p), np.zeros(N_FLAGS, np.int64), 0.0, z.copy(), z,
                 z.copy())

    def hold(self) -> None:
        """No alarm at the next sample, as in the warm-up (whose plain mean the noise scale
        goes on with): called at every sample while a learned model is still settling."""
        self.flags[SCALE_N] = min(self.flags[SCALE_N], SCALE_WARMUP - 1)

    def rearm(self) -> None:
        """The window and its reference afresh from the next sample, the sums from 0, the
        noise scale kept: after the model under the measurement changed (a payload taken),
        whose level then moved with it, which is no jump of the fault."""
        jump_restart(self.sums, self.flags)
        self.flags[RING_N] = self.flags[RING_POS] = self.flags[HAS_PREV] = 0

    @property
    def noise_std(self) -> np.ndarray:
        """The std [N m] of the raw measurement's one-step change, as estimated."""
        return SCALE_TO_STD * self.sums[SCALE_ROW].copy()

    @property
    def effective_threshold(self) -> float:
        """H with its noise floor [N m], as the next sample would use it."""
        return max(self.threshold, NOISE_FLOOR * float(np.max(self.noise_std)) / self.window)

    @property
    def s_pos(self) -> np.ndarray:
        return self.sums[0].copy()

    @property
    def s_neg(self) -> np.ndarray:
        return self.sums[1].copy()

    @property
    def alarms(self) -> int:
        return int(self.flags[ALARMS])

    def update(self, t: float, f_bar, f_hat_prior=None) -> JumpEvent | None:
        """One sample of the measured fault f_bar (and, for reference='estimate', the
        observer's estimate before this sample); returns the event, else None."""
        f_bar = as_vector(f_bar, self.p, 'f_bar').copy()  # (set to the level at an event)
        estimate = self.reference == 'estimate'
        if estimate:
            if f_hat_prior is None:
                raise ParameterError("reference='estimate' needs f_hat_prior")
            prior = as_vector(f_hat_prior, self.p, 'f_hat_prior')
        else:
            prior = f_bar
        delta = np.empty(self.p)
        samples, onset = jump_jit(self.kappa, self.threshold, estimate, self.sums, self.prev,
                                  self.run, self.flags, float(t), f_bar, prior, delta)
        if not samples:
            return None
        ev = JumpEvent(t=t, onset=onset, level=f_bar.copy(), delta=delta, samples=int(samples))
        self.events.append(ev)
        return ev
