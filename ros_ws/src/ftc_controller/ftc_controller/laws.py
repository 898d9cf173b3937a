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

import math
import sys
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model import ModelError, ParameterError, ShapeError, TwoLinkArm, as_vector
from manip_model.arm import coriolis_coefficient, friction_terms, gravity_terms, mass_terms
from manip_model.kernels import arm_params, callee_key, rebuilt, registered, source_key

FEEDFORWARDS = ('corrected', 'printed')
#: the laws' codes in the compiled kernel (law_torque's `kind`; a plugin's compiled torque
#: is called with PLUGIN_LAW)
PD_COMP, PDSMC_LAW, PLUGIN_LAW = 0, 1, 2
#: the gain stack's depth: at most this many gain matrices per law
GAIN_STACK = 5


# -- the laws on floats: the one implementation, compiled into torque_jit ----------------------
# p = TwoLinkArm.params (manip_model.kernels.arm_params); G the law's (5, 2, 2) gain stack
# (FaultCompensation.gain_stack); vectors are (2,) float64 arrays; nf = N f_hat [N m], zero
# when the law does not compensate.

@register_jitable
def _mv(A, x0, x1):
    """A (2, 2) times (x0, x1)."""
    return A[0, 0] * x0 + A[0, 1] * x1, A[1, 0] * x0 + A[1, 1] * x1


