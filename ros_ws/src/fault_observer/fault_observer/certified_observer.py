"""The certified fault observer on delayed samples of the whole state. Pure: s, rad, N m.

    x_hat' = A x_hat + [0; M(q)^-1 (u - C(q, dq) dq - g(q) + N f_hat)] + L (x - x_hat)   (5')
    f_hat' = Gamma_a Ra (x - x_hat)                                                       (10')

x = [q; dq] is the measured state (the JointState sample carries position and velocity),
u the effort the plant applied. The model terms are evaluated at the measured state, so the
error xi = [x - x_hat; f - f_hat] obeys the linear, q2-dependent dynamics certified by
fault_observer.certified (one Lyapunov matrix for every q2, decay rate alpha, the Euler
substep included).

Timing is FaultObserver's (fault_observer.observer): between two samples forward Euler in
substeps of at most `max_substep`, q and dq following the input's shape, u the earlier
sample's effort for `input_step` and then the later sample's; the equations and the
integration are fault_observer.certified_step's, compiled. The estimate at a sample refers
to that sample's time (the delayed frame). A gap (dt <= 0 or > max_step) is not integrated across:
the state estimate is re-anchored to the measured state, f_hat kept. A non-finite state
resets the observer (f_hat = 0) and counts it. f_hat is projected onto ||f_hat|| <= fmax.
Detection (threshold, hold time) is FaultObserver's.

After a fault jump reported by a detector (fault_observer.jump_detector), `apply_jump(delta)`
adds the jump estimate to f_hat and re-anchors x_hat to the last sample, so xi starts near 0
instead of at [0; delta].
"""
from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import ParameterError, TwoLinkArm, as_vector
from manip_model.kernels import arm_params, source_key

from . import certified_step, jump_detector
from .certified import Certificate, CertifiedGains
from .certified_step import HAS_LAST, HAS_X_HAT, RESETS, SATURATED, X_LAST, project, sample_update
from .jump_detector import innovation_update, jump_update
from .observer import Detection

#: what observe_sample returns first
INTEGRATED, RESTARTED, JUMPED = 0, 1, 2


@register_jitable
def observe_sample(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                   residual, detect, pinv, inn_input_step, inn_max_step, inn_S, kappa,
                   threshold, sums, prev, run, flags, t, x, u, f_bar, delta, f_seen):
    """One delayed sample (t, x (4,), u (2,)) through the certified observer (sample_update)
    and, with `detect`, the momentum innovation and the CUSUM, a detected jump applied
    (CertifiedFaultObserver.apply_jump): ObserverRuntime.on_sample after its stamp checks, on
    the observer's and the detector's state arrays. A non-finite input restarts the observer
    from it (x_hat = (q, 0), f_hat = 0, counted) and the detection from scratch. Returns
    (INTEGRATED, RESTARTED or JUMPED, whether f_hat was saturated before a jump); f_seen (m,)
    gets the estimate before a jump, the one Detection judges."""
    finite = math.isfinite(u[0]) and math.isfinite(u[1])
    for i in range(4):
        finite = finite and math.isfinite(x[i])
    if not finite:
        S[RESETS] += 1.0
        x_hat[0], x_hat[1], x_hat[2], x_hat[3] = x[0], x[1], 0.0, 0.0
        f_hat[:] = 0.0
        S[HAS_X_HAT], S[HAS_LAST] = 1.0, 0.0
        inn_S[:] = 0.0
        sums[:] = 0.0
        prev[:] = 0.0
        run[:] = 0.0
        flags[:] = 0
        return RESTARTED, False
    sample_update(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                  residual, t, x, u)
    f_seen[:] = f_hat
    saturated = S[SATURATED] != 0.0
    if detect and innovation_update(p, N, pinv, inn_input_step, inn_max_step, inn_S, t, x[:2],
                                    x[2:], u, f_bar):
        samples, _ = jump_update(kappa, threshold, False, sums, prev, run, flags, t, f_bar,
                                 f_bar, delta)
        if samples:
            # a step is not a ramp: the estimate to the new level (f_bar) now
            f, sat = project(f_hat + (f_bar - f_hat), fmax)
            f_hat[:] = f
            S[SATURATED] = 1.0 if sat else 0.0
            if S[HAS_LAST] != 0.0:
                x_hat[:] = S[X_LAST:X_LAST + 4]
            return JUMPED, saturated
    return INTEGRATED, saturated


