"""Properties of the arm model: Property 2.1 and 2.2 of the paper, energy, consistency."""
from __future__ import annotations

import numpy as np
import pytest

from manip_model import (NonFiniteError, ParameterError, ShapeError, SinusoidalTrajectory,
                         TwoLinkArm, rk4_step)

ARM = TwoLinkArm()
RNG = np.random.default_rng(20261212)
STATES = [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-5.0, 5.0, 2)) for _ in range(200)]


@pytest.mark.parametrize('q,dq', STATES[:50])
def test_mdot_minus_2c_is_skew_symmetric(q, dq):
    S = ARM.mass_matrix_dot(q, dq) - 2.0 * ARM.coriolis_matrix(q, dq)
    assert np.allclose(S, -S.T, atol=1e-12)
    kappa = RNG.normal(size=2)
    assert abs(kappa @ S @ kappa) < 1e-10


@pytest.mark.parametrize('q,dq', STATES[:50])
def test_mass_matrix_dot_matches_finite_difference(q, dq):
    eps = 1e-6
    fd = (ARM.mass_matrix(q + eps * dq) - ARM.mass_matrix(q - eps * dq)) / (2 * eps)
    assert np.allclose(ARM.mass_matrix_dot(q, dq), fd, atol=1e-6)


@pytest.mark.parametrize('q,dq', STATES[:50])
def test_coriolis_torque_matches_lagrangian(q, dq):
    # Independent of C: C dq = Mdot dq - 0.5 grad_q (dq' M(q) dq), by finite differences.
    eps = 1e-6
    grad = np.array([
        (dq @ ARM.mass_matrix(q + eps * e) @ dq - dq @ ARM.mass_matrix(q - eps * e) @ dq)
        / (2 * eps) for e in np.eye(2)
    ])
    expected = ARM.mass_matrix_dot(q, dq) @ dq - 0.5 * grad
    assert np.allclose(ARM.coriolis_matrix(q, dq) @ dq, expected, atol=1e-6)
    # and the corrected second row of section 5: m2 l1 l2 sin(q2) dq1^2
    h = ARM.m2 * ARM.l1 * ARM.l2 * np.sin(q[1])
    assert np.isclose((ARM.coriolis_matrix(q, dq) @ dq)[1], h * dq[0] ** 2)


@pytest.mark.parametrize('q,dq', STATES[:50])
def test_gravity_is_gradient_of_potential(q, dq):
    eps = 1e-6
    zero = np.zeros(2)
    grad = np.array([(ARM.energy(q + eps * e, zero) - ARM.energy(q - eps * e, zero)) / (2 * eps)
                     for e in np.eye(2)])
    assert np.allclose(ARM.gravity(q), grad, atol=1e-6)


def test_mass_matrix_spd_within_property_2_1_bounds():
    m_lo, m_hi = ARM.inertia_bounds()
    assert 0.0 < m_lo < m_hi
    for q, _ in STATES:
        M = ARM.mass_matrix(q)
        assert np.allclose(M, M.T)
        eig = np.linalg.eigvalsh(M)
        assert eig.min() >= m_lo - 1e-9 and eig.max() <= m_hi + 1e-9


@pytest.mark.parametrize('q,dq', STATES[:50])
def test_forward_and_inverse_dynamics_agree(q, dq):
    tau = RNG.normal(scale=20.0, size=2)
    ddq = ARM.forward_dynamics(q, dq, tau)
    assert np.allclose(ARM.inverse_dynamics(q, dq, ddq), tau, atol=1e-9)


def _free_motion(t, x):
    return np.concatenate([x[2:], ARM.forward_dynamics(x[:2], x[2:], np.zeros(2))])


def test_energy_conserved_without_torque_rk4_1ms_10s():
    x = np.array([0.3, -0.7, 1.0, -0.5])
    e0 = ARM.energy(x[:2], x[2:])
    h = 1e-3
    worst = 0.0
    for k in range(10_000):
        x = rk4_step(_free_motion, k * h, x, h)
        worst = max(worst, abs(ARM.energy(x[:2], x[2:]) - e0))
    assert worst / abs(e0) < 1e-6


def test_printed_coriolis_row_does_not_conserve_energy():
    # The misprint of section 5 (dq2^2 in row 2) is distinguishable: with it, energy drifts.
    def printed(t, x):
        q, dq = x[:2], x[2:]
        h = ARM.m2 * ARM.l1 * ARM.l2 * np.sin(q[1])
        c_dq = np.array([-2 * h * dq[0] * dq[1] - h * dq[1] ** 2, h * dq[1] ** 2])
        ddq = np.linalg.solve(ARM.mass_matrix(q), -c_dq - ARM.gravity(q))
        return np.concatenate([dq, ddq])
    x = np.array([0.3, -0.7, 1.0, -0.5])
    e0 = ARM.energy(x[:2], x[2:])
    for k in range(2000):
        x = rk4_step(printed, k * 1e-3, x, 1e-3)
    assert abs(ARM.energy(x[:2], x[2:]) - e0) / abs(e0) > 1e-4


