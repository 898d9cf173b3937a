"""Delay compensation: predict the arm's state at the time a command will act, from the last
delayed sample and the commands issued since. Pure: seconds, rad, N m.

Two predictors with one interface, `predict(t_sample, x_sample, u_sample, t_target, f_hat)`:

* ExactPredictor re-integrates the model (RK4, step h) from the sample over the command history
  every call: the reference, but hundreds of model steps per call at td = 0.5 s, 1 kHz.
* IncrementalPredictor keeps a running model trajectory advanced by one control interval per
  call, shifted by the mismatch between the model and each new sample at the sample's time (a
  Smith-predictor correction carried as one offset), and replaced every few tens of calls by a
  shadow trajectory integrated exactly from a recent sample a chunk of steps per call. With an
  exact model it equals ExactPredictor to round-off; with a mismatch, its error is what the
  offset does not propagate through the dynamics between replacements (bench/predictor.py
  and the tests measure it). A sample outside its buffer, or a gap, re-anchors it.

Commands are held from the time they act (`record(t, u, f_hat)`) until the next one, each
with the fault estimate the controller held when it issued it: the model's torque on that
piece is u + N f_hat. (Holding one f_hat over the whole horizon instead costs 0.1 rad of
joint-2 prediction error at td = 0.5 s on the 0.7 N m/s ramp of case 3.) Before the first
recorded command, the torque the plant reported in the sample (`u_sample`) and the `f_hat`
of the call are assumed held. With `fault_history='latest'` the f_hat of each call replaces
the recorded ones over the whole horizon instead: right for an estimate in the delayed frame
(the observer's), whose newest value is the best guess for everything after its sample,
while the recorded values are older still. Given the estimate's slope too (`f_rate`), each
piece gets the estimate extrapolated to it: a ramp fault then costs no lag at all.

The walk over the history's pieces and the RK4 on each (`pieces`, `run_pieces`: plain
functions on arrays, compiled by numba and cached like manip_model.kernels) is the one path
both predictors integrate with.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import NonFiniteError, ParameterError, TwoLinkArm
from manip_model.integrators import rk4_arm_hold_scalar
from manip_model.kernels import arm_params, source_key

PREDICTORS = ('exact', 'incremental')
FAULT_HISTORIES = ('recorded', 'latest')


@register_jitable
def history_record(T, U, I, horizon, t, tau):
    """CommandHistory.record on its arrays T (cap,), U (cap, 2) and I = (start, n): a
    re-issued instant replaces the old command (and any later), the live entries move to
    the front when the end is reached, and entries older than the horizon (but the one
    active at its start) are dropped. False if there is no room even at the front."""
    start, n = I[0], I[1]
    if n and t <= T[start + n - 1]:
        n = np.searchsorted(T[start:start + n], t, side='left')
    if start + n == T.shape[0]:
        for r in range(n):
            T[r] = T[start + r]
            U[r] = U[start + r]
        start = 0
        if n == T.shape[0]:
            I[0], I[1] = start, n
            return False
    T[start + n] = t
    U[start + n, 0], U[start + n, 1] = tau[0], tau[1]
    n += 1
    # keep the horizon plus the command active at its start
    cut = np.searchsorted(T[start:start + n], t - horizon, side='left') - 1
    if cut > 64:
        start += cut
        n -= cut
    I[0], I[1] = start, n
    return True


class CommandHistory:
    """(t_i, tau_i): the model torque tau_i = u_i + N f_hat_i acts from t_i until t_{i+1}.
    Times strictly increasing; held in arrays (`t`, `u`: views) for the compiled walk, and
    recorded by the compiled history_record."""

    def __init__(self, horizon: float, capacity: int = 1024) -> None:
        self.horizon = horizon
        self._t = np.empty(capacity)
        self._u = np.empty((capacity, 2))
        self.I = np.zeros(2, np.int64)
        # compile (or load from numba's cache) now
        record_jit(np.empty(2), np.empty((2, 2)), np.zeros(2, np.int64), 1.0, 0.0,
                   np.zeros(2))
        pieces_jit(self.t, self.u, 0.0, 0.0, np.zeros(2))

    @property
    def t(self) -> np.ndarray:
        return self._t[self.I[0]:self.I[0] + self.I[1]]

    @property
    def u(self) -> np.ndarray:
        return self._u[self.I[0]:self.I[0] + self.I[1]]

    def record(self, t: float, tau) -> None:
        start, n = self.I
        if start + n == len(self._t) and n > len(self._t) // 2:
            keep_t, keep_u = self.t.copy(), self.u.copy()  # more room (and at the front)
            self._t, self._u = np.empty(2 * len(self._t)), np.empty((2 * len(self._t), 2))
            self._t[:n], self._u[:n] = keep_t, keep_u
            self.I[0] = 0
        record_jit(self._t, self._u, self.I, self.horizon, float(t),
                   np.ascontiguousarray(tau, dtype=float))

    def segments(self, t0: float, t1: float, u_before: np.ndarray):
        """Yield (a, b, u) covering [t0, t1) with the command held on each piece."""
        a, b, u = pieces_jit(self.t, self.u, t0, t1, np.asarray(u_before, float))
        for k in range(len(a)):
            yield float(a[k]), float(b[k]), u[k]


@register_jitable
def pieces(hist_t, hist_u, t0, t1, u_before):
    """The pieces (a, b, u) covering [t0, t1) with the command of the history (hist_t
    strictly increasing, hist_u its torques) held on each; before its first entry
    u_before. Returns arrays a (k,), b (k,), u (k, 2)."""
    n = hist_t.shape[0]
    i = np.searchsorted(hist_t, t0, side='right') - 1
    out_a, out_b, out_u = np.empty(n + 1), np.empty(n + 1), np.empty((n + 1, 2))
    k = 0
    a = t0
    u = hist_u[i] if i >= 0 else u_before
    j = i + 1
    while a < t1:
        b = min(hist_t[j], t1) if j < n else t1
        if b > a:
            out_a[k], out_b[k], out_u[k] = a, b, u
            k += 1
        a = b
        if j < n:
            u = hist_u[j]
        j += 1
    return out_a[:k], out_b[:k], out_u[:k]


@register_jitable
def run_pieces_into(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset,
                    out_b, out_x):
    """run_pieces writing the piece ends and states into out_b, out_x (room for
    len(hist_t) + 1 rows; x is read before any is written); returns the number of pieces.
    The walk is `pieces`'."""
    n = hist_t.shape[0]
    i = np.searchsorted(hist_t, t0, side='right') - 1
    u0, u1 = (hist_u[i, 0], hist_u[i, 1]) if i >= 0 else (u_before[0], u_before[1])
    q1, q2, dq1, dq2 = x[0] + offset[0], x[1] + offset[1], x[2] + offset[2], x[3] + offset[3]
    k = 0
    a = t0
    j = i + 1
    while a < t1:
        b = min(hist_t[j], t1) if j < n else t1
        if b > a:
            steps = max(1, math.ceil((b - a) / h - 1e-9))
            mid = 0.5 * (a + b) - t_ref
            q1, q2, dq1, dq2 = rk4_arm_hold_scalar(p, q1, q2, dq1, dq2,
                                                   u0 + (f0[0] + slope[0] * mid),
                                                   u1 + (f0[1] + slope[1] * mid),
                                                   (b - a) / steps, steps)
            out_b[k] = b
            out_x[k, 0], out_x[k, 1] = q1 - offset[0], q2 - offset[1]
            out_x[k, 2], out_x[k, 3] = dq1 - offset[2], dq2 - offset[3]
            k += 1
        a = b
        if j < n:
            u0, u1 = hist_u[j, 0], hist_u[j, 1]
        j += 1
    return k


