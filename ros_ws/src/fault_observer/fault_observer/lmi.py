"""Gain design for the adaptive fault observer: the LMI (9) of Theorem 3.1, with cvxpy and
Clarabel. Pure: ndarrays in, ndarrays out.

Unknowns P = P' > 0 (2n x 2n), Y = P L (2n x n), Ra (p x n); scalars Mx, Md, Ma, rho, mu and
gamma = gamma1 + gamma2 fmax fixed beforehand, so (9) is linear:

    Pi = [[Pi11, Pi12, Pi13], [Pi12', Pi22, 0], [Pi13', 0, Pi33]] <= -epsilon I
    Pi11 = A'P + PA - C'Y' - YC + 2 gamma P + Mx I
    Pi12 = +P N_bar + C' Ra'  (as printed; cross_sign='derived' gives -P N_bar, see below)
    Pi13 = P D_bar,  Pi22 = (2/mu - rho Ma) I,  Pi33 = -rho Md I

The sign of Pi12: with e = x - x_hat and Delta f = f_hat - f (the paper's convention), the
error dynamics (6) carry -N(x_hat) Delta f, so V = e'Pe + Delta f' Ga^-1 Delta f gives the
cross term 2 e'(-P N) Delta f + 2 Delta f' Ra C e: Pi12 = -P N_bar + C' Ra' ('derived'). The
paper prints +P N (its (12)). Exact cancellation (C'Ra' = P N) is impossible here (it needs
the velocity rows of P N to vanish), so the LMI only bounds the coupling, and either sign
gives a certified solution. But with the derived sign the solution has Ra < 0 and the
observer it gives diverges on all three fault cases in the reference loop, while the printed
sign gives Ra > 0 and an observer as good as the paper's gains (the tests show both). So
the default is 'printed', the derived sign one parameter away; which is right is open.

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
