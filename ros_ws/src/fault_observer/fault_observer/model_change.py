"""A step in what the model leaves unexplained: an actuator fault, or a payload taken? Pure:
s, rad, rad/s, N m, kg.

When the identification's innovation jumps (manip_model.identification.Identifier, its
jump_gate), something changed between two samples. Two hypotheses explain such a step with
one unknown each, from the estimate (theta0, f0) held just before it:

- an actuator fault: f = f0 + df, so N df acts on the joints, whatever the arm does;
- a payload: the mass at the end of link 2 grew by dm (a gripper closing on a load), so
  theta = theta0 + d dm, d = dtheta/dm2 = [l1^2, l2^2, l1 l2, l1, l2, 0, 0, 0, 0]: a torque
  that follows the arm's configuration and motion (its gravity above all).

The momentum balance over [t_a, t], both after the step (t_a: the sample the gate fired at),
tells them apart without a filter's transient and without differentiating velocities
(p = P(q, dq) theta, dp/dt = u + N f + B(q, dq) theta; manip_model.identification):

    rho(t) = (P(t) - P(t_a)) theta0 - int (u + N f0 + B theta0)
           = N (t - t_a) df + N (t - t_a)^2 / 2 df'             (a fault, drifting at df')
           = (int B - (P(t) - P(t_a))) d dm  [+ the fault's terms]  (a payload)

int u exactly (the earlier effort for input_step, then the later one, as the plant applies
them), int B by the trapezoid rule. Each sample over `window` s adds its rho to two least
squares fits: the fault alone (df, df'), and the payload beside it (dm, df, df'), both with
an offset that takes the start's momentum noise (the same in every rho). The fault's terms
take up what the estimate before the step had already absorbed of it (the gate fires a few
samples late) and a fault that drifts meanwhile (case 3's ramp). Their residual sums
decide: the step is the arm's (a model change) if RSS_both <= ratio RSS_fault, that is if
the payload explains most of what the fault alone leaves unexplained; else a fault (the
default: a fault is what the loop must not miss). A step smaller than `min_torque` (a fault's
torque, or a payload's weight at the arm's full reach, g dm (l1 + l2)) is neither: the
gate's noise. Velocity noise enters rho through the end momenta (M s_v, 0.05 N m s at
s_v = 0.01 rad/s) and through the Coulomb friction integrated near zero velocity (tanh of a
noisy dq: up to the Coulomb level for as long as |dq| is within a few s_v), against a
payload's g dm l2 (t - t_a): 5 N m s after 1 s for dm = 0.5 kg. The samples' errors are
correlated (each rho holds all of int B before it), so size_std, computed as for independent
ones, is a lower bound.

What is not told apart: a payload step while the arm sits where the payload's torque is
parallel to N (for N = [1, 1]: l1 cos q1 near 0 and no acceleration, through the window):
the ratio then stays near 1, which reads as a fault.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from manip_model import ParameterError
from manip_model.identification import N_THETA, momentum_regressors

KINDS = ('fault', 'model')
#: the status name of each kind on ~/diagnosis (observer_node; ftc_analysis reads them back)
DIAGNOSIS_NAMES = {'fault': 'fault_observer: actuator fault',
                   'model': 'fault_observer: model change'}


def payload_direction(l1: float, l2: float) -> np.ndarray:
    """d = dtheta/dm2 (9,) of the base parameters (manip_model.identification) for a point
    mass at the end of link 2, of the arm with link lengths l1, l2 [m]."""
    d = np.zeros(N_THETA)
    d[:5] = (l1 * l1, l2 * l2, l1 * l2, l1, l2)
    return d


@dataclass(frozen=True)
class StepSettings:
    """window [s]: how long after the step its samples are fitted; ratio: RSS_model /
    RSS_fault at or below which it is a model change; min_torque [N m]: the smallest torque
    step reported (below: the gate's noise); max_gap [s]: a longer interval between samples
    ends the test undecided."""

    window: float = 1.0
    ratio: float = 0.1
    min_torque: float = 1.0
    max_gap: float = 0.05

    def __post_init__(self) -> None:
        for name in ('window', 'ratio', 'min_torque', 'max_gap'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f'{name} must be finite and > 0, got {v}')


@dataclass
class StepDiagnosis:
    """What a step was: kind 'model' (size: dm2 [kg]) or 'fault' (size: df [N m], one per
    fault component); onset [s]: the first sample after it (the identification's jump);
    decided [s]: the sample the test ended at; torque [N m]: the fault's largest joint torque,
    or the payload's weight at the arm's full reach; rss_ratio: RSS_both / RSS_fault; meta:
    the two RSS, the fault's slope [N m/s] fitted, and for a model change size_std (dm's
    std [kg]) and fault_step (how far the fault fitted beside it moved by the decision
    [N m]), and what the runtime adds."""

    kind: str
    onset: float
    decided: float
    size: np.ndarray
    torque: float
    rss_ratio: float
    samples: int = 0
    meta: dict = field(default_factory=dict)

    def describe(self) -> str:
        if self.kind == 'model':
            return (f'model change at {self.onset:.3f} s: payload m2 {self.size[0]:+.3f} kg '
                    f'(RSS ratio {self.rss_ratio:.3g})')
        steps = ' '.join(f'{v:+.3f}' for v in self.size)
        return (f'actuator fault at {self.onset:.3f} s: f {steps} N m '
                f'(RSS ratio {self.rss_ratio:.3g})')


class StepTest:
    """The two fits over the samples after one step (the module docstring). Feed it each
    sample from the one the step was seen at, in time order; update() returns the
    StepDiagnosis once `window` s are fitted, None before (and None for good, with
    `undecided` set, after a gap or a step below min_torque)."""

    def __init__(self, t: float, q, dq, u, theta0, f0, N, lengths: tuple[float, float],
                 g: float, coulomb_velocity: float, input_step: float,
                 settings: StepSettings | None = None) -> None:
        self.s = settings or StepSettings()
        self.N = np.asarray(N, float).reshape(2, -1)
        self.theta0 = np.asarray(theta0, float)[:N_THETA].copy()
        self.f0 = np.asarray(f0, float).reshape(-1).copy()
        self.d = payload_direction(*lengths)
        self._reach = float(sum(lengths))
        self.g, self.vs, self.input_step = float(g), float(coulomb_velocity), float(input_step)
        self.t_a = self._t = float(t)
        P, B = momentum_regressors(q, dq, self.g, self.vs)
        self._P_a, self._prev = P, (np.asarray(u, float).copy(), B)
        self._int_u, self._int_B = np.zeros(2), np.zeros((2, N_THETA))
        m = self.N.shape[1]
        # the normal equations of [offset; df; df'; dm] (the fault's columns, the payload's)
        self._A, self._b = np.zeros((2 * m + 3, 2 * m + 3)), np.zeros(2 * m + 3)
        self._rr = 0.0
        self.samples = 0
        self.undecided = ''  # why the test ended without a diagnosis

    @property
    def done(self) -> bool:
        return bool(self.undecided)

    def update(self, t: float, q, dq, u) -> StepDiagnosis | None:
        if self.done:
            return None
        T = t - self._t
        if not 0.0 < T <= self.s.max_gap:
            self.undecided = f'a gap of {T:.3f} s between samples'
            return None
        u = np.asarray(u, float)
        P, B = momentum_regressors(q, dq, self.g, self.vs)
        u_prev, B_prev = self._prev
        h = min(self.input_step, T)
        self._int_u += h * u_prev + (T - h) * u
        self._int_B += 0.5 * T * (B + B_prev)
        self._t, self._prev = t, (u.copy(), B)
        span = t - self.t_a
        dP = P - self._P_a
        rho = dP @ self.theta0 - self._int_u - span * (self.N @ self.f0) - self._int_B @ self.theta0
        # an offset (the start's momentum noise, in every rho alike), the fault's step and
        # its slope (a fault that drifts meanwhile), then the payload: (2, 2 + 2 m + 1)
        C = np.column_stack([np.eye(2), span * self.N, 0.5 * span * span * self.N,
                             (self._int_B - dP) @ self.d])
        self._A += C.T @ C
        self._b += C.T @ rho
        self._rr += float(rho @ rho)
        self.samples += 1
        if span < self.s.window:
            return None
        return self._decide(t)

    def _decide(self, t: float) -> StepDiagnosis | None:
        """The two fits' verdict at t."""
        m = self.N.shape[1]
        k = 2 + 2 * m  # the fault's unknowns: the offset, the step and the slope
        A, b = self._A, self._b
        fault = np.linalg.lstsq(A[:k, :k], b[:k], rcond=None)[0]
        rss_f = max(self._rr - float(b[:k] @ fault), 0.0)
        both = np.linalg.lstsq(A, b, rcond=None)[0]
        rss_b = max(self._rr - float(b @ both), 0.0)
        ratio = rss_b / rss_f if rss_f > 0.0 else 1.0
        span = t - self.t_a
        meta = {'rss_fault': rss_f, 'rss_both': rss_b, 'size_std': 0.0,
                'fault_slope': fault[2 + m:k].copy(), 'fault_step': np.zeros(m)}
        if ratio <= self.s.ratio:
            dm = float(both[k])
            kind, size, torque = 'model', np.array([dm]), abs(dm) * self.g * self._reach
            # dm's std: the residual's variance per equation times [A^-1]_kk
            var = rss_b / max(2 * self.samples - (k + 1), 1)
            meta['size_std'] = math.sqrt(max(var * float(np.linalg.pinv(A)[k, k]), 0.0))
            # how far the fault has moved by t beside the payload (its step and drift)
            meta['fault_step'] = both[2:2 + m] + span * both[2 + m:k]
            meta['fault_slope'] = both[2 + m:k].copy()
        else:
            kind, size = 'fault', fault[2:2 + m].copy()
            torque = float(np.max(np.abs(self.N @ size)))
        if not torque >= self.s.min_torque:
            self.undecided = f'a step of {torque:.3g} N m, below min_torque'
            return None
        self.undecided = 'decided'
        return StepDiagnosis(kind, self.t_a, t, size, torque, ratio, self.samples, meta)


def diagnosis_values(d: StepDiagnosis) -> dict[str, str]:
    """A diagnosis as the key-values of its status (floats at full precision, the size's
    components space-separated): kind, onset, decided [s], size [kg or N m], torque [N m],
    rss_ratio, samples."""
    return {'kind': d.kind, 'onset': repr(float(d.onset)), 'decided': repr(float(d.decided)),
            'size': ' '.join(repr(float(v)) for v in d.size), 'torque': repr(float(d.torque)),
            'rss_ratio': repr(float(d.rss_ratio)), 'samples': str(d.samples)}


def diagnosis_record(values: dict[str, str]) -> dict:
    """diagnosis_values read back (a recorded status's key-values) as a plain record: kind,
    onset, decided, size (list), torque, rss_ratio, samples; raises ValueError when one is
    missing or unreadable."""
    try:
        kind = values['kind']
        if kind not in KINDS:
            raise ValueError(f'kind {kind!r}')
        return {'kind': kind, 'onset': float(values['onset']),
                'decided': float(values['decided']),
                'size': [float(v) for v in values['size'].split()],
                'torque': float(values['torque']), 'rss_ratio': float(values['rss_ratio']),
                'samples': int(values['samples'])}
    except (KeyError, ValueError) as exc:
        raise ValueError(f'not a step diagnosis: {exc}') from exc


def as_record(d: StepDiagnosis) -> dict:
    """A diagnosis as diagnosis_record gives it from a bag (ftc-sim's and the graph's alike)."""
    return diagnosis_record(diagnosis_values(d))
