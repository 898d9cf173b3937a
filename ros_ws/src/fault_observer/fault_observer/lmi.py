"""Gain design for the adaptive fault observer: the LMI (9) of Theorem 3.1, with cvxpy and
Clarabel. Pure: ndarrays in, ndarrays out.

Unknowns P = P' > 0 (2n x 2n), Y = P L (2n x n), Ra (p x n); scalars Mx, Md, Ma, rho, mu and
gamma = gamma1 + gamma2 fmax fixed beforehand, so (9) is linear:

    Pi = [[Pi11, Pi12, Pi13], [Pi12', Pi22, 0], [Pi13', 0, Pi33]] <= -epsilon I
    Pi11 = A'P + PA - C'Y' - YC + 2 gamma P + Mx I
    Pi12 = +P N_bar + C' Ra'  (as printed; cross_sign='derived' gives -P N_bar, see 1. below)
    Pi13 = P D_bar,  Pi22 = (2/mu - rho Ma) I,  Pi33 = -rho Md I

This is the 'paper_lmi' design, kept for fidelity with the paper. What an analysis of (9)
found (each checked numerically by the functions at the end of this module and by
test/test_paper_findings.py; `design-gains --check-paper` prints them):

1. The sign of Pi12. With e = x - x_hat and Delta f = f_hat - f (the paper's convention), the
   error dynamics (6) carry -N(x_hat) Delta f, so V = e'Pe + Delta f' Ga^-1 Delta f gives the
   cross term 2 e'(-P N + C'Ra') Delta f: the derived sign is -P N_bar ('derived'); the paper
   prints +P N (its (12) drops the minus). But conjugating Pi by T = diag(I4, -1, I2) maps
   Pi(+P N_bar, Ra) to Pi(-P N_bar, -Ra) (same eigenvalues): the two signs are the same LMI with
   Ra's sign flipped, so feasibility cannot choose between them (`conjugation_gap`).
2. (9) does not certify that f_hat converges, with either sign: lambda_min(-Pi) <= -Pi22 =
   rho Ma - 2/mu = 0.8 < rho Ma = 1.2, so after moving the supply rate rho Delta f' Ma Delta f
   back, V' keeps a positive coefficient on |Delta f|^2; what (9) bounds is an L2 gain from
   Delta f to e. The root cause is structural: the fault enters the velocity rows, only
   positions are measured, C N = 0, so C'Ra' = P N (which would cancel the cross term) has no
   solution (`matching_residual`: the velocity rows of P N_bar, nonzero for every P > 0).
   Whether the observer works is decided by the DC loop gain Ra L_v^-1 M(q2)^-1 N of the
   frozen error dynamics (`dc_loop_gain`, L_v the velocity rows of L): positive at every q2
   for the paper's gains and for the printed-sign solution (they work), negative for the
   derived-sign solution (its observer diverges). The printed sign works on this arm by
   accident. The certified design is fault_observer.certified.
3. The 2 gamma P term of Pi11 (from (12)) is not a valid Lipschitz bound: with
   ||phi|| <= gamma ||e||, 2 e'P phi can reach 2 gamma ||e|| ||P e|| (up to 2 gamma
   lambda_max(P) ||e||^2), more than 2 gamma e'P e by up to (1 + cond P) / (2 sqrt(cond P))
   (`lipschitz_excess`); the sound form is a Schur block [[.. + mu gamma^2 I, P], [P, -mu I]].
4. Gamma_a has a critical value although Theorem 3.1 says any Gamma_a > 0 works: the frozen-q2
   error dynamics [[A - L C, -N(q2)], [Gamma_a Ra C, 0]] with the paper's L, Ra lose stability
   at Gamma_a ~ 1435 (worst at q2 = +-pi; `critical_gamma_a`); at Gamma_a = 1000 the slowest
   mode is about -1.46 1/s (`slowest_mode`): a time constant of 0.7 s after a fault jump.

The default cross_sign stays 'printed' (the working one, as the paper prints it); 'derived' is
one parameter away.

Numerics (DESIGN.md section 3): strictness as Pi <= -eps I and P >= I (without a normalisation
minimising trace(P) drives P to eps I and L = P^-1 Y to 1/eps); the objective minimises
trace(P) + ||Y||_F for modest gains; after the solve the certificate is checked from
eigenvalues, and gains that fail it are refused.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from manip_model import TwoLinkArm

PAPER_L = np.array([[67.0853, 6.5372], [6.5151, 64.6919], [734.9859, 7.8199],
                    [7.5746, 732.1320]])
PAPER_RA = np.array([[13.3204, 11.1004]])


class DesignError(RuntimeError):
    """The LMI is infeasible, the solver failed, or the certificate check failed."""


def state_matrices(n: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """A, C of (2): x = [q; qdot], y = q."""
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    return A, C


def distribution_bounds(arm: TwoLinkArm, N: np.ndarray, D: np.ndarray | None = None,
                        samples: int = 721) -> tuple[np.ndarray, np.ndarray]:
    """N_bar (2n x p) and D_bar (2n x n): constant bounds of Assumptions 3.2 and 3.3.

    N_bar = [0; max_q |M(q)^-1 N|] elementwise; D_bar = [0; dbar I] with dbar the largest
    2-norm of M(q)^-1 D. M depends on q2 only; q2 is sampled on [-pi, pi].
    """
    N = np.asarray(N, float).reshape(2, -1)
    D = np.eye(2) if D is None else np.asarray(D, float)
    minv_n = []
    dbar = 0.0
    for q2 in np.linspace(-np.pi, np.pi, samples):
        Minv = np.linalg.inv(arm.mass_matrix([0.0, q2]))
        minv_n.append(np.abs(Minv @ N))
        dbar = max(dbar, np.linalg.norm(Minv @ D, 2))
    N_bar = np.vstack([np.zeros_like(N), np.max(minv_n, axis=0)])
    D_bar = np.vstack([np.zeros((2, 2)), dbar * np.eye(2)])
    return N_bar, D_bar


@dataclass
class LMIInputs:
    A: np.ndarray
    C: np.ndarray
    N_bar: np.ndarray
    D_bar: np.ndarray
    gamma: float = 0.5
    Mx: float = 0.1
    Md: float = 0.4
    Ma: float = 0.4
    rho: float = 3.0
    mu: float = 5.0
    epsilon: float = 1e-3
    cross_sign: str = 'printed'  # Pi12 = +P N_bar + C'Ra' ('printed') or -P N_bar ('derived')

    @classmethod
    def for_arm(cls, arm: TwoLinkArm | None = None, N=None, **scalars) -> 'LMIInputs':
        arm = arm or TwoLinkArm()
        A, C = state_matrices()
        N_bar, D_bar = distribution_bounds(arm, np.ones((2, 1)) if N is None else N)
        return cls(A=A, C=C, N_bar=N_bar, D_bar=D_bar, **scalars)


@dataclass
class Design:
    P: np.ndarray
    L: np.ndarray
    Ra: np.ndarray
    inputs: LMIInputs
    status: str
    solve_time: float
    pi_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0))
    p_eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(0))
    observer_poles: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _sign(inp: LMIInputs) -> float:
    if inp.cross_sign not in ('derived', 'printed'):
        raise DesignError(f"cross_sign must be 'derived' or 'printed', got {inp.cross_sign!r}")
    return -1.0 if inp.cross_sign == 'derived' else 1.0


def _assemble_pi(P, Y, Ra, inp: LMIInputs, bmat):
    """Pi of (9) from P, Y, Ra: ndarrays with bmat = np.block, or cvxpy expressions with
    bmat = cp.bmat (the same algebra serves both)."""
    A, C, Nb, Db = inp.A, inp.C, inp.N_bar, inp.D_bar
    nx, p, nd = A.shape[0], Nb.shape[1], Db.shape[1]
    P11 = A.T @ P + P @ A - C.T @ Y.T - Y @ C + 2 * inp.gamma * P + inp.Mx * np.eye(nx)
    P12 = _sign(inp) * P @ Nb + C.T @ Ra.T
    P13 = P @ Db
    P22 = (2.0 / inp.mu - inp.rho * inp.Ma) * np.eye(p)
    P33 = -inp.rho * inp.Md * np.eye(nd)
    return bmat([[P11, P12, P13], [P12.T, P22, np.zeros((p, nd))],
                 [P13.T, np.zeros((nd, p)), P33]])


def pi_matrix(P, Y, Ra, inp: LMIInputs) -> np.ndarray:
    """Pi of (9) for numeric P, Y = P L, Ra."""
    return _assemble_pi(np.asarray(P), np.asarray(Y), np.asarray(Ra), inp, np.block)


def _solve(problem, cp) -> float:
    t0 = time.perf_counter()
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise DesignError(f'solver failed: {exc}') from exc
    return time.perf_counter() - t0


def certificate(P, L, Ra, inp: LMIInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eigenvalues of Pi, of P, of A - L C) for given gains."""
    Pi = pi_matrix(P, P @ L, Ra, inp)
    return (np.linalg.eigvalsh(0.5 * (Pi + Pi.T)), np.linalg.eigvalsh(P),
            np.linalg.eigvals(inp.A - L @ inp.C))


