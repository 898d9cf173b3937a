"""A certified fault observer design: an extended-state (PI) observer on the measured state,
with one Lyapunov matrix for every q2. Pure: ndarrays in, ndarrays out (cvxpy + Clarabel).

Why this structure
------------------
The paper's (5) + (10) measure positions only (C = [I 0]). The fault enters the velocity rows,
so C N = 0 and the matching condition C'Ra' = P N of the classical adaptive observer has no
solution; LMI (9) then bounds an L2 gain from Delta f to e, not the convergence of f_hat
(fault_observer.lmi documents the findings). Each delayed JointState sample carries the
measured velocity as well, so the observer here uses the whole state, C = I4:

    x_hat' = A x_hat + [0; M(q)^-1 (u - C(q, dq) dq - g(q) + N f_hat)] + L (x - x_hat)   (5')
    f_hat' = Gamma_a Ra (x - x_hat)                                                       (10')

with x = [q; dq] the measured state and u the torque the plant applied. The nonlinear terms
are evaluated at the *measured* state, so they cancel exactly in the error dynamics (no
Lipschitz constant, no Schur block: the unsound 2 gamma P term of (12) has nothing left to
bound). With xi = [x - x_hat; f - f_hat] (the joint error the user needs):

    xi' = (A_bar(q2) - L_bar C_bar) xi + E f'
    A_bar(q2) = [[A, [0; M(q2)^-1 N]], [0, 0]],  C_bar = [I4 0],  L_bar = [L; Gamma_a Ra],
    E = [0; I_p].

This is exact, not linearised: q2 enters only through B(q2) = M(q2)^-1 N (M depends on q2
alone), and the error dynamics are affine in B. Alternatives considered: the generalised-
momentum residual observer (first order, exact, q2-free, the same information) is used here
as the jump detector's innovation (fault_observer.jump_detector); as the estimator we keep
the state x_hat of (5), so the residual y - C x_hat and the observer state keep their meaning.

The certificate (one P_bar for all q2)
--------------------------------------
Solved at the vertices B_j of a polytope enclosing the curve {B(q2) : q2 in [-pi, pi]}: the
q2 grid cuts it into segments; each segment is enclosed in its chord plus a box covering the
curve's deviation from the chord (its maximum on a sub-grid of spacing s misses the true one
by at most max|d''| s^2 / 8, about 1e-5 here, far inside the 10 % inflation); only the
convex-hull vertices are kept. The LMIs are affine in B, so holding at the vertices they hold
on the hull, hence for every q2, and with one P_bar also for q2(t) varying arbitrarily fast.
With A_j = A_bar(B_j) - L_bar C_bar, h the Euler substep, rho = exp(-alpha h):

  (C1) decay:     A_j' P + P A_j + 2 alpha P < 0      V = xi' P xi:  V' <= -2 alpha V (f const)
  (C2) sampled:   Phi_j' P Phi_j <= rho^2 P, Phi_j = I + h A_j: the Euler substep recursion
                  the observer actually runs decays at the same rate, per substep (a
                  shorter substep h' < h, as at the end of an odd interval, is a convex
                  combination of I and Phi_j: rate >= (1 - rho) / h >= alpha (1 - alpha h/2))
  (C3) L2 / ISS:  [[He(P A_j), P E, Cz'], [E'P, -g I, 0], [Cz, 0, -g I]] < 0, Cz = [0 I_p]:
                  V' + |f - f_hat|^2 / g <= g |f'|^2, so
                  ||f - f_hat||_L2 <= g ||f'||_L2 + sqrt(g V(0))
  (C4) bandwidth: A_j' P A_j <= omega^2 P: |xi'|_P <= omega |xi|_P, every frozen pole has
                  |lambda| <= omega; keeps the gains well below the 200 Hz sample rate
  normalisation P >= I; objective: minimise g (the L2 gain from f' to f - f_hat).
Linear in (P, Y = P L_bar, g). After the solve the certificate is re-checked from
eigenvalues (check_certificate), at the vertices and at any q2 points (off the grid); gains
that fail are refused with a CertificateError naming the condition.

After a fault step Delta f with x_hat = x (xi(0) = [0; Delta f]),
|f(t) - f_hat(t)| <= kappa exp(-alpha t) |Delta f| with kappa = sqrt(lmax(P_ff) lmax(P^-1_ff)):
the certified 1 % time is ln(100 kappa) / alpha (conservative; the measured one is shorter).

Sampling and what is not in the certificate
-------------------------------------------
Samples at 200 Hz, the observer integrates between them with Euler substeps (1 ms) on q, dq
interpolated linearly and the effort as the plant applied it (fault_observer.observer
explains the timing). (C2) covers the Euler recursion; the interpolation error and the Euler
truncation of the true trajectory enter as bounded disturbances, through L_bar (bounded by
C4), not certified: their effect is measured (the no-fault test). Measurement noise is not
in the certificate (plant.sensors adds it on /joint_states); with noisy velocities the
bandwidth omega is the knob that trades noise for speed. A model with joint friction F (a
learned one) takes F at the estimate's velocity (certified_step.derivatives): F being
monotone, F(dq) - F(dq_hat) damps the velocity error, but it is not in the certificate,
which is the frictionless model's.

Largest admissible Gamma_a (the analogue of the paper's critical Gamma_a)
---------------------------------------------------------------------------
The design returns Ra = the fault row of L_bar with Gamma_a = 1. Scaling the fault row by
Gamma_a, `gamma_a_range` returns (a) the interval on which a common P still certifies
(C1), (C2) at every vertex (P re-solved for the fixed gains: sufficient) and (b) the interval
on which the frozen-q2 eigenvalues satisfy Re lambda <= -alpha and |1 + h lambda| <= rho on a
dense q2 grid (necessary). `certify_gains` refuses gains outside (a).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from manip_model import ParameterError, TwoLinkArm

from .lmi import DesignError


class CertificateError(DesignError):
    """The gains do not satisfy the certificate; `reason` names the failing condition."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# -- the model of the error dynamics ------------------------------------------------------

