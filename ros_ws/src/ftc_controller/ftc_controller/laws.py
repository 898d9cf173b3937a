"""The fault-tolerant control laws of section 4. Pure: rad, rad/s, N m, ndarrays.

Both laws take the state the controller believes in (q, dq: the delayed sample, or its
prediction), the desired trajectory sample (q_des, dq_des, ddq_des) and the fault estimate
f_hat, and return the joint torques. The fault compensation term -N f_hat can be switched off.
M(q), C(q, dq) and g(q) are the arm model's (manip_model, eq. (1)).

PD plus compensation, eq. (22):
    u = M(q) a_ff + C(q, dq) dq_des + KP th + KD th_dot - D dbar + g(q_des) - N f_hat
        + Kk tanh(th_dot),     th = q_des - q, th_dot = dq_des - dq
with a_ff = ddq_des ('corrected', the default: a torque needs an acceleration) or dq_des
('printed', as eq. (22) is typeset).

PD plus sliding mode (PDSMC), eqs. (27)-(32):
    z1 = th, z2 = z1_dot + c z1,   s = KP z1 + KD z1_dot + z2
    u = M(q) [(KD + I)^-1 (KP + c) th_dot + (KD + I)^-1 Ks s + ddq_des] - D dbar
        + C(q, dq) dq + g(q) - N f_hat
with g evaluated at the position (eq. (31) prints g(q_dot), DESIGN.md section 3).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from manip_model import ParameterError, ShapeError, TwoLinkArm, as_vector

FEEDFORWARDS = ('corrected', 'printed')
CONTROLLERS = ('pd_comp', 'pdsmc')


def gain_matrix(value, name: str, n: int = 2) -> np.ndarray:
    """A gain given as a scalar, n diagonal entries or an n x n matrix, checked to be
    symmetric positive definite; raises ParameterError saying why not."""
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        g = g * np.eye(n)
    elif g.shape == (n,):
        g = np.diag(g)
    elif g.shape != (n, n):
        raise ShapeError(f'{name} must be a scalar, {n} diagonal values or {n}x{n}, '
                         f'got shape {g.shape}')
    if not np.all(np.isfinite(g)):
        raise ParameterError(f'{name} has a non-finite entry')
    if not np.allclose(g, g.T):
        raise ParameterError(f'{name} must be symmetric')
    eig = np.linalg.eigvalsh(g)
    if eig.min() <= 0.0:
        raise ParameterError(f'{name} must be positive definite (eigenvalues {eig.tolist()})')
    return g


def _check_inputs(q, dq, desired, f_hat, p: int):
    q = as_vector(q, 2, 'q')
    dq = as_vector(dq, 2, 'dq')
    if len(desired) != 3:
        raise ShapeError('desired must be (q_des, dq_des, ddq_des)')
    q_des, dq_des, ddq_des = (as_vector(v, 2, n) for v, n in
                              zip(desired, ('q_des', 'dq_des', 'ddq_des')))
    f_hat = as_vector(f_hat, p, 'f_hat')
    return q, dq, q_des, dq_des, ddq_des, f_hat


@dataclass
class FaultCompensation:
    """What both laws share: the model, N, D dbar, and whether to subtract N f_hat."""

    arm: TwoLinkArm = field(default_factory=TwoLinkArm)
    N: np.ndarray = field(default_factory=lambda: np.ones((2, 1)))
    D_dbar: np.ndarray = field(default_factory=lambda: np.zeros(2))
    compensate_fault: bool = True

    def _post(self) -> None:
        self.N = np.asarray(self.N, dtype=float).reshape(2, -1)
        self.D_dbar = as_vector(self.D_dbar, 2, 'D_dbar')

    def torque(self, q, dq, desired, f_hat) -> np.ndarray:
        """The torque [N m]; inputs checked (shapes, finiteness) with typed errors."""
        q, dq, q_des, dq_des, ddq_des, f_hat = _check_inputs(q, dq, desired, f_hat,
                                                             self.N.shape[1])
        return self.torque_unchecked(q, dq, (q_des, dq_des, ddq_des), f_hat)

    def fault_term(self, f_hat: np.ndarray) -> np.ndarray:
        return self.N @ f_hat if self.compensate_fault else np.zeros(2)

    def _model_terms(self, q, dq):
        """M(q), C(q, dq) of eq. (1), without re-validating q and dq."""
        arm = self.arm
        return (arm.mass_matrix_from_cos(np.cos(q[1])),
                arm.coriolis_matrix_from_sin(np.sin(q[1]), dq))


# The diagonal gains of section 5.2, per law: the one home of these defaults (the controller's
# parameter spec declares them from here).
PAPER_GAINS = {'pd_comp': {'KP': [30.0, 30.0], 'KD': [20.0, 20.0], 'Kk': [15.0, 15.0]},
               'pdsmc': {'KP': [20.0, 30.0], 'KD': [5.0, 10.0], 'c': [3.0, 3.0],
                         'Ks': [3.0, 5.0]}}


def _paper(law: str, gain: str):
    return field(default_factory=lambda: np.array(PAPER_GAINS[law][gain]))


@dataclass
class PDCompensation(FaultCompensation):
    """Eq. (22). Defaults: KP = 30 I, KD = 20 I, Kk = 15 I (section 5.2)."""

    KP: np.ndarray = _paper('pd_comp', 'KP')
    KD: np.ndarray = _paper('pd_comp', 'KD')
    Kk: np.ndarray = _paper('pd_comp', 'Kk')
    feedforward: str = 'corrected'

    def __post_init__(self) -> None:
        self._post()
        self.KP = gain_matrix(self.KP, 'KP')
        self.KD = gain_matrix(self.KD, 'KD')
        self.Kk = gain_matrix(self.Kk, 'Kk')
        if self.feedforward not in FEEDFORWARDS:
            raise ParameterError(f'feedforward must be one of {FEEDFORWARDS}, '
                                 f'got {self.feedforward!r}')

    def torque_unchecked(self, q, dq, desired, f_hat) -> np.ndarray:
        """torque() for inputs already known to be finite (2,) arrays: the hot path."""
        arm = self.arm
        q_des, dq_des, ddq_des = desired
        th, th_dot = q_des - q, dq_des - dq
        a_ff = ddq_des if self.feedforward == 'corrected' else dq_des
        M, C = self._model_terms(q, dq)
        return (M @ a_ff + C @ dq_des
                + self.KP @ th + self.KD @ th_dot - self.D_dbar + arm.gravity(q_des)
                - self.fault_term(f_hat) + self.Kk @ np.tanh(th_dot))


@dataclass
class PDSMC(FaultCompensation):
    """Eqs. (27)-(32). Defaults: KP = diag(20, 30), KD = diag(5, 10), c = 3 I,
    Ks = diag(3, 5) (section 5.2)."""

    KP: np.ndarray = _paper('pdsmc', 'KP')
    KD: np.ndarray = _paper('pdsmc', 'KD')
    c: np.ndarray = _paper('pdsmc', 'c')
    Ks: np.ndarray = _paper('pdsmc', 'Ks')

    def __post_init__(self) -> None:
        self._post()
        self.KP = gain_matrix(self.KP, 'KP')
        self.KD = gain_matrix(self.KD, 'KD')
        self.c = gain_matrix(self.c, 'c')
        self.Ks = gain_matrix(self.Ks, 'Ks')
        self._KDI_inv = np.linalg.inv(self.KD + np.eye(2))

    def sliding_surface(self, q, dq, desired) -> np.ndarray:
        """s of eq. (28): KP z1 + KD z1_dot + z2 with z1 = th, z2 = th_dot + c th."""
        q_des, dq_des = as_vector(desired[0], 2, 'q_des'), as_vector(desired[1], 2, 'dq_des')
        th = q_des - as_vector(q, 2, 'q')
        th_dot = dq_des - as_vector(dq, 2, 'dq')
        z2 = th_dot + self.c @ th
        return self.KP @ th + self.KD @ th_dot + z2

    def torque_unchecked(self, q, dq, desired, f_hat) -> np.ndarray:
        """torque() for inputs already known to be finite (2,) arrays: the hot path."""
        arm = self.arm
        q_des, dq_des, ddq_des = desired
        th, th_dot = q_des - q, dq_des - dq
        s = self.KP @ th + self.KD @ th_dot + th_dot + self.c @ th
        v = self._KDI_inv @ ((self.KP + self.c) @ th_dot + self.Ks @ s) + ddq_des
        M, C = self._model_terms(q, dq)
        return (M @ v - self.D_dbar + C @ dq
                + arm.gravity(q) - self.fault_term(f_hat))


def make_law(kind: str, arm: TwoLinkArm | None = None, N=None, gains: dict | None = None,
             feedforward: str = 'corrected', compensate_fault: bool = True, D_dbar=None):
    """A law by name ('pd_comp' or 'pdsmc') with gains overriding the paper's defaults."""
    common = dict(arm=arm or TwoLinkArm(), N=np.ones((2, 1)) if N is None else N,
                  D_dbar=np.zeros(2) if D_dbar is None else D_dbar,
                  compensate_fault=compensate_fault)
    gains = dict(gains or {})
    if kind == 'pd_comp':
        unknown = set(gains) - {'KP', 'KD', 'Kk'}
        if unknown:
            raise ParameterError(f'pd_comp has no gains {sorted(unknown)}')
        return PDCompensation(**common, feedforward=feedforward, **gains)
    if kind == 'pdsmc':
        unknown = set(gains) - {'KP', 'KD', 'c', 'Ks'}
        if unknown:
            raise ParameterError(f'pdsmc has no gains {sorted(unknown)}')
        return PDSMC(**common, **gains)
    raise ParameterError(f'controller must be one of {CONTROLLERS}, got {kind!r}')
