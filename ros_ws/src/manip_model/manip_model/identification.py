"""Identification of the arm's dynamics from what the loop measures, without differentiating
velocities: the base parameters theta of eq. (1) with friction, recursively, with forgetting,
with the actuator fault N f estimated beside them, and frozen when the motion does not excite
them.

The base parameters
-------------------
Eq. (1) with friction (manip_model.arm) is linear in

    theta = [a1, a2, a3, a4, a5, b1, b2, c1, c2]
    a1 = (m1 + m2) l1^2, a2 = m2 l2^2, a3 = m2 l1 l2   [kg m^2]   (inertia)
    a4 = (m1 + m2) l1,   a5 = m2 l2                    [kg m]     (gravity; g known)
    b1, b2 viscous [N m s/rad], c1, c2 Coulomb [N m] (tanh(dq / v_s), v_s known)

tau = Y(q, dq, ddq) theta (`regressor`): M11 = a1 + a2 + 2 a3 cos q2, M12 = a2 + a3 cos q2,
M22 = a2, h = a3 sin q2, g1 = g (a4 cos q1 + a5 cos(q1 + q2)), g2 = g a5 cos(q1 + q2). These
five are the arm's base parameters for unknown lengths and masses: no column of Y is a
combination of the others over all motions (the test checks Y theta against Pinocchio's joint
torque regressor and its standard parameters, and the rank along the paper's trajectory).

Without ddq: the momentum form
------------------------------
p = M(q) dq = P(q, dq) theta, and with Mdot = C + C' (Property 2.2),

    dp/dt = tau + C(q, dq)' dq - g(q) - F(dq) = tau + B(q, dq) theta.

A first-order filter H = lam / (s + lam) on both sides (H[dp/dt] = lam (p - H[p]) with H[p]
started at p(0)) gives W theta = H[tau], W = lam (P - H[P]) - H[B]: velocities and positions
only, no derivative of the noisy velocity. The filter is exact for the torque (piecewise
constant, switching input_step after each sample) and trapezoidal for P and B, which vary
within a sample: at 200 Hz, lam = 20 1/s, batch least squares on an exact run of the paper's
trajectory recovers theta to 0.15 % (0.0 input_step and end-point samples: 7.6 %). With
noisy velocities lam trades the noise lam P carries against how fast the estimate forms: at
velocity noise 0.01 rad/s, lam = 20 left theta 10-17 % off, 5 within 2 %, 3 within 1 % (the
default; ftc_analysis/test/test_identification_run.py).

The actuator fault
------------------
tau = u + N f: u the applied torque (the sample's effort), f the fault. f is estimated beside
theta as further unknowns with the regressor column H[N] and a random walk of its own
(`fault_drift`, faster: a fault changes, the arm's parameters seldom), so that a fault is
not absorbed into theta nor theta's error into f. A payload changes a2, a3, a5; an actuator
fault moves f alone: the two are told apart by which estimate moves (`Identifier.update`
returns both).

Excitation
----------
theta is identifiable only if the motion excites every direction of W. `excitation()` is the
relative standard deviation of theta that the last `excitation_window` s of samples alone
would give, in its worst direction: noise / sqrt(lambda_min(S)), S the information of those
samples about theta / |theta0| with f's block eliminated (its Schur complement). An absolute
figure, so that it grows when the arm stops (the window's information decays), where a
min/trace ratio would not. Above `max_relative_std` theta is frozen: its covariance does not
grow and the update is f's alone (a consider update: theta's cross-covariance with f follows
it), so that an arm at rest does not drift; `excited` says which.

Units: s, rad, rad/s, N m; theta in the units above. ROS-free.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .arm import TwoLinkArm
from .errors import ParameterError

N_THETA = 9
THETA_NAMES = ('a1', 'a2', 'a3', 'a4', 'a5', 'b1', 'b2', 'c1', 'c2')


def base_parameters(arm: TwoLinkArm) -> np.ndarray:
    """theta of `arm` (the order of THETA_NAMES)."""
    l1, l2, m1, m2 = arm.l1, arm.l2, arm.m1, arm.m2
    return np.array([(m1 + m2) * l1 * l1, m2 * l2 * l2, m2 * l1 * l2, (m1 + m2) * l1, m2 * l2,
                     *arm.viscous, *arm.coulomb])


def arm_of(theta, g: float = 9.81, coulomb_velocity: float = 0.01) -> TwoLinkArm:
    """The TwoLinkArm whose base parameters are theta (a1 a4^-1 = l1, a3 a5^-1 = l1 too;
    the lengths from the gravity terms, the masses from them): raises ParameterError for a
    theta no point-mass arm has."""
    a1, a2, a3, a4, a5 = (float(v) for v in theta[:5])
    if min(a1, a2, a3, a4, a5) <= 0.0:
        raise ParameterError(f'no arm has the base parameters {np.round(theta[:5], 6)}')
    l1, l2 = a1 / a4, a2 / a5
    m2 = a5 / l2
    return TwoLinkArm(l1=l1, l2=l2, m1=a4 / l1 - m2, m2=m2, g=g,
                      viscous=tuple(np.maximum(theta[5:7], 0.0)),
                      coulomb=tuple(np.maximum(theta[7:9], 0.0)),
                      coulomb_velocity=coulomb_velocity)


def arm_near(theta, model: TwoLinkArm, factor: float = 5.0) -> TwoLinkArm:
    """arm_of(theta) with the model's g and Coulomb velocity, refused (ParameterError) unless
    every length and mass is within `factor` of the model's: an estimate beyond that is no
    payload or friction the loop should take on trust (a nearly massless link makes M nearly
    singular in the predictor and the observer)."""
    arm = arm_of(theta, model.g, model.coulomb_velocity)
    for name in ('l1', 'l2', 'm1', 'm2'):
        ratio = getattr(arm, name) / getattr(model, name)
        if not 1.0 / factor <= ratio <= factor:
            raise ParameterError(f'learned {name} = {getattr(arm, name):.4g} is {ratio:.3g} '
                                 f"times the model's (within {factor:g}x only)")
    return arm


def regressor(q, dq, ddq, g: float = 9.81, coulomb_velocity: float = 0.01) -> np.ndarray:
    """Y (2 x 9): tau = Y theta for eq. (1) with friction."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    Y = np.zeros((2, N_THETA))
    Y[0, 0] = ddq[0]
    Y[0, 1] = ddq[0] + ddq[1]
    Y[0, 2] = 2.0 * c2 * ddq[0] + c2 * ddq[1] - s2 * (2.0 * dq[0] * dq[1] + dq[1] * dq[1])
    Y[0, 3] = g * c1
    Y[0, 4] = g * c12
    Y[1, 1] = ddq[0] + ddq[1]
    Y[1, 2] = c2 * ddq[0] + s2 * dq[0] * dq[0]
    Y[1, 4] = g * c12
    Y[0, 5], Y[1, 6] = dq[0], dq[1]
    Y[0, 7], Y[1, 8] = math.tanh(dq[0] / coulomb_velocity), math.tanh(dq[1] / coulomb_velocity)
    return Y