@register_jitable
def run_pieces(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset):
    """The model from x + offset at t0 to t1 over the history's pieces: on a piece [a, b)
    RK4 in ceil((b - a) / h) equal steps under its torque plus f0 + slope (mid - t_ref) (the
    fault torque of the call, moved to the piece's midpoint; zeros add nothing). Returns
    the piece ends b (k,) and the states there less the offset (k, 4)."""
    out_b, out_x = np.empty(hist_t.shape[0] + 1), np.empty((hist_t.shape[0] + 1, 4))
    k = run_pieces_into(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset,
                        out_b, out_x)
    return out_b[:k], out_x[:k]


@register_jitable
def exact_predict(p, hist_t, hist_u, t_sample, x_sample, before, f0, slope, t_target, h,
                  x_out):
    """ExactPredictor.predict after its horizon check: the model from the sample to t_target
    over the history (run_pieces) into x_out; False if that went non-finite. A target at or
    before the sample gives the sample itself."""
    x_out[:] = x_sample
    if t_target <= t_sample:
        return True
    ends, states = run_pieces(p, hist_t, hist_u, t_sample, t_target, before, f0, slope,
                              t_sample, h, x_sample, np.zeros(4))
    if ends.shape[0]:
        x_out[:] = states[ends.shape[0] - 1]
    for j in range(4):
        if not math.isfinite(x_out[j]):
            return False
    return True


