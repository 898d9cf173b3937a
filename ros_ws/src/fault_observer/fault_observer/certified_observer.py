"""The certified fault observer on delayed samples of the whole state. Pure: s, rad, N m.

    x_hat' = A x_hat + [0; M(q)^-1 (u - C(q, dq) dq - g(q) + N f_hat)] + L (x - x_hat)   (5')
    f_hat' = Gamma_a Ra (x - x_hat)                                                       (10')

x = [q; dq] is the measured state (the JointState sample carries position and velocity),
u the effort the plant applied. The model terms are evaluated at the measured state, so the
error xi = [x - x_hat; f - f_hat] obeys the linear, q2-dependent dynamics certified by
fault_observer.certified (one Lyapunov matrix for every q2, decay rate alpha, the Euler
substep included).

Timing is FaultObserver's (fault_observer.observer): between two samples forward Euler in
substeps of at most `max_substep`, q and dq interpolated linearly, u the earlier sample's
effort for `input_step` and then the later sample's. The estimate at a sample refers to that
sample's time (the delayed frame). A gap (dt <= 0 or > max_step) is not integrated across:
the state estimate is re-anchored to the measured state, f_hat kept. A non-finite state
resets the observer (f_hat = 0) and counts it. f_hat is projected onto ||f_hat|| <= fmax.
Detection (threshold, hold time) is FaultObserver's.

After a fault jump reported by a detector (fault_observer.jump_detector), `apply_jump(delta)`
adds the jump estimate to f_hat and re-anchors x_hat to the last sample, so xi starts near 0
instead of at [0; delta].
"""
from __future__ import annotations

import math

import numpy as np

from manip_model import ParameterError, TwoLinkArm, as_vector

from .certified import Certificate, CertifiedGains
from .observer import Detection


class CertifiedFaultObserver:
    """Call `update(t, q, u, dq)` with each delayed sample, in time order."""

    def __init__(self, gains: CertifiedGains, arm: TwoLinkArm | None = None, N=None,
                 fmax: float = 50.0, threshold: float = 1.0, hold_time: float = 0.1,
                 max_step: float = 0.05, max_substep: float = 1e-3,
                 input_step: float = 1e-3) -> None:
        self.arm = arm or TwoLinkArm()
        self.N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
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
        self.x_hat: np.ndarray | None = None
        self.f_hat = np.zeros(self.N.shape[1])
        self.residual = np.zeros(2)           # q - q_hat [rad], as FaultObserver's
        self.velocity_residual = np.zeros(2)  # dq - dq_hat [rad/s]
        self.saturated = False
        self.resets = 0
        self.gaps = 0
        self.jumps = 0
        self._L_bar = gains.L_bar
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, x, u)

    def reset(self, q, dq=None) -> None:
        """x_hat = the measured state (dq = 0 if not given), f_hat = 0."""
        dq = np.zeros(2) if dq is None else np.asarray(dq, float)
        self.x_hat = np.concatenate([np.asarray(q, float), dq])
        self.f_hat = np.zeros(self.N.shape[1])
        self._last = None

    def apply_jump(self, delta) -> None:
        """A detected fault jump: f_hat += delta (projected), x_hat = the last sample."""
        delta = as_vector(delta, self.N.shape[1], 'delta')
        self.f_hat = self._project(self.f_hat + delta)
        if self._last is not None:
            self.x_hat = self._last[1].copy()
        self.jumps += 1

    def _project(self, f: np.ndarray) -> np.ndarray:
        norm = float(np.linalg.norm(f))
        self.saturated = norm > self.fmax
        return f * (self.fmax / norm) if self.saturated else f

    def _derivatives(self, x_hat, f_hat, x, u):
        arm = self.arm
        q, dq = x[:2], x[2:]
        rhs = u - arm.coriolis_matrix(q, dq) @ dq - arm.gravity(q) + self.N @ f_hat
        qdd = np.linalg.solve(arm.mass_matrix(q), rhs)
        inj = self._L_bar @ (x - x_hat)
        x_dot = np.concatenate([x_hat[2:], qdd]) + inj[:4]
        return x_dot, inj[4:]

    def _measured_between(self, dt: float, x0, u0, x1, u1):
        """The measured state at a in [0, dt) between two samples, as the input shapes it:
        the velocity piecewise linear with its kink where the input switches (after
        input_step the acceleration jumps by M(q0)^-1 (u1 - u0)), the position its integral,
        both meeting the two samples. (A linear interpolation of the velocity across a
        torque step puts a velocity error of up to M^-1 du input_step into the innovation:
        0.5-0.85 N m of f_hat at the 13.5 N m step of the compensation's onset.)"""
        s = min(self.input_step, dt)
        q0, v0, v1 = x0[:2], x0[2:], x1[2:]
        jump = np.zeros(2)
        if s < dt and np.all(np.isfinite(x0)):
            with np.errstate(over='ignore', invalid='ignore'):
                jump = np.linalg.solve(self.arm.mass_matrix_from_cos(math.cos(q0[1])),
                                       u1 - u0)
            if not np.all(np.isfinite(jump)):
                jump = np.zeros(2)  # an absurd input: the integration resets on it anyway
        a0 = (v1 - v0 - jump * (dt - s)) / dt
        a1 = a0 + jump
        vs, qs = v0 + a0 * s, q0 + v0 * s + 0.5 * a0 * s * s
        q_end = qs + vs * (dt - s) + 0.5 * a1 * (dt - s) ** 2
        drift = (x1[:2] - q_end) / dt  # what the model of the interval leaves: spread evenly

        def at(a: float) -> np.ndarray:
            if a <= s:
                q, v = q0 + v0 * a + 0.5 * a0 * a * a, v0 + a0 * a
            else:
                b = a - s
                q, v = qs + vs * b + 0.5 * a1 * b * b, vs + a1 * b
            return np.concatenate([q + drift * a, v])
        return at

    def _integrate(self, dt: float, x0, u0, x1, u1) -> None:
        n = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / n
        xh, f = self.x_hat, self.f_hat
        measured = self._measured_between(dt, x0, u0, x1, u1)
        with np.errstate(over='ignore', invalid='ignore'):  # caught below: reset
            for i in range(n):
                a = i * h
                x = measured(a)
                u = u0 if a < self.input_step - 1e-12 else u1
                x_dot, f_dot = self._derivatives(xh, f, x, u)
                xh = xh + h * x_dot
                f = self._project(f + h * f_dot)
        if np.all(np.isfinite(xh)) and np.all(np.isfinite(f)):
            self.x_hat, self.f_hat = xh, f
        else:
            self.resets += 1
            self.reset(x1[:2], x1[2:])

    def update(self, t: float, q, u, dq) -> np.ndarray:
        """Integrate from the previous sample to this one; returns f_hat at time t."""
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        u = as_vector(u, 2, 'u')
        x = np.concatenate([q, dq])
        if self.x_hat is None:
            self.reset(q, dq)
        if self._last is not None:
            t0, x0, u0 = self._last
            dt = t - t0
            if dt <= 0.0 or dt > self.max_step:
                self.gaps += 1  # do not integrate across a gap: re-anchor to the measurement
                self.x_hat = x.copy()
            else:
                self._integrate(dt, x0, u0, x, u)
        self.residual = q - self.x_hat[:2]
        self.velocity_residual = dq - self.x_hat[2:]
        self._last = (t, x, u)
        self.detection.update(t, self.f_hat, self.saturated)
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
