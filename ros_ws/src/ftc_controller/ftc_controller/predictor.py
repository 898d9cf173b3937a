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
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from manip_model import NonFiniteError, ParameterError, TwoLinkArm
from manip_model.kernels import arm_params, rk4_hold_jit

PREDICTORS = ('exact', 'incremental')
FAULT_HISTORIES = ('recorded', 'latest')


class CommandHistory:
    """(t_i, tau_i): the model torque tau_i = u_i + N f_hat_i acts from t_i until t_{i+1}.
    Times strictly increasing."""

    def __init__(self, horizon: float) -> None:
        self.horizon = horizon
        self.t: list[float] = []
        self.u: list[np.ndarray] = []

    def record(self, t: float, tau) -> None:
        if self.t and t <= self.t[-1]:
            # a re-issued command for the same instant replaces the old one
            while self.t and t <= self.t[-1]:
                self.t.pop()
                self.u.pop()
        self.t.append(float(t))
        self.u.append(np.asarray(tau, dtype=float))
        # keep the horizon plus the command active at its start
        cut = bisect.bisect_left(self.t, t - self.horizon) - 1
        if cut > 64:
            del self.t[:cut]
            del self.u[:cut]

    def segments(self, t0: float, t1: float, u_before: np.ndarray):
        """Yield (a, b, u) covering [t0, t1) with the command held on each piece."""
        i = bisect.bisect_right(self.t, t0) - 1
        a = t0
        u = self.u[i] if i >= 0 else u_before
        j = i + 1
        while a < t1:
            b = min(self.t[j], t1) if j < len(self.t) else t1
            if b > a:
                yield a, b, u
            a = b
            if j < len(self.t):
                u = self.u[j]
            j += 1


def _integrate(params: np.ndarray, x: np.ndarray, a: float, b: float, tau: np.ndarray,
               h: float) -> np.ndarray:
    """RK4 from a to b under constant tau, in ceil((b - a) / h) equal steps (compiled)."""
    n = max(1, math.ceil((b - a) / h - 1e-9))
    return rk4_hold_jit(params, x, tau, (b - a) / n, n)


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
        rk4_hold_jit(self._params, np.zeros(4), np.zeros(2), h, 1)  # compile before the loop
        self.N = np.asarray(N, dtype=float).reshape(2, -1)
        self.h = h
        self.history = CommandHistory(horizon)

    def record(self, t_act: float, u, f_hat) -> None:
        """Command u [N m] acts from t_act [s]; the controller's fault estimate then: f_hat."""
        u = np.asarray(u, float)
        self.history.record(t_act, u if self.fault_history == 'latest'
                            else u + self.N @ np.asarray(f_hat, float))

    def _ext(self, t_sample: float, f_hat, f_rate):
        """Fault torque added to a recorded piece [a, b): with 'latest', N f_hat of the call,
        moved along f_rate [1/s] (the estimate's slope) to the piece's midpoint; else 0."""
        if self.fault_history != 'latest':
            zero = np.zeros(2)
            return lambda a, b: zero
        f0 = self.N @ np.asarray(f_hat, float)
        if f_rate is None:
            return lambda a, b: f0
        slope = self.N @ np.asarray(f_rate, float)
        return lambda a, b: f0 + slope * (0.5 * (a + b) - t_sample)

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
        ext = self._ext(t_sample, f_hat, f_rate)
        before = self._before(u_sample, f_hat)
        for a, b, tau in self.history.segments(t_sample, t_target, before):
            x = _integrate(self._params, x, a, b, tau + ext(a, b), self.h)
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
        """Extend the trajectory (ts, xs) to t_end over the command history."""
        x = xs[-1] if offset is None else xs[-1] + offset
        for a, b, tau in self.history.segments(ts[-1], t_end, before):
            x = _integrate(self._params, x, a, b, tau + ext(a, b), self.h)
            ts.append(b)
            xs.append(x if offset is None else x - offset)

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
        ext = self._ext(t_sample, f_hat, f_rate)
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