def _build(key: int):
    """The cached kernel; `key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False, error_model='numpy')
    def observe_jit(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                    residual, detect, pinv, inn_input_step, inn_max_step, inn_S, kappa,
                    threshold, sums, prev, run, flags, t, x, u, f_bar, delta, f_seen):
        """`observe_sample`, compiled."""
        key  # noqa: B018  (keys the cache on the modules whose functions it compiles)
        return observe_sample(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat,
                              f_hat, residual, detect, pinv, inn_input_step, inn_max_step,
                              inn_S, kappa, threshold, sums, prev, run, flags, t, x, u, f_bar,
                              delta, f_seen)

    return observe_jit


observe_jit = _build(source_key(sys.modules[__name__], certified_step, jump_detector))


class CertifiedFaultObserver:
    """Call `update(t, q, u, dq)` with each delayed sample, in time order."""

    def __init__(self, gains: CertifiedGains, arm: TwoLinkArm | None = None, N=None,
                 fmax: float = 50.0, threshold: float = 1.0, hold_time: float = 0.1,
                 max_step: float = 0.05, max_substep: float = 1e-3,
                 input_step: float = 1e-3) -> None:
        self.arm = arm or TwoLinkArm()
        self.N = np.ascontiguousarray(np.ones((2, 1)) if N is None
                                      else np.asarray(N, float).reshape(2, -1))
        if not isinstance(gains, CertifiedGains):
            raise ParameterError('gains must be CertifiedGains (fault_observer.certified)')
        self.gains = gains
        if gains.Ra.shape[0] != self.N.shape[1]:
            raise ParameterError(f'Ra has {gains.Ra.shape[0]} rows, N has '
                                 f'{self.N.shape[1]} columns')
        if not fmax > 0:
            raise ParameterError(f'fmax must be > 0, got {fmax}')
        if not (max_substep > 0 and input_step >= 0 and max_step > 0):
            raise ParameterError(f'need max_substep > 0, input_step >= 0, max_step > 0, got '
                                 f'{max_substep}, {input_step}, {max_step}')
        self.fmax = fmax
        self.max_substep = max_substep
        self.input_step = input_step
        self.max_step = max_step
        self.detection = Detection(threshold, hold_time)
        m = self.N.shape[1]
        # the state of certified_step.sample_update
        self.S, self._x_hat, self._f_hat = np.zeros(12), np.zeros(4), np.zeros(m)
        self._residual = np.zeros(4)
        self.jumps = 0
        self._L_bar = np.ascontiguousarray(gains.L_bar, dtype=float)
        self._p = arm_params(self.arm)
        # compile (or load from numba's cache) now, not at the first sample
        x, u = np.zeros(4), np.zeros(2)
        certified_step.interval_jit(self._p, self._L_bar, self.N, fmax, max_substep,
                                    input_step, x, self._f_hat, max_substep, x, u, x, u)
        certified_step.sample_jit(self._p, self._L_bar, self.N, fmax, max_substep, input_step,
                                  max_step, np.zeros(12), x.copy(), np.zeros(m), x.copy(),
                                  0.0, x, u)

    # the state, as attributes
    @property
    def x_hat(self) -> np.ndarray | None:
        return self._x_hat.copy() if self.S[certified_step.HAS_X_HAT] else None

    @x_hat.setter
    def x_hat(self, value) -> None:
        self._x_hat[:] = value
        self.S[certified_step.HAS_X_HAT] = 1.0

    @property
    def f_hat(self) -> np.ndarray:
        return self._f_hat.copy()

    @f_hat.setter
    def f_hat(self, value) -> None:
        self._f_hat[:] = value

    @property
    def residual(self) -> np.ndarray:
        """q - q_hat [rad], as FaultObserver's."""
        return self._residual[:2].copy()

    @property
    def velocity_residual(self) -> np.ndarray:
        """dq - dq_hat [rad/s]."""
        return self._residual[2:].copy()

    @property
    def resets(self) -> int:
        return int(self.S[certified_step.RESETS])

    @resets.setter
    def resets(self, value: int) -> None:
        self.S[certified_step.RESETS] = value

    @property
    def gaps(self) -> int:
        return int(self.S[certified_step.GAPS])

    @property
    def saturated(self) -> bool:
        return bool(self.S[certified_step.SATURATED])

    def reset(self, q, dq=None) -> None:
        """x_hat = the measured state (dq = 0 if not given), f_hat = 0."""
        dq = np.zeros(2) if dq is None else np.asarray(dq, float)
        self.x_hat = np.concatenate([np.asarray(q, float), dq])
        self._f_hat[:] = 0.0
        self.S[certified_step.HAS_LAST] = 0.0

    def apply_jump(self, delta) -> None:
        """A detected fault jump: f_hat += delta (projected), x_hat = the last sample."""
        delta = as_vector(delta, self.N.shape[1], 'delta')
        f, saturated = certified_step.project(self._f_hat + delta, self.fmax)
        self._f_hat[:] = f
        self.S[certified_step.SATURATED] = float(saturated)
        if self.S[certified_step.HAS_LAST]:
            self.x_hat = self.S[certified_step.X_LAST:certified_step.X_LAST + 4]
        self.jumps += 1

    def update(self, t: float, q, u, dq) -> np.ndarray:
        """Integrate from the previous sample to this one; returns f_hat at time t
        (certified_step.sample_update)."""
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        u = as_vector(u, 2, 'u')
        certified_step.sample_jit(self._p, self._L_bar, self.N, self.fmax, self.max_substep,
                                  self.input_step, self.max_step, self.S, self._x_hat,
                                  self._f_hat, self._residual, float(t),
                                  np.concatenate([q, dq]), u)
        self.detection.update(t, self._f_hat, self.saturated)
        return self.f_hat