def fault_input(arm: TwoLinkArm, N: np.ndarray, q2: float) -> np.ndarray:
    """B(q2) = M(q2)^-1 N (2 x p): how the fault enters the joint accelerations."""
    return np.linalg.solve(arm.mass_matrix([0.0, float(q2)]), N)


def augmented(B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_bar, C_bar, E) of the extended state [q; dq; f] for fault input B (2 x p)."""
    p = B.shape[1]
    A_bar = np.zeros((4 + p, 4 + p))
    A_bar[0:2, 2:4] = np.eye(2)
    A_bar[2:4, 4:] = B
    C_bar = np.hstack([np.eye(4), np.zeros((4, p))])
    E = np.vstack([np.zeros((4, p)), np.eye(p)])
    return A_bar, C_bar, E


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of 2-D points (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for pt in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], pt) <= 0:
            lower.pop()
        lower.append(pt)
    for pt in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], pt) <= 0:
            upper.pop()
        upper.append(pt)
    return np.array(lower[:-1] + upper[:-1])


def q2_vertices(arm: TwoLinkArm, N: np.ndarray, segments: int = 24, dense: int = 64,
                inflate: float = 1.1) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 2, p) of a polytope that contains B(q2) for every q2 in [-pi, pi], and
    the q2 grid it was built on. See the module docstring."""
    if segments < 2 or dense < 2 or inflate < 1.0:
        raise ParameterError('need segments >= 2, dense >= 2, inflate >= 1')
    N = np.asarray(N, float).reshape(2, -1)
    grid = np.linspace(-math.pi, math.pi, segments + 1)
    cand = []
    for a, b in zip(grid[:-1], grid[1:]):
        Ba, Bb = fault_input(arm, N, a), fault_input(arm, N, b)
        s = np.linspace(0.0, 1.0, dense + 1)
        dev = np.max([np.abs(fault_input(arm, N, a + si * (b - a)) - (Ba + si * (Bb - Ba)))
                      for si in s], axis=0) * inflate
        flat = dev.ravel()
        for end in (Ba, Bb):
            for signs in np.ndindex(*(2,) * flat.size):
                cand.append(end.ravel() + flat * (2 * np.array(signs) - 1))
    cand = np.array(cand)
    verts = _hull_2d(cand) if cand.shape[1] == 2 else np.unique(np.round(cand, 12), axis=0)
    return verts.reshape(-1, 2, N.shape[1]), grid