@register_jitable
def law_torque(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
    """(u1, u2) [N m] of eq. (22) (kind PD_COMP; G = KP, KD, Kk; `corrected`: a_ff =
    ddq_des, else dq_des) or eqs. (27)-(32) (kind PDSMC_LAW; G = KP, KD, c, Ks,
    (KD + I)^-1)."""
    th0, th1 = q_des[0] - q[0], q_des[1] - q[1]
    td0, td1 = dq_des[0] - dq[0], dq_des[1] - dq[1]
    m11, m12, m22 = mass_terms(p, math.cos(q[1]))
    h = coriolis_coefficient(p, math.sin(q[1]))
    kp0, kp1 = _mv(G[0], th0, th1)
    kd0, kd1 = _mv(G[1], td0, td1)
    if kind == PD_COMP:
        a0, a1 = (ddq_des[0], ddq_des[1]) if corrected else (dq_des[0], dq_des[1])
        g0, g1 = gravity_terms(p, q_des[0], q_des[1])
        kk0, kk1 = _mv(G[2], math.tanh(td0), math.tanh(td1))
        # M a_ff + C(q, dq) dq_des, C = [[-h dq2, -h (dq1 + dq2)], [h dq1, 0]]
        u0 = (m11 * a0 + m12 * a1) + (-h * dq[1] * dq_des[0] - h * (dq[0] + dq[1]) * dq_des[1])
        u1 = (m12 * a0 + m22 * a1) + h * dq[0] * dq_des[0]
        # the model's friction where the law takes its gravity: the reference's (0 for the
        # paper's arm; a learned model's otherwise)
        f0, f1 = friction_terms(p, dq_des[0], dq_des[1])
        return (u0 + kp0 + kd0 - D_dbar[0] + g0 - nf[0] + kk0 + f0,
                u1 + kp1 + kd1 - D_dbar[1] + g1 - nf[1] + kk1 + f1)
    c0, c1 = _mv(G[2], th0, th1)
    s0, s1 = kp0 + kd0 + td0 + c0, kp1 + kd1 + td1 + c1
    r0, r1 = _mv(G[0], td0, td1)
    e0, e1 = _mv(G[2], td0, td1)
    k0, k1 = _mv(G[3], s0, s1)
    v0, v1 = _mv(G[4], r0 + e0 + k0, r1 + e1 + k1)
    v0, v1 = v0 + ddq_des[0], v1 + ddq_des[1]
    g0, g1 = gravity_terms(p, q[0], q[1])
    # M v - D dbar + C(q, dq) dq + g(q) + F(dq) - N f_hat (F: the model's friction, 0 for
    # the paper's arm)
    cq0 = -h * dq[1] * dq[0] - h * (dq[0] + dq[1]) * dq[1]
    cq1 = h * dq[0] * dq[0]
    f0, f1 = friction_terms(p, dq[0], dq[1])
    return ((m11 * v0 + m12 * v1) - D_dbar[0] + cq0 + g0 - nf[0] + f0,
            (m12 * v0 + m22 * v1) - D_dbar[1] + cq1 + g1 - nf[1] + f1)


def _build(key: int):
    """The cached kernel; `key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False)
    def torque_jit(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf):
        """law_torque as a new (2,) array."""
        key  # noqa: B018  (keys the cache on the arm's and the laws' source)
        u = np.empty(2)
        u[0], u[1] = law_torque(kind, p, G, corrected, D_dbar, q, dq, q_des, dq_des,
                                ddq_des, nf)
        return u

    return torque_jit


torque_jit = _build(source_key(sys.modules[__name__]))
_PLUGIN_KERNELS: dict = {}


def torque_kernel(law_fn=None):
    """torque_jit over `law_fn` instead of law_torque (a plugin's compiled torque: a
    function with law_torque's arguments returning (u1, u2)), built once per process and
    cached by numba on disk, keyed on this module's source and law_fn's package
    (manip_model.kernels.callee_key); torque_jit itself for None."""
    if law_fn is None:
        return torque_jit
    kernel = _PLUGIN_KERNELS.get(law_fn)
    if kernel is None:
        key = source_key(sys.modules[__name__]) ^ callee_key(law_fn)
        kernel = _PLUGIN_KERNELS[law_fn] = rebuilt(torque_jit, key,
                                                   law_torque=registered(law_fn))
    return kernel


def compiled_torque_problem(cls) -> str | None:
    """Why a PluginLaw class's compiled_torque cannot be compiled here, or None: not a
    function, more gains than the stack holds, or nothing to key numba's cache on
    (manip_model.kernels.callee_key)."""
    law_fn = cls.compiled_torque
    if law_fn is None:
        return None
    if not callable(law_fn):
        return f'compiled_torque is not a function: {law_fn!r}'
    if len(cls.GAINS) > GAIN_STACK:
        return f'a compiled torque takes at most {GAIN_STACK} gains, GAINS has {len(cls.GAINS)}'
    try:
        callee_key(law_fn)
    except ValueError as exc:
        return f'compiled_torque: {exc}'
    return None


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
    #: the compiled torque the law runs (torque_kernel's)
    _torque_jit = staticmethod(torque_jit)

    def _post(self) -> None:
        self.N = np.asarray(self.N, dtype=float).reshape(2, -1)
        self.D_dbar = as_vector(self.D_dbar, 2, 'D_dbar')

    def torque(self, q, dq, desired, f_hat) -> np.ndarray:
        """The torque [N m]; inputs checked (shapes, finiteness) with typed errors."""
        q, dq, q_des, dq_des, ddq_des, f_hat = _check_inputs(q, dq, desired, f_hat,
                                                             self.N.shape[1])
        return self.torque_unchecked(q, dq, (q_des, dq_des, ddq_des), f_hat)

    def set_arm(self, arm: TwoLinkArm) -> None:
        """The model from the next torque on (a learned one), in place: the compiled law
        reads this array."""
        self.arm = arm
        if getattr(self, '_p', None) is not None:
            self._p[:] = arm.params

    def fault_term(self, f_hat: np.ndarray) -> np.ndarray:
        return self.N @ f_hat if self.compensate_fault else np.zeros(2)

    def _kernel(self, kind: int, gains) -> None:
        """The compiled law's arguments, fixed at construction; compiled (or loaded from
        numba's cache) now, not at the first tick."""
        self.kind = kind
        self.gain_stack = np.zeros((GAIN_STACK, 2, 2))
        self.gain_stack[:len(gains)] = gains
        self._p = arm_params(self.arm)
        self._corrected = getattr(self, 'feedforward', '') == 'corrected'
        self.torque_unchecked(np.zeros(2), np.zeros(2), (np.zeros(2),) * 3,
                              np.zeros(self.N.shape[1]))

    def torque_unchecked(self, q, dq, desired, f_hat) -> np.ndarray:
        """torque() for inputs already known to be finite (2,) arrays: the hot path (the
        compiled law_torque)."""
        q_des, dq_des, ddq_des = desired
        return self._torque_jit(self.kind, self._p, self.gain_stack, self._corrected,
                                self.D_dbar, q, dq, q_des, dq_des, ddq_des,
                                self.fault_term(f_hat))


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
        self._kernel(PD_COMP, (self.KP, self.KD, self.Kk))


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
        self._kernel(PDSMC_LAW, (self.KP, self.KD, self.c, self.Ks,
                                 np.linalg.inv(self.KD + np.eye(2))))

    def sliding_surface(self, q, dq, desired) -> np.ndarray:
        """s of eq. (28): KP z1 + KD z1_dot + z2 with z1 = th, z2 = th_dot + c th."""
        q_des, dq_des = as_vector(desired[0], 2, 'q_des'), as_vector(desired[1], 2, 'dq_des')
        th = q_des - as_vector(q, 2, 'q')
        th_dot = dq_des - as_vector(dq, 2, 'dq')
        z2 = th_dot + self.c @ th
        return self.KP @ th + self.KD @ th_dot + z2


# -- laws from other packages ------------------------------------------------------------

BUILTIN_LAWS = ('pd_comp', 'pdsmc')


class PluginLaw(FaultCompensation):
    """The base of a law defined in another package and found by its entry point in the
    group 'ftc_controller.laws' (ftc_controller.registry, docs/extending.md). A subclass
    declares `GAINS` ({name: default per joint}, each declared as the controller parameter
    `<law>.<name>`, a list of 2) and a docstring with its equation, takes them as keyword
    arguments of its constructor (after the FaultCompensation fields), and gives its torque
    in one of two ways:

    - `compiled_torque`: a plain function with law_torque's arguments (kind = PLUGIN_LAW,
      p = the model's params array, G = the gains in GAINS' order as a (5, 2, 2) stack,
      corrected, D_dbar, q, dq, q_des, dq_des, ddq_des, nf = N f_hat or zeros) returning
      (u1, u2) [N m], written with the model's registered functions (manip_model.arm). It is
      compiled with the paper's laws (torque_kernel): the nodes run it, and so do ftc-sim's
      compiled loop and campaigns, with the same numbers;
    - or `law_torque(q, dq, q_des, dq_des, ddq_des, f_hat)` -> (2,) torques [N m] in Python,
      with the model at self.arm and the fault term at self.fault_term(f_hat): the nodes,
      ftc-sim's interpreted loop and campaigns run it; the compiled loop does not (it says so).

    What the law raises is contained: the tick gives no command and says why (ModelError),
    the node goes on, and the plant's timeout policy holds the arm."""

    GAINS: dict = {}
    compiled_torque = None
    kind = None  # no code in the compiled kernel, unless compiled_torque is given

    def __init__(self, arm=None, N=None, D_dbar=None, compensate_fault: bool = True,
                 feedforward: str = 'corrected', **gains) -> None:
        super().__init__(arm=arm or TwoLinkArm(), N=np.ones((2, 1)) if N is None else N,
                         D_dbar=np.zeros(2) if D_dbar is None else D_dbar,
                         compensate_fault=compensate_fault)
        self._post()
        self.feedforward = feedforward
        for name, default in self.GAINS.items():
            setattr(self, name, gain_matrix(gains.pop(name, default), name))
        if gains:
            raise ParameterError(f'{type(self).__name__} has no gains {sorted(gains)}')
        law_fn = type(self).compiled_torque
        if law_fn is None:
            return
        name = type(self).__name__
        problem = compiled_torque_problem(type(self))
        if problem is not None:
            raise ParameterError(f'{name}: {problem}')
        try:
            self._torque_jit = torque_kernel(law_fn)
            self._kernel(PLUGIN_LAW, [getattr(self, g) for g in self.GAINS])
        except Exception as exc:  # noqa: BLE001 - numba's typing error, said in one line
            exc = exc.__cause__ if isinstance(exc, ModelError) and exc.__cause__ else exc
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
            what = ('does not compile' if type(exc).__module__.startswith('numba')
                    else 'raised at the zero state')
            raise ParameterError(f'{name}.compiled_torque {what}: '
                                 f'{type(exc).__name__}: {first}') from None

    def law_torque(self, q, dq, q_des, dq_des, ddq_des, f_hat) -> np.ndarray:
        raise NotImplementedError

    def torque_unchecked(self, q, dq, desired, f_hat) -> np.ndarray:
        try:
            if self.kind is not None:
                u = super().torque_unchecked(q, dq, desired, f_hat)
            else:
                u = np.asarray(self.law_torque(q, dq, *desired, f_hat),
                               dtype=float).reshape(-1)
        except Exception as exc:  # noqa: BLE001 - a plugin's failure, contained and said
            raise ModelError(f'the law {type(self).__name__} raised {type(exc).__name__}: '
                             f'{exc}') from exc
        if u.shape != (2,):
            raise ModelError(f'the law {type(self).__name__} returned {u.shape[0]} torques, '
                             'not 2')
        return u


def make_law(kind: str, arm: TwoLinkArm | None = None, N=None, gains: dict | None = None,
             feedforward: str = 'corrected', compensate_fault: bool = True, D_dbar=None):
    """A law by name ('pd_comp', 'pdsmc' or one of ftc_controller.registry.PLUGIN_LAWS)
    with gains overriding its defaults."""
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
    from .registry import CONTROLLERS, PLUGIN_LAWS
    if kind in PLUGIN_LAWS:
        return PLUGIN_LAWS[kind](**common, feedforward=feedforward, **gains)
    raise ParameterError(f'controller must be one of {CONTROLLERS}, got {kind!r}')