def make_certified_observer(gamma_a: float = 1.0, spec=None, arm: TwoLinkArm | None = None,
                            N=None, gains: CertifiedGains | None = None,
                            **observer_kwargs) -> tuple[CertifiedFaultObserver, Certificate]:
    """Design (or take `gains`), scale the fault row by gamma_a, refuse what breaks the
    certificate, and build the observer with its Euler substep tied to the certified one.

    Returns (observer, certificate). Raises DesignError if the design is infeasible and
    CertificateError (with the reason) if gamma_a or the given gains break the certificate.
    observer_kwargs: fmax, threshold, hold_time, max_step, input_step (max_substep comes from
    spec.substep).
    """
    from .certified import CertifiedSpec, certify_gains
    from .design_cache import stored_design
    spec = spec or CertifiedSpec()
    if 'max_substep' in observer_kwargs:
        raise ParameterError('max_substep is the certified substep: set spec.substep')
    if gains is None:
        design = stored_design(arm or TwoLinkArm(), np.ones((2, 1)) if N is None else N, spec)
        gains, cert = design.gains.scaled(gamma_a), design.certificate
        if gamma_a != 1.0:
            cert = certify_gains(gains, spec.alpha, arm, N, spec.substep, spec.segments)
    else:
        gains = gains.scaled(gamma_a * gains.gamma_a)
        cert = certify_gains(gains, spec.alpha, arm, N, spec.substep, spec.segments)
    obs = CertifiedFaultObserver(gains, arm, N, max_substep=spec.substep, **observer_kwargs)
    return obs, cert