# -- the incremental predictor's call, on state arrays (IncrementalPredictor's whole logic) ----
# A trajectory (the running model M, the shadow S) is rows [start, start + n) of T (cap,) and
# X (cap, 4), its (start, n) in I at `at`. I int64 (8,): M's start and n, S's start and n,
# has_shadow, reanchors, swaps, has_f_last. offset (4,) the running model's; before0 (2,)
# the shadow's torque before the history; f_last (m,) the estimate of the last call.
M_START, M_N, S_START, S_N, HAS_SHADOW, REANCHORS, SWAPS, HAS_F_LAST = range(8)
#: what incremental_predict returns
PREDICTED, NON_FINITE, NO_ROOM = 0, 1, 2
MODEL_EPS = 1e-12  # [s] times this close are the same instant (round-off of sums of h)


@register_jitable
def model_at(T, X, start, n, t, out):
    """The trajectory's state at t by linear interpolation into out (4,); False outside."""
    if n == 0 or t < T[start] - MODEL_EPS or t > T[start + n - 1] + MODEL_EPS:
        return False
    i = start + np.searchsorted(T[start:start + n], t, side='left')
    if i == start + n:
        out[:] = X[start + n - 1]
    elif abs(T[i] - t) <= MODEL_EPS or i == start:
        out[:] = X[i]
    else:
        w = (t - T[i - 1]) / (T[i] - T[i - 1])
        for j in range(4):
            out[j] = (1.0 - w) * X[i - 1, j] + w * X[i, j]
    return True


@register_jitable
def extend(p, hist_t, hist_u, T, X, I, at, t_end, before, f0, slope, t_ref, h, offset):
    """Run the trajectory (rows of T, X at I[at], I[at + 1]) on to t_end over the history
    (run_pieces_into, at most one piece per history entry and one); False if it has no room
    for them even after moving it to the front."""
    start, n = I[at], I[at + 1]
    room = hist_t.shape[0] + 1
    if start + n + room > T.shape[0]:
        for r in range(n):
            T[r] = T[start + r]
            X[r] = X[start + r]
        start = I[at] = 0
        if n + room > T.shape[0]:
            return False
    last = start + n - 1
    k = run_pieces_into(p, hist_t, hist_u, T[last], t_end, before, f0, slope, t_ref, h,
                        X[last], offset, T[last + 1:], X[last + 1:])
    I[at + 1] = n + k
    return True