# -- gains and certificate ------------------------------------------------------------------

@dataclass
class CertifiedGains:
    """L (4 x 4) on x - x_hat; Ra (p x 4) and Gamma_a of f_hat' = Gamma_a Ra (x - x_hat)."""

    L: np.ndarray
    Ra: np.ndarray
    gamma_a: float = 1.0

    def __post_init__(self) -> None:
        self.L = np.asarray(self.L, float)
        self.Ra = np.atleast_2d(np.asarray(self.Ra, float))
        if self.L.shape != (4, 4):
            raise ParameterError(f'L must be 4x4 (C = I4), got {self.L.shape}')
        if self.Ra.ndim != 2 or self.Ra.shape[1] != 4:
            raise ParameterError(f'Ra must be p x 4, got {self.Ra.shape}')
        if not (math.isfinite(self.gamma_a) and self.gamma_a > 0):
            raise ParameterError(f'Gamma_a must be > 0, got {self.gamma_a}')
        if not (np.all(np.isfinite(self.L)) and np.all(np.isfinite(self.Ra))):
            raise ParameterError('L and Ra must be finite')

    @property
    def L_bar(self) -> np.ndarray:
        return np.vstack([self.L, self.gamma_a * self.Ra])

    def scaled(self, gamma_a: float) -> 'CertifiedGains':
        return CertifiedGains(self.L, self.Ra, gamma_a)


@dataclass(frozen=True)
class CertifiedSpec:
    """Inputs of the certified design.

    alpha [1/s]: certified decay rate of V = xi' P xi (|xi|_P <= exp(-alpha t) |xi(0)|_P);
    bandwidth [1/s]: omega of (C4); substep [s]: the observer's Euler substep h of (C2);
    segments: q2 grid segments over [-pi, pi]; epsilon: strictness margin of the LMIs.
    """

    alpha: float = 20.0
    bandwidth: float = 150.0
    substep: float = 1e-3
    segments: int = 24
    epsilon: float = 1e-6

    def __post_init__(self) -> None:
        for name in ('alpha', 'bandwidth', 'substep', 'epsilon'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f'{name} must be finite and > 0, got {v}')
        if self.bandwidth <= self.alpha:
            raise ParameterError('bandwidth must exceed alpha')

    @property
    def rho(self) -> float:
        return math.exp(-self.alpha * self.substep)


@dataclass
class Certificate:
    """What the design certifies, and the margins it was checked with (eigenvalues)."""

    alpha: float
    rho: float
    l2_gain: float | None
    bandwidth: float
    substep: float
    P: np.ndarray
    kappa: float
    vertices: np.ndarray
    margins: dict = field(default_factory=dict)

    @property
    def settle_1pct(self) -> float:
        """Certified time [s] for |f - f_hat| to fall below 1 % of a step (from x_hat = x)."""
        return math.log(100.0 * self.kappa) / self.alpha


@dataclass
class CertifiedDesign:
    gains: CertifiedGains
    certificate: Certificate
    status: str
    solve_time: float
    spec: CertifiedSpec


def closed_loop(gains: CertifiedGains, B: np.ndarray) -> np.ndarray:
    """A_bar(B) - L_bar C_bar: the error dynamics of xi for fault input B."""
    A_bar, C_bar, _ = augmented(B)
    return A_bar - gains.L_bar @ C_bar


def _kappa(P: np.ndarray, p: int) -> float:
    Pinv = np.linalg.inv(P)
    return math.sqrt(np.linalg.eigvalsh(P[-p:, -p:]).max()
                     * np.linalg.eigvalsh(Pinv[-p:, -p:]).max())


