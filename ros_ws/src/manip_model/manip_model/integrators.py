"""Fixed-step integrators on ndarrays. Time in seconds.

The arm's RK4 step is written once, as the plain scalar function `rk4_arm_step_scalar`:
`rk4_arm_step` calls it, and manip_model.kernels compiles it (and eq. (1) with it).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .arm import TwoLinkArm, forward_dynamics_scalar
from .errors import ParameterError

Derivative = Callable[[float, np.ndarray], np.ndarray]


def rk4_step(f: Derivative, t: float, x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of x' = f(t, x) from t to t + h."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_integrate(f: Derivative, t0: float, x0: np.ndarray, h: float, steps: int) -> np.ndarray:
    """Integrate `steps` RK4 steps; returns the trajectory, shape (steps + 1, len(x0))."""
    if not h > 0.0:
        raise ParameterError(f'step h must be > 0, got {h}')
    x = np.asarray(x0, dtype=float)
    out = np.empty((steps + 1, x.size))
    out[0] = x
    for k in range(steps):
        x = rk4_step(f, t0 + k * h, x, h)
        out[k + 1] = x
    return out


def rk4_arm_step_scalar(p, q1, q2, dq1, dq2, tau0_1, tau0_2, tau_mid_1, tau_mid_2,
                        tau1_1, tau1_2, h):
    """One classical RK4 step of eq. (1), x = (q1, q2, dq1, dq2), from t to t + h.

    p = TwoLinkArm.params; tau0_*, tau_mid_*, tau1_* [N m] are the total torques at the stage
    times t, t + h/2, t + h. Floats in, the new (q1, q2, dq1, dq2) out; no validation.
    """
    k1a = forward_dynamics_scalar(p, q1, q2, dq1, dq2, tau0_1, tau0_2)
    k2q1 = dq1 + 0.5 * h * k1a[0]
    k2q2 = dq2 + 0.5 * h * k1a[1]
    k2a = forward_dynamics_scalar(p, q1 + 0.5 * h * dq1, q2 + 0.5 * h * dq2, k2q1, k2q2,
                                  tau_mid_1, tau_mid_2)
    k3q1 = dq1 + 0.5 * h * k2a[0]
    k3q2 = dq2 + 0.5 * h * k2a[1]
    k3a = forward_dynamics_scalar(p, q1 + 0.5 * h * k2q1, q2 + 0.5 * h * k2q2, k3q1, k3q2,
                                  tau_mid_1, tau_mid_2)
    k4q1 = dq1 + h * k3a[0]
    k4q2 = dq2 + h * k3a[1]
    k4a = forward_dynamics_scalar(p, q1 + h * k3q1, q2 + h * k3q2, k4q1, k4q2, tau1_1, tau1_2)
    s = h / 6.0
    return (q1 + s * (dq1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
            q2 + s * (dq2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
            dq1 + s * (k1a[0] + 2.0 * k2a[0] + 2.0 * k3a[0] + k4a[0]),
            dq2 + s * (k1a[1] + 2.0 * k2a[1] + 2.0 * k3a[1] + k4a[1]))


def rk4_arm_hold_scalar(p, q1, q2, dq1, dq2, tau1, tau2, h, n):
    """n RK4 steps of size h (rk4_arm_step_scalar) under the constant total torque
    (tau1, tau2) [N m]; floats in, the new (q1, q2, dq1, dq2) out; no validation."""
    for _ in range(n):
        q1, q2, dq1, dq2 = rk4_arm_step_scalar(p, q1, q2, dq1, dq2, tau1, tau2, tau1, tau2,
                                               tau1, tau2, h)
    return q1, q2, dq1, dq2


def rk4_arm_step(arm: TwoLinkArm, x: np.ndarray, tau0, tau_mid, tau1, h: float) -> np.ndarray:
    """One RK4 step of the arm's state x = [q, dq] (rad, rad/s); returns the new x.

    tau0, tau_mid, tau1 [N m] are the total torques at the stage times t, t + h/2, t + h (a held
    command plus a time-varying fault); scalar arithmetic (rk4_arm_step_scalar), several times
    faster than rk4_step on 2-vectors.
    """
    q1, q2, dq1, dq2 = (float(v) for v in x)
    return np.array(rk4_arm_step_scalar(arm.params, q1, q2, dq1, dq2, tau0[0], tau0[1],
                                        tau_mid[0], tau_mid[1], tau1[0], tau1[1], h))