@register_jitable
def incremental_predict(p, hist_t, hist_u, h, chunk, refresh, t_sample, x_sample,
                        before, f0, slope, f_hat, t_target, MT, MX, ST, SX, I, offset,
                        before0, f_last, x_out):
    """IncrementalPredictor.predict on its state: the predicted state at t_target into x_out;
    returns PREDICTED, NON_FINITE (the running model is then forgotten) or NO_ROOM. before:
    the torque before the history; (f0, slope): the fault torque added to each piece, moved
    from t_sample (ExactPredictor._ext)."""
    zero = np.zeros(4)
    tmp = np.empty(4)
    moved = False
    if I[HAS_F_LAST]:
        worst = 0.0
        for j in range(f_hat.shape[0]):
            worst = max(worst, abs(f_hat[j] - f_last[j]))
        moved = worst > refresh
    f_last[:] = f_hat
    I[HAS_F_LAST] = 1
    n = I[M_N]
    if (moved or n == 0 or t_target < MT[I[M_START] + n - 1]
            or t_target - MT[I[M_START] + n - 1] > 0.1
            or not model_at(MT, MX, I[M_START], n, t_sample, tmp)):
        I[REANCHORS] += 1
        I[M_START], I[M_N] = 0, 1
        MT[0] = t_sample
        MX[0] = x_sample
        offset[:] = 0.0
        I[HAS_SHADOW] = 0
    if t_target > MT[I[M_START] + I[M_N] - 1]:
        if not extend(p, hist_t, hist_u, MT, MX, I, M_START, t_target, before, f0, slope,
                      t_sample, h, offset):
            return NO_ROOM
    # the shadow: integrated exactly from a recent sample, chunk steps a call
    if not I[HAS_SHADOW]:
        I[S_START], I[S_N], I[HAS_SHADOW] = 0, 1, 1
        ST[0] = t_sample
        SX[0] = x_sample
        before0[:] = before
    s_last = ST[I[S_START] + I[S_N] - 1]
    if not extend(p, hist_t, hist_u, ST, SX, I, S_START, min(t_target, s_last + chunk * h),
                  before0, f0, slope, t_sample, h, zero):
        return NO_ROOM
    if ST[I[S_START] + I[S_N] - 1] >= t_target - MODEL_EPS:
        # caught up: the exactly integrated shadow becomes the running model
        n = I[S_N]
        MT[:n] = ST[I[S_START]:I[S_START] + n]
        MX[:n] = SX[I[S_START]:I[S_START] + n]
        I[M_START], I[M_N] = 0, n
        offset[:] = 0.0
        I[HAS_SHADOW] = 0
        I[SWAPS] += 1
    model_at(MT, MX, I[M_START], I[M_N], t_sample, tmp)
    for j in range(4):
        offset[j] = x_sample[j] - tmp[j]
    start, n = I[M_START], I[M_N]
    cut = np.searchsorted(MT[start:start + n], t_sample, side='left') - 1
    if cut > 256:
        I[M_START], I[M_N] = start + cut, n - cut
    last = I[M_START] + I[M_N] - 1
    finite = True
    for j in range(4):
        x_out[j] = MX[last, j] + offset[j]
        finite = finite and math.isfinite(x_out[j])
    if not finite:
        # a sample (or a command) the model cannot carry: forget the running model, so the
        # next call re-anchors on its own sample instead of staying poisoned
        I[M_N] = 0
        I[HAS_SHADOW] = 0
        offset[:] = 0.0
        return NON_FINITE
    return PREDICTED


