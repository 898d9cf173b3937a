"""Fixed-step integrators on ndarrays. Time in seconds."""
from __future__ import annotations

from typing import Callable

import numpy as np

from .arm import TwoLinkArm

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


def rk4_arm_step(arm: TwoLinkArm, x: np.ndarray, tau0, tau_mid, tau1, h: float) -> np.ndarray:
    """One RK4 step of the arm's state x = [q, qd] (rad, rad/s).

    tau0, tau_mid, tau1 [N m] are the total torques at the stage times t, t + h/2, t + h (a held
    command plus a time-varying fault); scalar arithmetic, several times faster than rk4_step
    on 2-vectors.
    """
    q1, q2, w1, w2 = (float(v) for v in x)
    a = arm.accel
    k1a = a(q1, q2, w1, w2, tau0[0], tau0[1])
    k2q = (w1 + 0.5 * h * k1a[0], w2 + 0.5 * h * k1a[1])
    k2a = a(q1 + 0.5 * h * w1, q2 + 0.5 * h * w2, k2q[0], k2q[1], tau_mid[0], tau_mid[1])
    k3q = (w1 + 0.5 * h * k2a[0], w2 + 0.5 * h * k2a[1])
    k3a = a(q1 + 0.5 * h * k2q[0], q2 + 0.5 * h * k2q[1], k3q[0], k3q[1], tau_mid[0], tau_mid[1])
    k4q = (w1 + h * k3a[0], w2 + h * k3a[1])
    k4a = a(q1 + h * k3q[0], q2 + h * k3q[1], k4q[0], k4q[1], tau1[0], tau1[1])
    s = h / 6.0
    return np.array([
        q1 + s * (w1 + 2.0 * k2q[0] + 2.0 * k3q[0] + k4q[0]),
        q2 + s * (w2 + 2.0 * k2q[1] + 2.0 * k3q[1] + k4q[1]),
        w1 + s * (k1a[0] + 2.0 * k2a[0] + 2.0 * k3a[0] + k4a[0]),
        w2 + s * (k1a[1] + 2.0 * k2a[1] + 2.0 * k3a[1] + k4a[1]),
    ])