def certified_rates(P: np.ndarray, Acl: np.ndarray, h: float) -> tuple[float, float, float]:
    """What P certifies for the error matrix Acl, from eigenvalues of P^-1/2 (.) P^-1/2:
    (the decay rate of (C1): the largest a with He(P Acl) + 2 a P <= 0; the rate of (C2):
    -ln ||I + h Acl||_P / h; ||Acl||_P, the smallest omega of (C4))."""
    lam, V = np.linalg.eigh(P)
    S = V @ np.diag(lam ** -0.5) @ V.T          # P^-1/2
    R = V @ np.diag(lam ** 0.5) @ V.T           # P^1/2
    sym = lambda X: 0.5 * (X + X.T)  # noqa: E731
    decay = -0.5 * np.linalg.eigvalsh(sym(S @ (Acl.T @ P + P @ Acl) @ S)).max()
    phi_norm = np.linalg.norm(R @ (np.eye(Acl.shape[0]) + h * Acl) @ S, 2)
    return float(decay), float(-math.log(phi_norm) / h), float(np.linalg.norm(R @ Acl @ S, 2))


@dataclass
class CertificateCheck:
    """Per q2 point, what P certifies (certified_rates): the decay rate of (C1) [1/s], the
    Euler-substep rate of (C2) [1/s], ||A_cl||_P [1/s]; and the frozen eigenvalues' max Re
    lambda [1/s] and Euler spectral radius max |1 + h lambda|. Margins are against alpha,
    alpha, the bandwidth, -alpha and rho."""

    q2: np.ndarray
    decay_rate: np.ndarray
    sampled_rate: np.ndarray
    p_norm: np.ndarray
    max_real: np.ndarray
    spectral_radius: np.ndarray
    alpha: float
    rho: float
    bandwidth: float | None
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.reason is None

    def margins(self) -> dict:
        """The smallest margins over the points (> 0: certified, in 1/s except 'radius')."""
        out = {'decay': float(self.decay_rate.min() - self.alpha),
               'sampled': float(self.sampled_rate.min() - self.alpha),
               'frozen_poles': float(-self.alpha - self.max_real.max()),
               'radius': float(self.rho - self.spectral_radius.max())}
        if self.bandwidth is not None:
            out['bandwidth'] = float(self.bandwidth - self.p_norm.max())
        return out

    def require(self) -> 'CertificateCheck':
        if self.reason is not None:
            raise CertificateError(self.reason)
        return self


def _frozen(Acl: np.ndarray, h: float) -> tuple[float, float]:
    lam = np.linalg.eigvals(Acl)
    return float(lam.real.max()), float(np.abs(1.0 + h * lam).max())


def _first_failure(chk: CertificateCheck, points, what: str, rtol: float) -> str | None:
    a, at = chk.alpha, lambda i: f'{what} {points[i]:.4f}'  # noqa: E731
    if chk.decay_rate.min() < a * (1.0 - rtol):
        i = int(np.argmin(chk.decay_rate))
        return (f'decay rate {a:g} 1/s not certified at {at(i)}: P certifies '
                f'{chk.decay_rate[i]:.4g} 1/s')
    if chk.sampled_rate.min() < a * (1.0 - rtol):
        i = int(np.argmin(chk.sampled_rate))
        return (f'Euler substep not certified at rate {a:g} 1/s at {at(i)}: P certifies '
                f'{chk.sampled_rate[i]:.4g} 1/s')
    if chk.bandwidth is not None and chk.p_norm.max() > chk.bandwidth * (1.0 + rtol):
        i = int(np.argmax(chk.p_norm))
        return f'bandwidth {chk.bandwidth:g} 1/s exceeded at {at(i)}: {chk.p_norm[i]:.4g}'
    return None