def _build(source_key: int):
    """The cached kernels; `source_key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False)
    def pieces_jit(hist_t, hist_u, t0, t1, u_before):
        """`pieces`, compiled."""
        source_key  # noqa: B018  (keys the cache on the arm's source)
        return pieces(hist_t, hist_u, t0, t1, u_before)

    @njit(cache=True, fastmath=False)
    def incremental_jit(p, hist_t, hist_u, h, chunk, refresh, t_sample, x_sample,
                        before, f0, slope, f_hat, t_target, MT, MX, ST, SX, I, offset,
                        before0, f_last, x_out):
        """`incremental_predict`, compiled."""
        source_key  # noqa: B018
        return incremental_predict(p, hist_t, hist_u, h, chunk, refresh, t_sample,
                                   x_sample, before, f0, slope, f_hat, t_target, MT, MX, ST,
                                   SX, I, offset, before0, f_last, x_out)

    @njit(cache=True, fastmath=False)
    def exact_jit(p, hist_t, hist_u, t_sample, x_sample, before, f0, slope, t_target, h,
                  x_out):
        """`exact_predict`, compiled."""
        source_key  # noqa: B018
        return exact_predict(p, hist_t, hist_u, t_sample, x_sample, before, f0, slope,
                             t_target, h, x_out)

    @njit(cache=True, fastmath=False)
    def record_jit(T, U, I, horizon, t, tau):
        """`history_record`, compiled."""
        source_key  # noqa: B018
        return history_record(T, U, I, horizon, t, tau)

    return pieces_jit, incremental_jit, exact_jit, record_jit


pieces_jit, incremental_jit, exact_jit, record_jit = _build(source_key(sys.modules[__name__]))
_ZERO2, _ZERO4 = np.zeros(2), np.zeros(4)


class HorizonError(ValueError):
    """The prediction horizon (target - sample time) is outside [0, max_horizon]."""


def check_horizon(t_sample: float, t_target: float, max_horizon: float) -> None:
    horizon = t_target - t_sample
    if not 0.0 <= horizon <= max_horizon:
        raise HorizonError(f'prediction horizon {horizon:.6g} s outside [0, {max_horizon:g}] s '
                           '(sample stamp and clock disagree)')


class ExactPredictor:
    """Re-integrates from the sample to the target over the command history at step h.

    `horizon` [s] is the longest prediction accepted (and the command history kept).
    """

    def __init__(self, arm: TwoLinkArm, N, h: float = 1e-3, horizon: float = 5.0,
                 fault_history: str = 'recorded') -> None:
        if fault_history not in FAULT_HISTORIES:
            raise ParameterError(f'fault_history must be one of {FAULT_HISTORIES}')
        self.fault_history = fault_history
        if not h > 0.0:
            raise ParameterError(f'prediction step must be > 0, got {h}')
        self.arm = arm
        self._params = arm_params(arm)
        # compile (or load from numba's cache) before the loop, not at its first tick
        exact_jit(self._params, np.zeros(1), np.zeros((1, 2)), 0.0, _ZERO4, _ZERO2, _ZERO2,
                  _ZERO2, h, h, np.empty(4))
        self.N = np.asarray(N, dtype=float).reshape(2, -1)
        self.h = h
        self.history = CommandHistory(horizon)

    def set_arm(self, arm: TwoLinkArm) -> None:
        """The model from the next prediction on (a learned one), in place: the compiled
        walks read this array. The incremental predictor's running trajectory moves onto it
        as its shadow re-anchors."""
        self.arm = arm
        self._params[:] = arm.params

    def record(self, t_act: float, u, f_hat) -> None:
        """Command u [N m] acts from t_act [s]; the controller's fault estimate then: f_hat."""
        u = np.asarray(u, float)
        if self.fault_history == 'latest':
            self.history.record(t_act, u)
            return
        nf = self.N @ np.asarray(f_hat, float)
        self.history.record(t_act, u + nf)
        self._last_u, self._last_nf = u.copy(), nf

    def fault_from(self, t: float, f) -> None:
        """'recorded' history: the fault is f from t [s] on (the tick's: the oracle's value
        carried to it). The piece t falls in is split there, the command held with the new
        fault from t, so that a jump is integrated from the tick that saw it, not from the
        command's instant on (one command latency later: 0.02 rad of prediction after case
        3's 18 N m jump at td = 0.5 s). Nothing when the history is empty, t is not after
        its last entry, or the fault torque is the one held."""
        last_nf = getattr(self, '_last_nf', None)
        if self.fault_history != 'recorded' or last_nf is None:
            return
        hist = self.history
        nf = self.N @ np.asarray(f, float)
        if hist.I[1] == 0 or not t > hist.t[-1] or \
                (nf[0] == last_nf[0] and nf[1] == last_nf[1]):
            return
        hist.record(t, self._last_u + nf)
        self._last_nf = nf

    def _ext(self, f_hat, f_rate) -> tuple[np.ndarray, np.ndarray]:
        """(f0, slope) of the fault torque added to a recorded piece [a, b): with 'latest',
        N f_hat of the call, moved along f_rate [1/s] (the estimate's slope) to the piece's
        midpoint, f0 + slope (mid - t_sample); else zeros."""
        if self.fault_history != 'latest':
            return _ZERO2, _ZERO2
        f0 = self.N @ np.asarray(f_hat, float)
        return f0, _ZERO2 if f_rate is None else self.N @ np.asarray(f_rate, float)

    def _before(self, u_sample, f_hat) -> np.ndarray:
        """Torque before the first recorded command, less what _ext adds."""
        u = np.asarray(u_sample, float)
        return u if self.fault_history == 'latest' else u + self.N @ np.asarray(f_hat, float)

    def predict(self, t_sample: float, x_sample, u_sample, t_target: float, f_hat,
                f_rate=None) -> np.ndarray:
        check_horizon(t_sample, t_target, self.history.horizon)
        x = np.empty(4)
        f0, slope = self._ext(f_hat, f_rate)
        if not exact_jit(self._params, self.history.t, self.history.u, float(t_sample),
                         np.ascontiguousarray(x_sample, dtype=float),
                         np.ascontiguousarray(self._before(u_sample, f_hat), dtype=float),
                         f0, slope, float(t_target), self.h, x):
            raise NonFiniteError(f'prediction went non-finite from the sample at {t_sample:.6g} s')
        return x


