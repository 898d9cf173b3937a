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

import bisect
import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import NonFiniteError, ParameterError, TwoLinkArm
from manip_model.integrators import rk4_arm_hold_scalar
from manip_model.kernels import SOURCE_KEY, arm_params

PREDICTORS = ('exact', 'incremental')
FAULT_HISTORIES = ('recorded', 'latest')


class CommandHistory:
    """(t_i, tau_i): the model torque tau_i = u_i + N f_hat_i acts from t_i until t_{i+1}.
    Times strictly increasing; held in arrays (`t`, `u`: views) for the compiled walk."""

    def __init__(self, horizon: float, capacity: int = 1024) -> None:
        self.horizon = horizon
        self._t = np.empty(capacity)
        self._u = np.empty((capacity, 2))
        self._start = self._n = 0

    @property
    def t(self) -> np.ndarray:
        return self._t[self._start:self._start + self._n]

    @property
    def u(self) -> np.ndarray:
        return self._u[self._start:self._start + self._n]

    def record(self, t: float, tau) -> None:
        t = float(t)
        if self._n and t <= self._t[self._start + self._n - 1]:
            # a re-issued command for the same instant replaces the old one (and any later)
            self._n = int(np.searchsorted(self.t, t, side='left'))
        if self._start + self._n == len(self._t):
            keep_t, keep_u = self.t.copy(), self.u.copy()
            if self._n > len(self._t) // 2:
                self._t, self._u = np.empty(2 * len(self._t)), np.empty((2 * len(self._t), 2))
            self._t[:self._n], self._u[:self._n] = keep_t, keep_u
            self._start = 0
        end = self._start + self._n
        self._t[end], self._u[end] = t, tau
        self._n += 1
        # keep the horizon plus the command active at its start
        cut = int(np.searchsorted(self.t, t - self.horizon, side='left')) - 1
        if cut > 64:
            self._start += cut
            self._n -= cut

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
def run_pieces(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset):
    """The model from x + offset at t0 to t1 over the history's pieces: on a piece [a, b)
    RK4 in ceil((b - a) / h) equal steps under its torque plus f0 + slope (mid - t_ref) (the
    fault torque of the call, moved to the piece's midpoint; zeros add nothing). Returns
    the piece ends b (k,) and the states there less the offset (k, 4)."""
    a, b, u = pieces(hist_t, hist_u, t0, t1, u_before)
    xs = np.empty((a.shape[0], 4))
    q1, q2, dq1, dq2 = x[0] + offset[0], x[1] + offset[1], x[2] + offset[2], x[3] + offset[3]
    for k in range(a.shape[0]):
        n = max(1, math.ceil((b[k] - a[k]) / h - 1e-9))
        mid = 0.5 * (a[k] + b[k]) - t_ref
        q1, q2, dq1, dq2 = rk4_arm_hold_scalar(p, q1, q2, dq1, dq2,
                                               u[k, 0] + (f0[0] + slope[0] * mid),
                                               u[k, 1] + (f0[1] + slope[1] * mid),
                                               (b[k] - a[k]) / n, n)
        xs[k, 0], xs[k, 1] = q1 - offset[0], q2 - offset[1]
        xs[k, 2], xs[k, 3] = dq1 - offset[2], dq2 - offset[3]
    return b, xs