def _frozen_failure(chk: CertificateCheck, points, what: str) -> str | None:
    if chk.max_real.max() > -chk.alpha + 1e-9:
        i = int(np.argmax(chk.max_real))
        return (f'frozen-q2 pole at Re = {chk.max_real[i]:.4g} 1/s, slower than -{chk.alpha:g}, '
                f'at {what} {points[i]:.4f}')
    if chk.spectral_radius.max() > chk.rho + 1e-12:
        i = int(np.argmax(chk.spectral_radius))
        return (f'Euler spectral radius {chk.spectral_radius[i]:.6f} > rho = {chk.rho:.6f} at '
                f'{what} {points[i]:.4f}')
    return None


def _check(gains, P, alpha, Bs, points, what, substep, bandwidth, rtol) -> CertificateCheck:
    P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
    rows = []
    for B in Bs:
        Acl = closed_loop(gains, B)
        rows.append(certified_rates(P, Acl, substep) + _frozen(Acl, substep))
    r = np.array(rows).reshape(-1, 5)
    chk = CertificateCheck(np.asarray(points, float), r[:, 0], r[:, 1], r[:, 2], r[:, 3],
                           r[:, 4], alpha, math.exp(-alpha * substep), bandwidth)
    pmin = np.linalg.eigvalsh(P).min()
    if pmin <= 0:
        chk.reason = f'P is not positive definite (min eigenvalue {pmin:.3g})'
    else:
        chk.reason = (_first_failure(chk, points, what, rtol)
                      or _frozen_failure(chk, points, what))
    return chk


def check_certificate(gains: CertifiedGains, P: np.ndarray, alpha: float, q2_points,
                      arm: TwoLinkArm | None = None, N=None, substep: float = 1e-3,
                      bandwidth: float | None = None, rtol: float = 1e-7) -> CertificateCheck:
    """Re-check the certificate from eigenvalues at arbitrary q2 points (off the design grid
    too): the rates P certifies for (C1), (C2) (and (C4) if bandwidth is given), the frozen-q2
    eigenvalues, P > 0. Returns the check; `reason` is set when one fails."""
    arm = arm or TwoLinkArm()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    q2 = np.atleast_1d(np.asarray(q2_points, float))
    return _check(gains, P, alpha, [fault_input(arm, N, v) for v in q2], q2, 'q2 =', substep,
                  bandwidth, rtol)


def check_vertices(gains: CertifiedGains, P: np.ndarray, alpha: float, vertices,
                   substep: float = 1e-3, bandwidth: float | None = None,
                   rtol: float = 1e-7) -> CertificateCheck:
    """The same check at the polytope's vertices (the B matrices themselves): what makes the
    certificate hold for every q2. `q2` holds the vertex indices."""
    return _check(gains, P, alpha, list(vertices), np.arange(len(vertices)), 'vertex',
                  substep, bandwidth, rtol)


def _solve(problem, cp) -> float:
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # 'optimal_inaccurate' is accepted only through the eigenvalue re-check
            warnings.simplefilter('ignore', UserWarning)
            problem.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise DesignError(f'solver failed: {exc}') from exc
    return time.perf_counter() - t0