class IncrementalPredictor(ExactPredictor):
    """A running model trajectory with an additive correction, re-anchored continually.

    The additive (Smith) correction alone is not enough: the offset fed back at the sample
    time is not propagated through the dynamics, and over a 0.5 s horizon that loop amplifies
    round-off until the prediction runs away (seen in the reference simulation at t ~ 20 s).
    So a shadow model is integrated exactly from a recent sample, `chunk` steps per call, and
    replaces the running model when it has caught up with the present: the running model is
    never more than about horizon / (chunk - 1) calls old. Cost per call: about chunk + 1
    model steps instead of horizon / h. A call is the compiled incremental_predict on the
    state arrays it holds.
    """

    def __init__(self, arm: TwoLinkArm, N, h: float = 1e-3, horizon: float = 5.0,
                 chunk: int = 20, fault_history: str = 'recorded',
                 refresh: float = 0.05, capacity: int = 1024) -> None:
        super().__init__(arm, N, h, horizon, fault_history)
        if chunk < 2:
            raise ParameterError(f'chunk must be >= 2, got {chunk}')
        self.chunk = chunk
        # an estimate that moved by more than this [the fault's unit] since the last call
        # re-integrates the whole horizon at once: a jump must not wait for the shadow to
        # catch up ('latest': the new estimate over the horizon; 'recorded': the history
        # split at the jump's tick; without it there, 0.9 mrad of prediction error at case
        # 3's jump at 50 s with the true fault, td = 0.5 s)
        self.refresh = refresh
        m = self.N.shape[1]
        self.I = np.zeros(8, np.int64)
        self._offset, self._before0, self._f_last = np.zeros(4), np.zeros(2), np.zeros(m)
        self._x_out = np.empty(4)
        self._alloc(capacity)
        self._call(0.0, _ZERO4, _ZERO2, 0.0, np.zeros(m), None)  # compile (or load) now
        self.I[:] = 0

    def _alloc(self, capacity: int) -> None:
        """Room for `capacity` rows in each trajectory, the live rows kept."""
        old = getattr(self, '_MT', None)
        MT, MX, ST, SX = (np.empty(capacity), np.empty((capacity, 4)), np.empty(capacity),
                          np.empty((capacity, 4)))
        if old is not None:
            for T, X, at, (T0, X0) in ((MT, MX, M_START, (self._MT, self._MX)),
                                       (ST, SX, S_START, (self._ST, self._SX))):
                a, n = self.I[at], self.I[at + 1]
                T[:n], X[:n] = T0[a:a + n], X0[a:a + n]
                self.I[at] = 0
        self._MT, self._MX, self._ST, self._SX = MT, MX, ST, SX

    @property
    def reanchors(self) -> int:
        return int(self.I[REANCHORS])

    @property
    def swaps(self) -> int:
        return int(self.I[SWAPS])

    def _call(self, t_sample, x_sample, u_sample, t_target, f_hat, f_rate) -> int:
        hist = self.history
        # a call adds at most one piece per history entry (and one) to each trajectory
        need = len(hist.t) + 2 + max(self.I[M_N], self.I[S_N])
        if need > len(self._MT):
            self._alloc(2 * need)
        f0, slope = self._ext(f_hat, f_rate)
        return incremental_jit(
            self._params, hist.t, hist.u, self.h, self.chunk, self.refresh,
            float(t_sample), x_sample,
            np.ascontiguousarray(self._before(u_sample, f_hat), dtype=float),
            np.ascontiguousarray(f0, dtype=float), np.ascontiguousarray(slope, dtype=float),
            np.ascontiguousarray(f_hat, dtype=float), float(t_target), self._MT, self._MX,
            self._ST, self._SX, self.I, self._offset, self._before0, self._f_last, self._x_out)

    def predict(self, t_sample: float, x_sample, u_sample, t_target: float, f_hat,
                f_rate=None) -> np.ndarray:
        check_horizon(t_sample, t_target, self.history.horizon)
        status = self._call(t_sample, np.ascontiguousarray(x_sample, dtype=float), u_sample,
                            t_target, f_hat, f_rate)
        if status == NON_FINITE:
            raise NonFiniteError(f'prediction went non-finite from the sample at {t_sample:.6g} s')
        if status != PREDICTED:  # _call made the room: a bug if this happens
            raise RuntimeError('incremental predictor: no room for the trajectory')
        return self._x_out.copy()


def make_predictor(kind: str, arm: TwoLinkArm, N, h: float = 1e-3, horizon: float = 5.0,
                   chunk: int = 20, fault_history: str = 'recorded'):
    if kind == 'exact':
        return ExactPredictor(arm, N, h, horizon, fault_history)
    if kind == 'incremental':
        return IncrementalPredictor(arm, N, h, horizon, chunk, fault_history=fault_history)
    raise ParameterError(f'predictor must be one of {PREDICTORS}, got {kind!r}')
