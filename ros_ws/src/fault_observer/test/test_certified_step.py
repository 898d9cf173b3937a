"""The compiled interval of the certified observer (fault_observer.certified_step) against
eqs. (5') and (10') written with the arm's matrices (manip_model.TwoLinkArm), and its
measured-state profile against the two samples it joins."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fault_observer.certified_observer import make_certified_observer
from fault_observer.certified_step import interval_jit, measured_at, measured_profile
from manip_model import TwoLinkArm
from manip_model.kernels import arm_params

ARM = TwoLinkArm()
P = arm_params(ARM)
GAINS = make_certified_observer()[0].gains
L_BAR = np.ascontiguousarray(GAINS.L_bar)
N = np.ones((2, 1))

angle = st.floats(-3.0, 3.0)
rate = st.floats(-5.0, 5.0)
torque = st.floats(-30.0, 30.0)
state = st.tuples(angle, angle, rate, rate).map(np.array)
effort = st.tuples(torque, torque).map(np.array)


@settings(max_examples=60, deadline=None)
@given(x=state, x_hat_off=st.tuples(*[st.floats(-0.1, 0.1)] * 4).map(np.array), u=effort,
       f=st.floats(-20.0, 20.0), h=st.floats(1e-4, 1e-3))
def test_one_substep_is_forward_euler_of_5_and_10(x, x_hat_off, u, f, h):
    # one substep (dt = max_substep) with the input switched from the start (input_step 0):
    # the substep reads the measured state at a = 0, which is x0 exactly
    x_hat, f_hat = x + x_hat_off, np.array([f])
    xh, fh, _ = interval_jit(P, L_BAR, N, 1e9, h, 0.0, x_hat, f_hat, h, x, u, x, u)
    q, dq = x[:2], x[2:]
    rhs = u - ARM.coriolis_matrix(q, dq) @ dq - ARM.gravity(q) + N @ f_hat
    qdd = np.linalg.solve(ARM.mass_matrix(q), rhs)
    inj = GAINS.L_bar @ (x - x_hat)
    expect_x = x_hat + h * (np.concatenate([x_hat[2:], qdd]) + inj[:4])
    expect_f = f_hat + h * inj[4:]
    np.testing.assert_allclose(xh, expect_x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fh, expect_f, rtol=1e-12, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(x0=state, x1=state, u0=effort, u1=effort, dt=st.floats(2e-3, 0.02),
       input_step=st.floats(0.0, 2e-3))
def test_the_measured_profile_joins_the_two_samples(x0, x1, u0, u1, dt, input_step):
    profile, s = measured_profile(P, input_step, dt, x0, u0, x1, u1)
    np.testing.assert_allclose(measured_at(0.0, x0, profile, s), x0, atol=1e-12)
    np.testing.assert_allclose(measured_at(dt, x0, profile, s), x1, atol=1e-9)
    # the velocity kinks at the switch by M(q0)^-1 (u1 - u0) over the rest of the interval
    if s < dt:
        jump = np.linalg.solve(ARM.mass_matrix(x0[:2]), u1 - u0)
        np.testing.assert_allclose(profile[1] - profile[0], jump, rtol=1e-9, atol=1e-9)


def test_the_projection_holds_the_estimate_within_fmax():
    x = np.array([0.3, -0.2, 0.5, 0.1])
    _, f, saturated = interval_jit(P, L_BAR, N, 2.0, 1e-3, 1e-3, x, np.array([1.9]), 5e-3,
                                   x, np.array([60.0, 60.0]), x, np.array([60.0, 60.0]))
    # x_hat = x, so only the model's mismatch drives f_hat: it must stop at fmax
    assert saturated and abs(f[0]) <= 2.0 + 1e-12