def design_certified(arm: TwoLinkArm | None = None, N=None,
                     spec: CertifiedSpec | None = None) -> CertifiedDesign:
    """Solve (C1)-(C4) at the q2 vertices for P, L_bar; minimise the L2 gain. Raises
    DesignError when infeasible, CertificateError when the solution fails the re-check."""
    import cvxpy as cp
    arm = arm or TwoLinkArm()
    spec = spec or CertifiedSpec()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    p = N.shape[1]
    n = 4 + p
    verts, _ = q2_vertices(arm, N, spec.segments)
    h, a, w, eps = spec.substep, spec.alpha, spec.bandwidth, spec.epsilon
    # solved with 0.1 % to spare on alpha, so that solver round-off cannot take the eigenvalue
    # re-check below the alpha claimed
    a_s = a * (1.0 + 1e-3)
    rho_s = math.exp(-a_s * h)
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, 4))
    g = cp.Variable(nonneg=True)
    cons = [P >> np.eye(n)]
    I = np.eye(n)
    for B in verts:
        A_bar, C_bar, E = augmented(B)
        PA = P @ A_bar - Y @ C_bar
        He = PA + PA.T
        cons.append(He + 2 * a_s * P << -eps * I)                                     # (C1)
        PPhi = P + h * PA
        cons.append(cp.bmat([[rho_s ** 2 * P, PPhi.T], [PPhi, P]]) >> eps * np.eye(2 * n))  # (C2)
        Cz = E.T
        cons.append(cp.bmat([[He, P @ E, Cz.T], [E.T @ P, -g * np.eye(p), np.zeros((p, p))],
                             [Cz, np.zeros((p, p)), -g * np.eye(p)]])
                    << -eps * np.eye(n + 2 * p))                                        # (C3)
        cons.append(cp.bmat([[-w * P, PA.T], [PA, -w * P]]) << 0)                      # (C4)
    problem = cp.Problem(cp.Minimize(g), cons)
    elapsed = _solve(problem, cp)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        raise DesignError(f'certified design is {problem.status} for alpha = {a:g} 1/s, '
                          f'bandwidth {w:g} 1/s, substep {h:g} s')
    Pv = 0.5 * (P.value + P.value.T)
    L_bar = np.linalg.solve(Pv, Y.value)
    return certified_design_of(L_bar, Pv, float(g.value), problem.status, elapsed, verts, spec)


def certified_design_of(L_bar: np.ndarray, P: np.ndarray, l2_gain: float, status: str,
                        solve_time: float, vertices, spec: CertifiedSpec) -> CertifiedDesign:
    """The design of gains L_bar = [L; Ra] with the Lyapunov matrix P, re-checked from
    eigenvalues at the polytope's `vertices` (of a fresh solve, or of a stored one). Raises
    CertificateError when the check fails."""
    P = 0.5 * (np.asarray(P, float) + np.asarray(P, float).T)
    L_bar = np.asarray(L_bar, float)
    gains = CertifiedGains(L=L_bar[:4], Ra=L_bar[4:], gamma_a=1.0)
    chk = check_vertices(gains, P, spec.alpha, vertices, spec.substep, spec.bandwidth)
    cert = Certificate(alpha=spec.alpha, rho=spec.rho, l2_gain=l2_gain,
                       bandwidth=spec.bandwidth, substep=spec.substep, P=P,
                       kappa=_kappa(P, L_bar.shape[0] - 4), vertices=np.asarray(vertices),
                       margins={f'vertex_{k}': v for k, v in chk.margins().items()})
    # the certificate is what the eigenvalues say, not what the solver reported
    if chk.reason is not None:
        raise CertificateError(f'the solution fails its own check: {chk.reason}')
    return CertifiedDesign(gains, cert, status, solve_time, spec)


def find_common_p(gains: CertifiedGains, alpha: float, arm: TwoLinkArm | None = None, N=None,
                  substep: float = 1e-3, segments: int = 24,
                  epsilon: float = 1e-6) -> np.ndarray | None:
    """A P >= I satisfying (C1) and (C2) at every vertex for these fixed gains, or None."""
    import cvxpy as cp
    arm = arm or TwoLinkArm()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    n = 4 + N.shape[1]
    verts, _ = q2_vertices(arm, N, segments)
    rho = math.exp(-alpha * substep)
    P = cp.Variable((n, n), symmetric=True)
    cons = [P >> np.eye(n)]
    for B in verts:
        Acl = closed_loop(gains, B)
        Phi = np.eye(n) + substep * Acl
        cons.append(Acl.T @ P + P @ Acl + 2 * alpha * P << -epsilon * np.eye(n))
        cons.append(cp.bmat([[rho ** 2 * P, Phi.T @ P], [P @ Phi, P]]) >> epsilon * np.eye(2 * n))
    problem = cp.Problem(cp.Minimize(cp.trace(P)), cons)
    try:
        _solve(problem, cp)
    except DesignError:
        return None
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or P.value is None:
        return None
    Pv = 0.5 * (P.value + P.value.T)
    return Pv if check_vertices(gains, Pv, alpha, verts, substep).ok else None