def check(design: Design, tol: float = 1e-6) -> None:
    """Raise DesignError unless the certificate holds: max eig(Pi) < -eps (to tol), P > 0,
    A - L C Hurwitz."""
    pi_eig, p_eig, poles = certificate(design.P, design.L, design.Ra, design.inputs)
    design.pi_eigenvalues, design.p_eigenvalues, design.observer_poles = pi_eig, p_eig, poles
    eps = design.inputs.epsilon
    if pi_eig.max() > -eps * (1.0 - tol) + tol:
        raise DesignError(f'certificate fails: largest eigenvalue of Pi is {pi_eig.max():.3g} '
                          f'(needs < -{eps:g})')
    if p_eig.min() <= 0.0:
        raise DesignError(f'certificate fails: P is not positive definite ({p_eig.min():.3g})')
    if poles.real.max() >= 0.0:
        raise DesignError(f'certificate fails: A - L C is not Hurwitz ({poles.real.max():.3g})')


def design(inp: LMIInputs) -> Design:
    """Solve (9) for P, L, Ra; raise DesignError when infeasible or uncertified."""
    import cvxpy as cp
    nx, ny = inp.A.shape[0], inp.C.shape[0]
    p, nd = inp.N_bar.shape[1], inp.D_bar.shape[1]
    P = cp.Variable((nx, nx), symmetric=True)
    Y = cp.Variable((nx, ny))
    Ra = cp.Variable((p, ny))
    Pi = _assemble_pi(P, Y, Ra, inp, cp.bmat)
    size = nx + p + nd
    constraints = [0.5 * (Pi + Pi.T) << -inp.epsilon * np.eye(size), P >> np.eye(nx)]
    problem = cp.Problem(cp.Minimize(cp.trace(P) + cp.norm(Y, 'fro')), constraints)
    elapsed = _solve(problem, cp)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        raise DesignError(f'LMI (9) is {problem.status} for gamma = {inp.gamma:g}')
    Pv = 0.5 * (P.value + P.value.T)
    result = Design(P=Pv, L=np.linalg.solve(Pv, Y.value), Ra=np.asarray(Ra.value),
                    inputs=inp, status=problem.status, solve_time=elapsed)
    check(result)
    return result