def momentum_regressors(q, dq, g: float = 9.81,
                        coulomb_velocity: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(P, B), 2 x 9 each: p = M(q) dq = P theta and C' dq - g - F = B theta."""
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    P = np.zeros((2, N_THETA))
    P[0, 0] = dq[0]
    P[0, 1] = dq[0] + dq[1]
    P[0, 2] = c2 * (2.0 * dq[0] + dq[1])
    P[1, 1] = dq[0] + dq[1]
    P[1, 2] = c2 * dq[0]
    B = np.zeros((2, N_THETA))
    B[0, 3] = -g * c1
    B[0, 4] = -g * c12
    B[1, 2] = -s2 * dq[0] * (dq[0] + dq[1])
    B[1, 4] = -g * c12
    B[0, 5], B[1, 6] = -dq[0], -dq[1]
    B[0, 7] = -math.tanh(dq[0] / coulomb_velocity)
    B[1, 8] = -math.tanh(dq[1] / coulomb_velocity)
    return P, B


@dataclass
class IdentifierSettings:
    """lam [1/s]: the regressor filter's bandwidth; theta_drift [1/s]: how fast theta may
    change, as a relative random walk (std theta_drift |theta0| per sqrt(s): a payload taken);
    fault_drift [N m/sqrt(s)]: f's random walk (a fault changes much faster than the arm);
    noise [N m]: the equation error of W x = H[u] (velocity noise through lam P);
    max_relative_std: the worst relative std of theta the last excitation_window s alone must
    determine for theta to move at all (`Identifier.excitation`, over a 5 s window: along the
    paper's trajectory 0.35-0.45 once under way, 1-30 in its first 4 s, 1e4 and more at rest;
    a lower threshold froze theta in the trajectory's weaker stretches and slowed it: 2.9 %
    at 14 s with 2, against 0.5 % with 1000); prior [1]: theta0's relative std."""

    lam: float = 3.0
    theta_drift: float = 3e-4
    fault_drift: float = 0.1
    noise: float = 0.2
    max_relative_std: float = 1000.0
    excitation_window: float = 1.0
    prior: float = 0.5
    jump_gate: float = 25.0
    jump_std: float = 20.0
    jump_hold: float = 1.0
    settled_std: float = 0.05

    def __post_init__(self) -> None:
        for name in ('lam', 'theta_drift', 'fault_drift', 'noise', 'max_relative_std',
                     'excitation_window', 'prior', 'jump_gate', 'jump_std', 'jump_hold',
                     'settled_std'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f'{name} must be finite and > 0, got {v}')


class Identifier:
    """A Kalman filter on x = [theta; f] over the filtered momentum equation W x = H[u]
    (from samples (t, q, dq, u): no ddq), theta and f random walks of their own rates.
    Starts from `theta0` (the model's). theta's covariance grows only while the motion excites
    it (`excited`): at rest theta is frozen, not drifting."""

    def __init__(self, theta0, N=None, g: float = 9.81, coulomb_velocity: float = 0.01,
                 settings: IdentifierSettings | None = None, input_step: float = 0.0) -> None:
        """input_step [s]: over the interval from the previous sample to this one, the previous
        sample's effort acts for input_step (the plant's physics step on the command grid, as
        the observer's input_step), this sample's effort after it."""
        self.s = settings or IdentifierSettings()
        self.input_step = float(input_step)
        self.g, self.vs = float(g), float(coulomb_velocity)
        self.N = np.ones((2, 1)) if N is None else np.asarray(N, float).reshape(2, -1)
        theta0 = np.asarray(theta0, float)
        self._scale = np.maximum(np.abs(theta0), 0.1)  # friction starts at 0: 0.1 N m's scale
        self._D = np.concatenate([self._scale, np.ones(self.N.shape[1])])  # theta / theta0
        self.estimate = np.concatenate([theta0, np.zeros(self.N.shape[1])])
        self.P = np.diag(np.concatenate([(self.s.prior * self._scale) ** 2,
                                         np.full(self.N.shape[1], 10.0 ** 2)]))
        self._info = np.zeros((self.n, self.n))  # recent information, for the excitation
        self._t = None
        self.excited = False
        self.updates = 0
        self.jumps = 0  # innovations taken as a jump of f (jump_gate)
        # (t, estimate, covariance) just before the last such jump: what a test of the step
        # (fault_observer.model_change) starts from, and what take_step_as_model goes back to
        self.before_jump: tuple[float, np.ndarray, np.ndarray] | None = None
        self._hold_until = -math.inf

    @property
    def n(self) -> int:
        return N_THETA + self.N.shape[1]

    @property
    def theta(self) -> np.ndarray:
        """The estimate projected onto physically consistent values (inertia and gravity
        terms > 0, friction >= 0); the filter itself runs unprojected (a projection inside
        the recursion would bias it)."""
        theta = self.estimate[:N_THETA].copy()
        theta[:5] = np.maximum(theta[:5], 1e-6)
        theta[5:] = np.maximum(theta[5:], 0.0)
        return theta

    @property
    def theta_std(self) -> np.ndarray:
        """theta's standard deviations from the filter's covariance, in theta's units."""
        return np.sqrt(np.maximum(np.diag(self.P)[:N_THETA], 0.0))

    @property
    def settled(self) -> bool:
        """Whether the inertial parameters are known to settled_std (relative std, from the
        covariance): until then the model is still moving, and what it leaves unexplained
        is the model's, not a fault's."""
        rel = self.theta_std[:5] / np.maximum(np.abs(self.estimate[:5]), 1e-9)
        return bool(np.max(rel) <= self.s.settled_std)

    @property
    def fault(self) -> np.ndarray:
        return self.estimate[N_THETA:].copy()

    def excitation(self) -> float:
        """The relative std of theta, in its worst direction, that the recent samples alone
        determine with f unknown: noise / sqrt(lambda_min) of the Schur complement of f's
        block of their information, theta scaled to theta0 (inf: nothing determined)."""
        k, D = N_THETA, self._D
        R = D[:, None] * self._info * D[None, :]
        S = R[:k, :k] - R[:k, k:] @ np.linalg.pinv(R[k:, k:]) @ R[k:, :k]
        lam_min = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])
        return self.s.noise / math.sqrt(lam_min) if lam_min > 0.0 else math.inf

    def take_step_as_model(self, t: float, before, dtheta, df, dtheta_std) -> None:
        """A jump was the arm's, not the fault's: back to the estimate `before` it (its
        before_jump, as the step's test started from it) with theta moved by dtheta and f by
        df (what the test found beside it), theta's covariance opened by dtheta_std (theta's
        units, along dtheta's direction), and the hold after the jump released from t on."""
        _, estimate, P = before
        dtheta = np.asarray(dtheta, float).reshape(N_THETA)
        self.estimate = estimate.copy()
        self.estimate[:N_THETA] += dtheta
        self.estimate[N_THETA:] += np.asarray(df, float).reshape(-1)
        self.P = P.copy()
        norm = float(np.linalg.norm(dtheta))
        if norm > 0.0:
            v = dtheta / norm * float(dtheta_std)
            self.P[:N_THETA, :N_THETA] += np.outer(v, v)
        self._hold_until = min(self._hold_until, t)

    def update(self, t: float, q, dq, u) -> tuple[np.ndarray, np.ndarray]:
        """One sample: the state (as measured) and the torque applied from it on (the
        sample's effort); returns (theta, f)."""
        u = np.asarray(u, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq)) and np.all(np.isfinite(u))
                and math.isfinite(t)):
            return self.theta, self.fault  # nothing integrated (the caller counts the drop)
        P, B = momentum_regressors(q, dq, self.g, self.vs)
        if self._t is None:
            self._t, self._Pf, self._Bf = t, P.copy(), np.zeros_like(B)
            self._uf, self._Nf = np.zeros(2), np.zeros_like(self.N)
            self._prev = (u, P, B)
            return self.theta, self.fault
        dt = t - self._t
        if not dt > 0.0:
            return self.theta, self.fault
        lam = self.s.lam
        a = math.exp(-lam * dt)
        # the filters over (t_prev, t]: exact for the torque (the previous sample's effort
        # for input_step, then this one's), trapezoidal for P and B (they vary within it)
        u_prev, P_prev, B_prev = self._prev
        h = min(self.input_step, dt)
        a1, a2 = math.exp(-lam * h), math.exp(-lam * (dt - h))
        self._uf = a2 * (a1 * self._uf + (1.0 - a1) * u_prev) + (1.0 - a2) * u
        self._Nf = a * self._Nf + (1.0 - a) * self.N
        self._Bf = a * self._Bf + (1.0 - a) * 0.5 * (B + B_prev)
        self._Pf = a * self._Pf + (1.0 - a) * 0.5 * (P + P_prev)
        self._t, self._prev = t, (u, P, B)
        W = np.hstack([lam * (P - self._Pf) - self._Bf, -self._Nf])
        self._info = math.exp(-dt / self.s.excitation_window) * self._info + W.T @ W
        innovation = self._uf - W @ self.estimate
        S = W @ self.P @ W.T + self.s.noise ** 2 * np.eye(2)
        if float(innovation @ np.linalg.solve(S, innovation)) > self.s.jump_gate:
            # an innovation the random walks make improbable: a fault that jumped. It is f's
            # to take (its variance opened), and theta holds still through the step's
            # transient (jump_hold), which it would otherwise read as a payload
            self.before_jump = (t, self.estimate.copy(), self.P.copy())
            f = np.arange(N_THETA, self.n)
            self.P[f, f] += self.s.jump_std ** 2
            self._hold_until = t + self.s.jump_hold
            self.jumps += 1
        self.excited = t >= self._hold_until and self.excitation() <= self.s.max_relative_std
        # the random walks: f always, theta only while excited. Unexcited, theta's
        # covariance does not grow, so W (with no energy in those directions) moves it by
        # nothing: frozen, where a growing covariance would let noise drag it
        drift = np.concatenate([
            (self.s.theta_drift * self._scale) ** 2 * (1.0 if self.excited else 0.0),
            np.full(self.n - N_THETA, self.s.fault_drift ** 2)]) * dt
        self.P[np.diag_indices(self.n)] += drift
        # unexcited, theta is frozen: the update is f's alone (noise in W along directions
        # the motion does not excite would otherwise drag theta through its prior's spread)
        S = W @ self.P @ W.T + self.s.noise ** 2 * np.eye(2)
        if self.excited:
            K = np.linalg.solve(S, W @ self.P).T
            self.estimate = self.estimate + K @ innovation
            self.P = self.P - K @ W @ self.P
        else:
            # the consider (Schmidt) update: f alone moves, theta's uncertainty is carried
            # (in S and in the cross-covariance) but not reduced
            f = np.arange(N_THETA, self.n)
            K = np.linalg.solve(S, W @ self.P[:, f]).T  # (n_f, 2): f's rows of the gain
            self.estimate[f] = self.estimate[f] + K @ innovation
            self.P[f, :] = self.P[f, :] - K @ W @ self.P
            self.P[:, f] = self.P[f, :].T
        self.P = 0.5 * (self.P + self.P.T)
        self.updates += 1
        return self.theta, self.fault