def certify_gains(gains: CertifiedGains, alpha: float, arm: TwoLinkArm | None = None, N=None,
                  substep: float = 1e-3, segments: int = 24,
                  check_points: int = 721) -> Certificate:
    """Refuse (CertificateError, with the reason) gains for which no common P certifies decay
    rate alpha and the Euler substep at every q2; otherwise return the certificate (P found
    for these gains, margins of the dense q2 check; no L2 gain or bandwidth: not designed)."""
    arm = arm or TwoLinkArm()
    N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
    p = gains.Ra.shape[0]
    q2 = np.linspace(-math.pi, math.pi, check_points)
    # the frozen eigenvalues first: a cheap necessary condition with a precise reason
    chk = check_certificate(gains, np.eye(4 + p), alpha, q2, arm, N, substep)
    reason = _frozen_failure(chk, q2, 'q2 =')
    if reason is not None:
        raise CertificateError(reason)
    P = find_common_p(gains, alpha, arm, N, substep, segments)
    if P is None:
        raise CertificateError(f'no common P certifies decay rate {alpha:g} 1/s with Euler '
                               f'substep {substep:g} s over q2 in [-pi, pi] for these gains '
                               f'(Gamma_a = {gains.gamma_a:g})')
    chk = check_certificate(gains, P, alpha, q2, arm, N, substep).require()
    return Certificate(alpha=alpha, rho=chk.rho, l2_gain=None, bandwidth=math.inf,
                       substep=substep, P=P, kappa=_kappa(P, p),
                       vertices=q2_vertices(arm, N, segments)[0],
                       margins={f'grid_{k}': v for k, v in chk.margins().items()})


def frozen_limit(gains: CertifiedGains, alpha: float, arm: TwoLinkArm | None = None, N=None,
                 substep: float = 1e-3, q2_points: int = 361, hi: float = 1e3,
                 iters: int = 50) -> tuple[float, float]:
    """(lo, hi) range of the Gamma_a factor on which the frozen-q2 eigenvalues keep
    Re lambda <= -alpha and |1 + h lambda| <= rho on a q2 grid (necessary condition)."""
    arm = arm or TwoLinkArm()
    q2 = np.linspace(-math.pi, math.pi, q2_points)

    def ok(s):
        c = check_certificate(gains.scaled(s), np.eye(4 + gains.Ra.shape[0]), alpha, q2, arm,
                              N, substep)
        return _frozen_failure(c, q2, 'q2 =') is None

    return _bracket(ok, gains.gamma_a, hi, iters)


def _bracket(ok, start: float, hi: float, iters: int) -> tuple[float, float]:
    """Largest interval [lo, up] around `start` (ok there) with ok(), by bisection in log."""
    if not ok(start):
        return math.nan, math.nan
    bounds = []
    for far in (start * hi, start / hi):
        good, bad = math.log(start), math.log(far)
        if ok(far):
            bounds.append(far)
            continue
        for _ in range(iters):
            mid = 0.5 * (good + bad)
            if ok(math.exp(mid)):
                good = mid
            else:
                bad = mid
            if abs(good - bad) < 1e-4:
                break
        bounds.append(math.exp(good))
    return bounds[1], bounds[0]


def gamma_a_range(design: CertifiedDesign, arm: TwoLinkArm | None = None, N=None,
                  iters: int = 12) -> dict:
    """Admissible Gamma_a factors for the designed L, Ra: {'certified': (lo, hi)} where a
    common P certifies (C1), (C2) at every vertex (sufficient), {'frozen': (lo, hi)} where the
    frozen-q2 eigenvalues do (necessary)."""
    g, s = design.gains, design.spec

    def lmi_ok(f):
        return find_common_p(g.scaled(f), s.alpha, arm, N, s.substep, s.segments) is not None

    return {'certified': _bracket(lmi_ok, g.gamma_a, 30.0, iters),
            'frozen': frozen_limit(g, s.alpha, arm, N, s.substep)}