def find_p_for_gains(L: np.ndarray, Ra: np.ndarray, inp: LMIInputs) -> Design:
    """Is there a P satisfying (9) for the given L and Ra (Y = P L)? Raises DesignError if
    not (infeasible, or no certificate)."""
    import cvxpy as cp
    nx = inp.A.shape[0]
    p, nd = inp.N_bar.shape[1], inp.D_bar.shape[1]
    P = cp.Variable((nx, nx), symmetric=True)
    Pi = _assemble_pi(P, P @ L, Ra, inp, cp.bmat)
    size = nx + p + nd
    problem = cp.Problem(cp.Minimize(0), [0.5 * (Pi + Pi.T) << -inp.epsilon * np.eye(size),
                                          P >> 1e-6 * np.eye(nx)])
    elapsed = _solve(problem, cp)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        raise DesignError(f'no P satisfies (9) for these L, Ra: {problem.status}')
    result = Design(P=0.5 * (P.value + P.value.T), L=np.asarray(L, float),
                    Ra=np.asarray(Ra, float), inputs=inp, status=problem.status,
                    solve_time=elapsed)
    check(result)
    return result


# -- the findings of the module docstring, as checkable functions --------------------------

def cross_term(P, L, Ra, N_col, e, delta_f, gamma_a: float = 1.0, C=None) -> tuple[float, float]:
    """(V', e'He(P(A - L C))e + 2 e'(-P N + C'Ra') delta_f) for the linear error dynamics
    e' = (A - L C) e - N delta_f, delta_f' = Gamma_a Ra C e (f constant, delta_f = f_hat - f),
    V = e'Pe + delta_f' Gamma_a^-1 delta_f: equal when the derived sign is right (finding 1)."""
    A, C0 = state_matrices()
    C = C0 if C is None else C
    e, df = np.asarray(e, float), np.atleast_1d(np.asarray(delta_f, float))
    e_dot = (A - L @ C) @ e - N_col @ df
    df_dot = gamma_a * Ra @ C @ e
    v_dot = 2.0 * e @ P @ e_dot + 2.0 * df @ df_dot / gamma_a
    Acl = A - L @ C
    form = e @ (Acl.T @ P + P @ Acl) @ e + 2.0 * e @ (-P @ N_col + C.T @ Ra.T) @ df
    return float(v_dot), float(form)


