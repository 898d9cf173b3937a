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

import numpy as np

from manip_model import ParameterError, TwoLinkArm, as_vector
from manip_model.kernels import arm_params

from . import certified_step
from .certified import Certificate, CertifiedGains
from .observer import Detection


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
    from .certified import CertifiedSpec, certify_gains, design_certified
    spec = spec or CertifiedSpec()
    if 'max_substep' in observer_kwargs:
        raise ParameterError('max_substep is the certified substep: set spec.substep')
    if gains is None:
        design = design_certified(arm, N, spec)
        gains, cert = design.gains.scaled(gamma_a), design.certificate
        if gamma_a != 1.0:
            cert = certify_gains(gains, spec.alpha, arm, N, spec.substep, spec.segments)
    else:
        gains = gains.scaled(gamma_a * gains.gamma_a)
        cert = certify_gains(gains, spec.alpha, arm, N, spec.substep, spec.segments)
    obs = CertifiedFaultObserver(gains, arm, N, max_substep=spec.substep, **observer_kwargs)
    return obs, cert