def test_power_balance_with_torque():
    # dE/dt = dq' tau for the rigid body (no dissipation).
    q, dq = np.array([0.4, 1.1]), np.array([0.7, -1.3])
    tau = np.array([5.0, -3.0])
    ddq = ARM.forward_dynamics(q, dq, tau)
    eps = 1e-6
    e_plus = ARM.energy(q + eps * dq, dq + eps * ddq)
    e_minus = ARM.energy(q - eps * dq, dq - eps * ddq)
    assert np.isclose((e_plus - e_minus) / (2 * eps), dq @ tau, rtol=1e-6)


def test_bad_shapes_and_values_raise_typed_errors():
    with pytest.raises(ShapeError):
        ARM.mass_matrix(np.zeros(3))
    with pytest.raises(NonFiniteError):
        ARM.forward_dynamics([0.0, np.nan], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ParameterError):
        TwoLinkArm(l1=-1.0)
    with pytest.raises(ParameterError):
        TwoLinkArm(m2=0.0)


def test_trajectory_derivatives_match_finite_differences():
    traj = SinusoidalTrajectory()
    for t in np.linspace(0.0, 100.0, 37):
        q_des, dq_des, ddq_des = traj.sample(t)
        eps = 1e-5
        plus, minus = traj.sample(t + eps), traj.sample(t - eps)
        assert np.allclose((plus[0] - minus[0]) / (2 * eps), dq_des, atol=1e-6)
        assert np.allclose((plus[1] - minus[1]) / (2 * eps), ddq_des, atol=1e-6)
    assert np.allclose(traj.sample(np.pi / 0.6)[0][0], 5.4)


FRICTION_ARM = TwoLinkArm(viscous=(0.5, 0.3), coulomb=(1.0, 0.8), coulomb_velocity=0.05)


@pytest.mark.parametrize('q,dq', STATES[50:80])
def test_friction_dissipates_power_balance(q, dq):
    # dE/dt = dq' tau - dq' F(dq), and dq' F(dq) >= 0: friction only takes energy out
    tau = RNG.normal(scale=20.0, size=2)
    arm = FRICTION_ARM
    ddq = arm.forward_dynamics(q, dq, tau)
    eps = 1e-6
    de = (arm.energy(q + eps * dq, dq + eps * ddq) - arm.energy(q - eps * dq, dq - eps * ddq)
          ) / (2 * eps)
    F = arm.friction(dq)
    assert np.isclose(de, dq @ tau - dq @ F, rtol=1e-6, atol=1e-6)
    assert np.all(dq * F >= 0.0)
    # and the inverse dynamics hold it: M ddq + C dq + g + F = tau
    assert np.allclose(arm.inverse_dynamics(q, dq, ddq), tau, atol=1e-9)


def test_friction_is_viscous_plus_smooth_coulomb():
    arm = FRICTION_ARM
    fast = arm.friction([10.0, -10.0])  # |dq| >> v_s: tanh at its level
    assert np.allclose(fast, [0.5 * 10 + 1.0, -(0.3 * 10 + 0.8)], rtol=1e-12)
    assert np.array_equal(arm.friction([0.0, 0.0]), [0.0, 0.0])  # smooth through zero
    slow = arm.friction([1e-4, 1e-4])
    assert np.allclose(slow, [(0.5 + 1.0 / 0.05) * 1e-4, (0.3 + 0.8 / 0.05) * 1e-4], rtol=1e-5)


def test_no_friction_leaves_every_bit_of_the_papers_arm():
    # the nominal model's F = 0.0 must not change a bit of eq. (1): the frictionless rhs,
    # written out here, solved by the same 2x2 solve, gives the same floats
    import math

    from manip_model.arm import coriolis_coefficient, gravity_terms, mass_solve_scalar
    p = ARM.params
    for q, dq in STATES[:50]:
        tau = RNG.normal(scale=20.0, size=2)
        h = coriolis_coefficient(p, math.sin(q[1]))
        g1, g2 = gravity_terms(p, q[0], q[1])
        r1 = tau[0] + h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]) - g1
        r2 = tau[1] - h * dq[0] * dq[0] - g2
        assert ARM.accel(*q, *dq, *tau) == mass_solve_scalar(p, math.cos(q[1]), r1, r2)
    assert not ARM.has_friction and FRICTION_ARM.has_friction


@pytest.mark.parametrize('kwargs', [{'viscous': (-0.1, 0.0)}, {'coulomb': (0.0, np.inf)},
                                    {'viscous': (0.1,)}, {'coulomb_velocity': 0.0}])
def test_bad_friction_is_refused(kwargs):
    with pytest.raises(ParameterError):
        TwoLinkArm(**kwargs)