def conjugation_gap(P, Y, Ra, inp: LMIInputs) -> float:
    """max |T Pi(+P N_bar, Ra) T - Pi(-P N_bar, -Ra)| with T = diag(I, -I_p, I): 0 (finding 1)."""
    from dataclasses import replace
    printed = pi_matrix(P, Y, Ra, replace(inp, cross_sign='printed'))
    derived = pi_matrix(P, Y, -np.asarray(Ra), replace(inp, cross_sign='derived'))
    nx, p = inp.A.shape[0], inp.N_bar.shape[1]
    T = np.diag(np.concatenate([np.ones(nx), -np.ones(p), np.ones(inp.D_bar.shape[1])]))
    return float(np.max(np.abs(T @ printed @ T - derived)))


def matching_residual(P, inp: LMIInputs) -> float:
    """min over Ra of ||C'Ra' - P N_bar||_F: > 0 for every P > 0 since C N = 0 (finding 2).
    C'Ra' has zero velocity rows, so the minimum is the norm of the velocity rows of P N_bar."""
    C, PN = inp.C, np.asarray(P) @ inp.N_bar
    sol, *_ = np.linalg.lstsq(C.T, PN, rcond=None)
    return float(np.linalg.norm(C.T @ sol - PN))


def dc_loop_gain(L, Ra, arm: TwoLinkArm | None = None, N=None,
                 q2=np.linspace(-np.pi, np.pi, 361)) -> np.ndarray:
    """Ra L_v^-1 M(q2)^-1 N at each q2 (p = 1: scalars), L_v the velocity rows of L: the
    frozen error dynamics need it > 0 for every q2 (finding 2)."""
    arm = arm or TwoLinkArm()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    Lv = np.asarray(L)[2:, :]
    return np.array([(np.asarray(Ra) @ np.linalg.solve(Lv, np.linalg.solve(
        arm.mass_matrix([0.0, v]), N))).ravel() for v in np.atleast_1d(q2)])


def lipschitz_excess(P) -> tuple[float, np.ndarray]:
    """max over e of ||e|| ||P e|| / e'P e, and the maximising e: with phi = gamma ||e||
    P e / ||P e|| (||phi|| = gamma ||e||, an admissible Lipschitz term) 2 e'P phi exceeds the
    2 gamma e'P e of (12) by this factor (finding 3). Kantorovich: (1 + c) / (2 sqrt c), c =
    cond(P), reached at e = v_min / sqrt(l_min) + v_max / sqrt(l_max)."""
    lam, V = np.linalg.eigh(0.5 * (np.asarray(P) + np.asarray(P).T))
    e = V[:, 0] / np.sqrt(lam[0]) + V[:, -1] / np.sqrt(lam[-1])
    ratio = np.linalg.norm(e) * np.linalg.norm(P @ e) / (e @ P @ e)
    return float(ratio), e


def frozen_error_matrix(L, Ra, gamma_a: float, q2: float, arm: TwoLinkArm | None = None,
                        N=None) -> np.ndarray:
    """[[A - L C, -N(q2)], [Gamma_a Ra C, 0]]: the error dynamics of (5), (10) in
    (e, delta_f = f_hat - f) with q2 frozen (exact for the linear part; finding 4)."""
    arm = arm or TwoLinkArm()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    A, C = state_matrices()
    Nq = np.vstack([np.zeros_like(N), np.linalg.solve(arm.mass_matrix([0.0, q2]), N)])
    p = N.shape[1]
    return np.block([[A - L @ C, -Nq], [gamma_a * np.asarray(Ra) @ C, np.zeros((p, p))]])


def slowest_mode(L, Ra, gamma_a: float, arm: TwoLinkArm | None = None, N=None,
                 q2=np.linspace(-np.pi, np.pi, 361)) -> tuple[float, float]:
    """(max over the q2 grid of max Re lambda of the frozen error dynamics, the worst q2)."""
    worst = max((np.linalg.eigvals(frozen_error_matrix(L, Ra, gamma_a, v, arm, N)).real.max(),
                 v) for v in np.atleast_1d(q2))
    return float(worst[0]), float(worst[1])


def critical_gamma_a(L=PAPER_L, Ra=PAPER_RA, arm: TwoLinkArm | None = None, N=None,
                     q2=np.linspace(-np.pi, np.pi, 361), lo: float = 1.0, hi: float = 1e5,
                     rtol: float = 1e-7) -> float:
    """The Gamma_a at which the frozen error dynamics lose stability at some q2 of the grid
    (bisection between a stable lo and an unstable hi); inf if hi is still stable."""
    def stable(g):
        return slowest_mode(L, Ra, g, arm, N, q2)[0] < 0.0

    if not stable(lo):
        raise DesignError(f'the frozen error dynamics are unstable already at Gamma_a = {lo:g}')
    if stable(hi):
        return float('inf')
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo
