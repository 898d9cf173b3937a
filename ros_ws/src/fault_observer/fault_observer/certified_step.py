"""The certified observer between two samples, eqs. (5') and (10'), written once as plain
functions on floats and small float64 arrays, and compiled (numba) into `interval_jit`, the
kernel CertifiedFaultObserver runs. The model terms are eq. (1)'s scalar functions
(manip_model.arm), so nothing here restates the arm.

Units: s, rad, rad/s, N m. p = TwoLinkArm.params as a float64 array
(manip_model.kernels.arm_params); x = [q1, q2, dq1, dq2]; N the (2, m) fault distribution;
L_bar the (4 + m, 4) gain of the extended state (fault_observer.certified).

Compiled on first use and cached on disk (numba cache=True); the kernel carries
manip_model.kernels.SOURCE_KEY, a hash of the arm's source, so an edit there recompiles it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from manip_model.arm import forward_dynamics_scalar, friction_terms, mass_solve_scalar
from manip_model.kernels import SOURCE_KEY

#: below this the substep's time counts as before the input switch [s] (round-off of i * h)
SWITCH_TOLERANCE = 1e-12


@register_jitable
def measured_profile(p, input_step, dt, x0, u0, x1, u1):
    """The measured state between two samples as the input shapes it: the velocity piecewise
    linear with its kink where the input switches (after input_step the acceleration jumps by
    M(q0)^-1 (u1 - u0)), the position its integral, both meeting the two samples. (A linear
    interpolation of the velocity across a torque step puts a velocity error of up to
    M^-1 du input_step into the innovation: 0.5-0.85 N m of f_hat at the 13.5 N m step of the
    compensation's onset.)

    Returns the (5, 2) array of rows a0, a1 (accelerations before / after the switch), qs,
    vs (state at the switch), drift (what the model of the interval leaves of x1's position,
    spread evenly over it), and s = min(input_step, dt), the switch time [s].
    """
    s = min(input_step, dt)
    jump = np.zeros(2)
    if s < dt and np.all(np.isfinite(x0)):
        jump[0], jump[1] = mass_solve_scalar(p, math.cos(x0[1]), u1[0] - u0[0],
                                             u1[1] - u0[1])
        if not np.all(np.isfinite(jump)):
            jump[:] = 0.0  # an absurd input: the integration resets on it anyway
    out = np.empty((5, 2))
    rest = dt - s
    for j in range(2):
        q0, v0 = x0[j], x0[2 + j]
        a0 = (x1[2 + j] - v0 - jump[j] * rest) / dt
        a1 = a0 + jump[j]
        vs, qs = v0 + a0 * s, q0 + v0 * s + 0.5 * a0 * s * s
        q_end = qs + vs * rest + 0.5 * a1 * rest * rest
        out[0, j], out[1, j], out[2, j], out[3, j] = a0, a1, qs, vs
        out[4, j] = (x1[j] - q_end) / dt
    return out, s


@register_jitable
def measured_at_into(a, x0, profile, s, x):
    """The measured state at a in [0, dt) after the earlier sample x0 (measured_profile),
    into x (4,)."""
    for j in range(2):
        if a <= s:
            q = x0[j] + x0[2 + j] * a + 0.5 * profile[0, j] * a * a
            v = x0[2 + j] + profile[0, j] * a
        else:
            b = a - s
            q = profile[2, j] + profile[3, j] * b + 0.5 * profile[1, j] * b * b
            v = profile[3, j] + profile[1, j] * b
        x[j], x[2 + j] = q + profile[4, j] * a, v


@register_jitable
def measured_at(a, x0, profile, s):
    """The measured state (4,) at a in [0, dt) after the earlier sample x0 (measured_profile)."""
    x = np.empty(4)
    measured_at_into(a, x0, profile, s, x)
    return x


@register_jitable
def project_into(f, fmax):
    """f_hat projected onto ||f_hat|| <= fmax in place; returns whether it was."""
    total = 0.0
    for j in range(f.shape[0]):
        total += f[j] * f[j]
    norm = math.sqrt(total)
    if norm > fmax:
        scale = fmax / norm
        for j in range(f.shape[0]):
            f[j] = f[j] * scale
        return True
    return False


@register_jitable
def project(f, fmax):
    """f_hat projected onto ||f_hat|| <= fmax; returns (f, saturated)."""
    out = f.copy()
    return out, project_into(out, fmax)


@register_jitable
def derivatives_into(p, L_bar, N, x_hat, f_hat, x, u, x_dot, inj):
    """derivatives into x_dot (4,) and inj (4 + m,), whose rows 4: are f_hat'."""
    m = f_hat.shape[0]
    tau1, tau2 = u[0], u[1]
    for i in range(m):
        tau1 += N[0, i] * f_hat[i]
        tau2 += N[1, i] * f_hat[i]
    # the model's friction at the estimate's velocity, not at the measured one: near a
    # reversal the Coulomb term's sign is within the velocity noise, and at the measured
    # velocity it flips from sample to sample (up to 2c), which the estimate would read as a
    # fault (0.31 N m peaks with no fault, measured). Friction being monotone,
    # F(dq) - F(dq_hat) is a damping of the velocity error, not in the certificate (which
    # holds for the frictionless model, where this adds exactly 0.0): checked on the runs of
    # docs/real_arm.md, not certified.
    fm1, fm2 = friction_terms(p, x[2], x[3])
    fh1, fh2 = friction_terms(p, x_hat[2], x_hat[3])
    tau1 += fm1 - fh1
    tau2 += fm2 - fh2
    qdd1, qdd2 = forward_dynamics_scalar(p, x[0], x[1], x[2], x[3], tau1, tau2)
    for r in range(L_bar.shape[0]):
        inj[r] = 0.0
        for c in range(4):
            inj[r] += L_bar[r, c] * (x[c] - x_hat[c])
    x_dot[0], x_dot[1] = x_hat[2] + inj[0], x_hat[3] + inj[1]
    x_dot[2], x_dot[3] = qdd1 + inj[2], qdd2 + inj[3]


@register_jitable
def derivatives(p, L_bar, N, x_hat, f_hat, x, u):
    """(x_hat', f_hat') of (5') and (10') with the model terms at the measured state x (the
    model's friction F at the estimate's velocity dq_hat):
    x_hat' = [dq_hat; M(q)^-1 (u - C(q, dq) dq - g(q) - F(dq_hat) + N f_hat)] + L (x - x_hat),
    f_hat' = Gamma_a Ra (x - x_hat), the two gains being L_bar's rows."""
    x_dot, inj = np.empty(4), np.empty(L_bar.shape[0])
    derivatives_into(p, L_bar, N, x_hat, f_hat, x, u, x_dot, inj)
    return x_dot, inj[4:]


@register_jitable
def interval(p, L_bar, N, fmax, max_substep, input_step, x_hat, f_hat, dt, x0, u0, x1, u1):
    """(5') and (10') by forward Euler from the sample (x0, u0) to the sample (x1, u1) dt
    later, in n = ceil(dt / max_substep) equal substeps, the measured state from
    measured_profile, u0 applied for input_step and u1 after it, f_hat projected after each
    substep. Returns (x_hat, f_hat, saturated) at the later sample, non-finite if the
    integration blew up (the caller resets)."""
    n = max(1, math.ceil(dt / max_substep - 1e-9))
    h = dt / n
    profile, s = measured_profile(p, input_step, dt, x0, u0, x1, u1)
    xh, f = x_hat.copy(), f_hat.copy()
    x, x_dot, inj = np.empty(4), np.empty(4), np.empty(L_bar.shape[0])
    saturated = False
    for i in range(n):
        a = i * h
        measured_at_into(a, x0, profile, s, x)
        u = u0 if a < input_step - SWITCH_TOLERANCE else u1
        derivatives_into(p, L_bar, N, xh, f, x, u, x_dot, inj)
        for j in range(4):
            xh[j] = xh[j] + h * x_dot[j]
        for j in range(f.shape[0]):
            f[j] = f[j] + h * inj[4 + j]
        saturated = project_into(f, fmax)
    return xh, f, saturated


# CertifiedFaultObserver's state S (12,): has_x_hat, has_last, the last sample's t, x (4)
# and u (2), then the reset and gap counts and whether f_hat is saturated; beside it x_hat
# (4,), f_hat (m,) and residual (4,) = x - x_hat, all updated in place.
HAS_X_HAT, HAS_LAST, T_LAST, X_LAST, U_LAST, RESETS, GAPS, SATURATED = 0, 1, 2, 3, 7, 9, 10, 11


@register_jitable
def sample_update(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                  residual, t, x, u):
    """CertifiedFaultObserver.update on its state, for the sample (t, x, u): integrate from
    the last sample (interval); a gap (dt <= 0 or > max_step) re-anchors x_hat to x, a
    non-finite integration resets (x_hat = x, f_hat = 0), counted."""
    if S[HAS_X_HAT] == 0.0:
        x_hat[:] = x
        f_hat[:] = 0.0
        S[HAS_X_HAT], S[HAS_LAST] = 1.0, 0.0
    if S[HAS_LAST] != 0.0:
        dt = t - S[T_LAST]
        if dt <= 0.0 or dt > max_step:
            S[GAPS] += 1.0  # do not integrate across a gap: re-anchor to the measurement
            x_hat[:] = x
        else:
            xh, f, saturated = interval(p, L_bar, N, fmax, max_substep, input_step, x_hat,
                                        f_hat, dt, S[X_LAST:X_LAST + 4], S[U_LAST:U_LAST + 2],
                                        x, u)
            S[SATURATED] = 1.0 if saturated else 0.0
            if np.all(np.isfinite(xh)) and np.all(np.isfinite(f)):
                x_hat[:] = xh
                f_hat[:] = f
            else:
                S[RESETS] += 1.0
                x_hat[:] = x
                f_hat[:] = 0.0
    for j in range(4):
        residual[j] = x[j] - x_hat[j]
    S[HAS_LAST], S[T_LAST] = 1.0, t
    S[X_LAST:X_LAST + 4] = x
    S[U_LAST:U_LAST + 2] = u


def _build(source_key: int):
    """The cached kernel; `source_key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False, error_model='numpy')
    def interval_jit(p, L_bar, N, fmax, max_substep, input_step, x_hat, f_hat, dt, x0, u0,
                     x1, u1):
        """`interval`, compiled (cached on disk)."""
        source_key  # noqa: B018  (keys the cache on the arm's source)
        return interval(p, L_bar, N, fmax, max_substep, input_step, x_hat, f_hat, dt, x0,
                        u0, x1, u1)

    @njit(cache=True, fastmath=False, error_model='numpy')
    def sample_jit(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                   residual, t, x, u):
        """`sample_update`, compiled (cached on disk)."""
        source_key  # noqa: B018
        sample_update(p, L_bar, N, fmax, max_substep, input_step, max_step, S, x_hat, f_hat,
                      residual, t, x, u)

    return interval_jit, sample_jit


interval_jit, sample_jit = _build(SOURCE_KEY)