def _build(source_key: int):
    """The cached kernels; `source_key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False)
    def pieces_jit(hist_t, hist_u, t0, t1, u_before):
        """`pieces`, compiled."""
        source_key  # noqa: B018  (keys the cache on the arm's source)
        return pieces(hist_t, hist_u, t0, t1, u_before)

    @njit(cache=True, fastmath=False)
    def run_jit(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset):
        """`run_pieces`, compiled."""
        source_key  # noqa: B018
        return run_pieces(p, hist_t, hist_u, t0, t1, u_before, f0, slope, t_ref, h, x, offset)

    return pieces_jit, run_jit


pieces_jit, run_jit = _build(SOURCE_KEY)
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
        run_jit(self._params, np.zeros(1), np.zeros((1, 2)), 0.0, h, _ZERO2, _ZERO2, _ZERO2,
                0.0, h, _ZERO4, _ZERO4)
        self.N = np.asarray(N, dtype=float).reshape(2, -1)
        self.h = h
        self.history = CommandHistory(horizon)

    def record(self, t_act: float, u, f_hat) -> None:
        """Command u [N m] acts from t_act [s]; the controller's fault estimate then: f_hat."""
        u = np.asarray(u, float)
        self.history.record(t_act, u if self.fault_history == 'latest'
                            else u + self.N @ np.asarray(f_hat, float))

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
        x = np.asarray(x_sample, dtype=float)
        if t_target <= t_sample:
            return x.copy()
        f0, slope = self._ext(f_hat, f_rate)
        ends, xs = run_jit(self._params, self.history.t, self.history.u, t_sample, t_target,
                           self._before(u_sample, f_hat), f0, slope, t_sample, self.h, x,
                           _ZERO4)
        x = xs[-1] if len(ends) else x
        if not np.all(np.isfinite(x)):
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
    model steps instead of horizon / h.
    """

    def __init__(self, arm: TwoLinkArm, N, h: float = 1e-3, horizon: float = 5.0,
                 chunk: int = 20, fault_history: str = 'recorded',
                 refresh: float = 0.05) -> None:
        super().__init__(arm, N, h, horizon, fault_history)
        if chunk < 2:
            raise ParameterError(f'chunk must be >= 2, got {chunk}')
        self.chunk = chunk
        # 'latest': an estimate that moved by more than this [the fault's unit] since the
        # last call re-integrates the whole horizon with it at once (a jump must not wait
        # for the shadow to catch up)
        self.refresh = refresh
        self._f_last: np.ndarray | None = None
        self._t: list[float] = []       # running model times
        self._x: list[np.ndarray] = []  # running model states minus the offset
        self._offset = np.zeros(4)
        self._shadow: tuple[list[float], list[np.ndarray], np.ndarray] | None = None
        self.reanchors = 0
        self.swaps = 0

    def _run(self, ts: list[float], xs: list[np.ndarray], t_end: float, before: np.ndarray,
             ext, offset: np.ndarray | None = None) -> None:
        """Extend the trajectory (ts, xs) to t_end over the command history; ext = (f0,
        slope, t_sample) of _ext."""
        f0, slope, t_ref = ext
        ends, states = run_jit(self._params, self.history.t, self.history.u, ts[-1], t_end,
                               before, f0, slope, t_ref, self.h, xs[-1],
                               _ZERO4 if offset is None else offset)
        ts.extend(ends.tolist())
        xs.extend(states)

    def _model_at(self, ts: list[float], xs: list[np.ndarray], t: float) -> np.ndarray | None:
        """State on (ts, xs) at t by linear interpolation, or None if outside."""
        if not ts or t < ts[0] - 1e-12 or t > ts[-1] + 1e-12:
            return None
        i = bisect.bisect_left(ts, t)
        if i == len(ts):
            return xs[-1]
        if abs(ts[i] - t) <= 1e-12 or i == 0:
            return xs[i]
        w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1.0 - w) * xs[i - 1] + w * xs[i]

    def predict(self, t_sample: float, x_sample, u_sample, t_target: float, f_hat,
                f_rate=None) -> np.ndarray:
        check_horizon(t_sample, t_target, self.history.horizon)
        x_sample = np.asarray(x_sample, dtype=float)
        ext = (*self._ext(f_hat, f_rate), t_sample)
        before = self._before(u_sample, f_hat)
        moved = False
        if self.fault_history == 'latest':
            f = np.asarray(f_hat, float)
            moved = self._f_last is not None and bool(
                np.max(np.abs(f - self._f_last)) > self.refresh)
            self._f_last = f.copy()
        if (moved or not self._t or t_target < self._t[-1] or t_target - self._t[-1] > 0.1
                or self._model_at(self._t, self._x, t_sample) is None):
            self.reanchors += 1
            self._t, self._x, self._offset = [t_sample], [x_sample.copy()], np.zeros(4)
            self._shadow = None
        if t_target > self._t[-1]:
            self._run(self._t, self._x, t_target, before, ext, self._offset)
        self._advance_shadow(t_sample, x_sample, before, ext, t_target)
        self._offset = x_sample - self._model_at(self._t, self._x, t_sample)
        cut = bisect.bisect_left(self._t, t_sample) - 1
        if cut > 256:
            del self._t[:cut]
            del self._x[:cut]
        x = self._x[-1] + self._offset
        if not np.all(np.isfinite(x)):
            # a sample (or a command) the model cannot carry: forget the running model, so
            # the next call re-anchors on its own sample instead of staying poisoned
            self._t, self._x, self._offset, self._shadow = [], [], np.zeros(4), None
            raise NonFiniteError(f'prediction went non-finite from the sample at {t_sample:.6g} s')
        return x

    def _advance_shadow(self, t_sample, x_sample, before, ext, t_target) -> None:
        if self._shadow is None:
            self._shadow = ([t_sample], [x_sample.copy()], before)
        ts, xs, before0 = self._shadow
        self._run(ts, xs, min(t_target, ts[-1] + self.chunk * self.h), before0, ext)
        if ts[-1] >= t_target - 1e-12:
            # caught up: the exactly integrated shadow becomes the running model
            self._t, self._x, self._offset = ts, xs, np.zeros(4)
            self._shadow = None
            self.swaps += 1


def make_predictor(kind: str, arm: TwoLinkArm, N, h: float = 1e-3, horizon: float = 5.0,
                   chunk: int = 20, fault_history: str = 'recorded'):
    if kind == 'exact':
        return ExactPredictor(arm, N, h, horizon, fault_history)
    if kind == 'incremental':
        return IncrementalPredictor(arm, N, h, horizon, chunk, fault_history=fault_history)
    raise ParameterError(f'predictor must be one of {PREDICTORS}, got {kind!r}')
