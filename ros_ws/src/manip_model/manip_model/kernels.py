"""Compiled (numba) inner loops of the arm model, for the paths that run hundreds of model
steps per control cycle (the delay predictor, the reference simulation, the plant).

Same equations as TwoLinkArm.accel and rk4_arm_step, on float64 arrays; params is
(l1, l2, m1, m2, g). The tests check them against the pure-Python model to round-off.
Compiled on first use and cached on disk (numba cache=True).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def _accel(p, q1, q2, w1, w2, t1, t2):
    l1, l2, m1, m2, g = p[0], p[1], p[2], p[3], p[4]
    s2 = math.sin(q2)
    c2 = math.cos(q2)
    m2l1l2 = m2 * l1 * l2
    m22 = m2 * l2 * l2
    m11 = (m1 + m2) * l1 * l1 + m22 + 2.0 * m2l1l2 * c2
    m12 = m22 + m2l1l2 * c2
    h = m2l1l2 * s2
    g12 = m2 * l2 * g * math.cos(q1 + q2)
    g1 = (m1 + m2) * l1 * g * math.cos(q1) + g12
    r1 = t1 + h * (2.0 * w1 * w2 + w2 * w2) - g1
    r2 = t2 - h * w1 * w1 - g12
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@njit(cache=True, fastmath=False)
def _rk4(p, x0, x1, x2, x3, a0, a1, b0, b1, c0, c1, h):
    k1 = _accel(p, x0, x1, x2, x3, a0, a1)
    v1 = x2 + 0.5 * h * k1[0]
    v2 = x3 + 0.5 * h * k1[1]
    k2 = _accel(p, x0 + 0.5 * h * x2, x1 + 0.5 * h * x3, v1, v2, b0, b1)
    u1 = x2 + 0.5 * h * k2[0]
    u2 = x3 + 0.5 * h * k2[1]
    k3 = _accel(p, x0 + 0.5 * h * v1, x1 + 0.5 * h * v2, u1, u2, b0, b1)
    z1 = x2 + h * k3[0]
    z2 = x3 + h * k3[1]
    k4 = _accel(p, x0 + h * u1, x1 + h * u2, z1, z2, c0, c1)
    s = h / 6.0
    return (x0 + s * (x2 + 2.0 * v1 + 2.0 * u1 + z1),
            x1 + s * (x3 + 2.0 * v2 + 2.0 * u2 + z2),
            x2 + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            x3 + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]))


@njit(cache=True, fastmath=False)
def rk4_step_jit(p, x, tau0, tau_mid, tau1, h):
    """One RK4 step with stage torques (as rk4_arm_step); returns a new (4,) array."""
    r = _rk4(p, x[0], x[1], x[2], x[3], tau0[0], tau0[1], tau_mid[0], tau_mid[1],
             tau1[0], tau1[1], h)
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = r
    return out


@njit(cache=True, fastmath=False)
def rk4_hold_jit(p, x, tau, h, n):
    """n RK4 steps of size h under the constant torque tau; returns a new (4,) array."""
    x0, x1, x2, x3 = x[0], x[1], x[2], x[3]
    for _ in range(n):
        x0, x1, x2, x3 = _rk4(p, x0, x1, x2, x3, tau[0], tau[1], tau[0], tau[1],
                              tau[0], tau[1], h)
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = x0, x1, x2, x3
    return out


def arm_params(arm) -> np.ndarray:
    """The params array of the kernels for a TwoLinkArm."""
    return np.array([arm.l1, arm.l2, arm.m1, arm.m2, arm.g])
