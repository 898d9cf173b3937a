"""The base of a fault observer defined in another package, found by its entry point in the
group 'fault_observer.designs' (fault_observer.registry, docs/extending.md).

A subclass declares `PARAMS`, a tuple of ftc_common.paramspec.Param (name, default, doc, unit,
bounds): each is declared as the observer parameter `<design>.<name>` and checked by the
observer's spec like ours; the values reach the constructor as keyword arguments. It
implements `estimate(t, q, dq, u) -> f_hat` [N m, one per column of N] from each delayed
sample in time order (t [s], q [rad], dq [rad/s], u [N m] the torque the plant held from t),
with the model at self.arm, the distribution at self.N, and may override `restart()` (its
state forgotten: the next sample is a first one) and `on_jump(delta)` (the jump detector moved
f_hat by delta). It runs in the observer node, ftc-sim and campaigns; the compiled loop does
not run it (the interpreted loop does, with the reason said).

What the base does around it, as for the paper's observer: the estimate projected onto
||f_hat|| <= fmax, the detection (|f_hat| above threshold for hold_time), a gap longer than
max_step restarts it (counted), and whatever `estimate` raises or returns that is not p
finite numbers is contained: the estimate holds its last value for that sample, which is
answered as any other (a lockstep loop goes on), and the failure is counted with its reason
(`plugin_errors`, `last_plugin_error` on /diagnostics, an error in the log); nothing dies.
"""
from __future__ import annotations

import numpy as np

from manip_model import ParameterError, TwoLinkArm

from .observer import Detection


class PluginError(Exception):
    """What a plugin observer raised or returned instead of an estimate, with the reason."""


class PluginObserver:
    PARAMS: tuple = ()

    def __init__(self, arm: TwoLinkArm, N, fmax: float = 50.0, threshold: float = 1.0,
                 hold_time: float = 0.1, max_step: float = 0.05, max_substep: float = 1e-3,
                 input_step: float = 1e-3, **params) -> None:
        self.arm = arm
        self.N = np.asarray(N, float).reshape(2, -1)
        if not fmax > 0:
            raise ParameterError(f'fmax must be > 0, got {fmax}')
        self.fmax, self.max_step = fmax, max_step
        self.max_substep, self.input_step = max_substep, input_step
        self.detection = Detection(threshold, hold_time)
        self.f_hat = np.zeros(self.N.shape[1])
        self.residual = np.zeros(2)  # a design's own residual, if it has one (published)
        self.saturated = False
        self.resets = self.gaps = self.jumps = 0
        self._t_last: float | None = None
        names = {p.name for p in self.PARAMS}
        unknown = set(params) - names
        if unknown:
            raise ParameterError(f'{type(self).__name__} has no parameters {sorted(unknown)}')
        for p in self.PARAMS:
            setattr(self, p.name, params.get(p.name, p.default))
        self.restart()

    # -- what a design implements -----------------------------------------------------------
    def estimate(self, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def restart(self) -> None:
        """Forget the design's state: the next sample is a first one (also called once at
        construction, after the parameters are set)."""

    def on_jump(self, delta: np.ndarray) -> None:
        """The jump detector moved f_hat by delta (already applied to self.f_hat)."""

    # -- what the runtime calls (the paper's observer's interface) --------------------------
    def reset(self, q=None) -> None:
        self.f_hat = np.zeros(self.N.shape[1])
        self._t_last = None
        self.restart()

    def update(self, t: float, q, u, dq) -> np.ndarray:
        if self._t_last is not None and not 0.0 < t - self._t_last <= self.max_step:
            self.gaps += 1  # not integrated across: the design starts again from here
            self.restart()
        try:
            f = np.asarray(self.estimate(t, np.asarray(q, float), np.asarray(dq, float),
                                         np.asarray(u, float)), dtype=float).reshape(-1)
        except Exception as exc:  # noqa: BLE001 - a plugin's failure, contained and said
            raise PluginError(f'the observer {type(self).__name__} raised '
                              f'{type(exc).__name__}: {exc}') from exc
        if f.shape != self.f_hat.shape or not np.all(np.isfinite(f)):
            raise PluginError(f'the observer {type(self).__name__} returned {f!r}, not '
                              f'{self.f_hat.size} finite numbers')
        self._t_last = t
        self._set(f)
        self.detection.update(t, self.f_hat, self.saturated)
        return self.f_hat

    def apply_jump(self, delta, dq=None) -> None:
        delta = np.asarray(delta, float).reshape(-1)
        self._set(self.f_hat + delta)
        self.on_jump(delta)

    def _set(self, f: np.ndarray) -> None:
        norm = float(np.linalg.norm(f))
        self.saturated = norm > self.fmax
        self.f_hat = f * (self.fmax / norm) if self.saturated else f
