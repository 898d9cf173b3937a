"""The findings on LMI (9) and the paper's gains (fault_observer.lmi docstring,
items 1-4), each checked numerically rather than taken on trust."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.lmi import (PAPER_L, PAPER_RA, LMIInputs, critical_gamma_a, cross_term,
                                conjugation_gap, dc_loop_gain, design, frozen_error_matrix,
                                lipschitz_excess, matching_residual, pi_matrix, slowest_mode,
                                state_matrices)
from manip_model import TwoLinkArm

ARM = TwoLinkArm()


def _n_of(q2):
    return np.vstack([np.zeros((2, 1)),
                      np.linalg.solve(ARM.mass_matrix([0.0, q2]), np.ones((2, 1)))])


@pytest.fixture(scope='module')
def inp():
    return LMIInputs.for_arm()


@pytest.fixture(scope='module')
def printed(inp):
    return design(inp)


@pytest.fixture(scope='module')
def derived():
    return design(LMIInputs.for_arm(cross_sign='derived'))


# -- 1. the sign of Pi12 ----------------------------------------------------------------------

def test_derived_sign_is_the_lyapunov_derivative(printed):
    """V' along e' = (A - LC)e - N df, df' = Ga Ra C e (df = f_hat - f) is the quadratic form
    with -P N + C'Ra'; the printed +P N misses it by 4 e'P N df."""
    rng = np.random.default_rng(1)
    P = printed.P
    for q2 in (-2.0, 0.3, 3.0):
        N = _n_of(q2)
        for _ in range(10):
            e, df = rng.normal(size=4), rng.normal(size=1)
            v_dot, form = cross_term(P, PAPER_L, PAPER_RA, N, e, df, gamma_a=1000.0)
            assert v_dot == pytest.approx(form, rel=1e-10, abs=1e-8)
            printed_form = form + 4.0 * float(e @ P @ N @ df)
            assert abs(printed_form - v_dot) > 1e-6 * abs(v_dot)


def test_the_two_signs_are_the_same_lmi_with_ra_negated(printed, derived, inp):
    # T Pi(+P N, Ra) T = Pi(-P N, -Ra) exactly, T = diag(I4, -1, I2): same eigenvalues
    assert conjugation_gap(printed.P, printed.P @ printed.L, printed.Ra, inp) == 0.0
    rng = np.random.default_rng(2)
    P = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    P = P @ P.T
    Y, Ra = rng.normal(size=(4, 2)), rng.normal(size=(1, 2))
    assert conjugation_gap(P, Y, Ra, inp) == 0.0
    from dataclasses import replace
    ev_p = np.linalg.eigvalsh(pi_matrix(P, Y, Ra, replace(inp, cross_sign='printed')))
    ev_d = np.linalg.eigvalsh(pi_matrix(P, Y, -Ra, replace(inp, cross_sign='derived')))
    assert np.allclose(ev_p, ev_d, atol=1e-10)
    # so the solver returns the same P, L and the negated Ra for the two signs
    assert np.allclose(derived.L, printed.L, rtol=1e-4, atol=1e-4)
    assert np.allclose(derived.Ra, -printed.Ra, rtol=1e-4, atol=1e-4)


# -- 2. what (9) certifies, and why not more ------------------------------------------------

def test_pi_bounds_an_l2_gain_not_the_convergence_of_f_hat(printed, inp):
    Pi = pi_matrix(printed.P, printed.P @ printed.L, printed.Ra, inp)
    pi22 = Pi[4, 4]
    assert pi22 == pytest.approx(2.0 / inp.mu - inp.rho * inp.Ma)  # -0.8
    lam_min = np.linalg.eigvalsh(-Pi).min()
    # Rayleigh: lambda_min(-Pi) <= -Pi22 = 0.8 < rho Ma = 1.2: the coefficient of |df|^2 in
    # V' <= -e'Mx e + rho Ma |df|^2 - lambda_min(-Pi) |Xi|^2 stays positive
    assert lam_min <= -pi22 + 1e-12
    assert -pi22 < inp.rho * inp.Ma


def test_matching_condition_has_no_solution(printed, inp):
    A, C = state_matrices()
    for q2 in np.linspace(-np.pi, np.pi, 13):
        assert np.all(C @ _n_of(q2) == 0.0)  # C N = 0: the fault is in the velocity rows
    res = matching_residual(printed.P, inp)
    assert res == pytest.approx(np.linalg.norm((printed.P @ inp.N_bar)[2:]), rel=1e-12)
    assert res > 1.0
    rng = np.random.default_rng(3)
    for _ in range(20):  # any P > 0: P_vv N_v != 0
        X = rng.normal(size=(4, 4))
        assert matching_residual(X @ X.T + 1e-3 * np.eye(4), inp) > 0.0


def test_dc_loop_gain_decides_which_sign_works(printed, derived):
    # frozen error dynamics need Ra L_v^-1 M^-1 N > 0 at every q2
    assert dc_loop_gain(PAPER_L, PAPER_RA).min() > 0.0
    assert dc_loop_gain(printed.L, printed.Ra).min() > 0.0
    assert dc_loop_gain(derived.L, derived.Ra).max() < 0.0
    assert slowest_mode(derived.L, derived.Ra, 100.0)[0] > 0.0      # the derived one diverges
    assert slowest_mode(printed.L, printed.Ra, 100.0)[0] < 0.0


# -- 3. the Lipschitz term -------------------------------------------------------------------

def test_2_gamma_p_is_not_a_lipschitz_bound(printed):
    P, gamma = printed.P, 0.5
    ratio, e = lipschitz_excess(P)
    c = np.linalg.cond(P)
    assert ratio == pytest.approx((1 + c) / (2 * np.sqrt(c)), rel=1e-6)  # Kantorovich
    assert ratio > 50.0                                                  # cond(P) ~ 1.8e4
    # an admissible nonlinearity (||phi|| <= gamma ||e||) that breaks 2 e'P phi <= 2 gamma e'Pe
    phi = gamma * np.linalg.norm(e) * (P @ e) / np.linalg.norm(P @ e)
    assert np.linalg.norm(phi) <= gamma * np.linalg.norm(e) * (1 + 1e-12)
    lhs = 2 * e @ P @ phi
    assert lhs > 50.0 * 2 * gamma * (e @ P @ e)
    # the sound bound holds
    assert lhs <= 2 * gamma * np.linalg.eigvalsh(P).max() * (e @ e) * (1 + 1e-12)


# -- 4. the critical Gamma_a of the paper's gains ---------------------------------------------

def test_paper_gains_have_a_critical_gamma_a():
    crit = critical_gamma_a()
    assert crit == pytest.approx(1435.36, rel=1e-4)
    assert slowest_mode(PAPER_L, PAPER_RA, 0.999 * crit)[0] < 0.0
    assert slowest_mode(PAPER_L, PAPER_RA, 1.001 * crit)[0] > 0.0
    slow, q2 = slowest_mode(PAPER_L, PAPER_RA, 1000.0)
    assert slow == pytest.approx(-1.4597, abs=1e-3) and abs(abs(q2) - np.pi) < 1e-9
    assert slowest_mode(PAPER_L, PAPER_RA, 3000.0)[0] == pytest.approx(4.047, abs=1e-2)
    # the worst q2 is on the grid (+-pi); a finer, shifted grid finds nothing slower
    fine = np.random.default_rng(4).uniform(-np.pi, np.pi, 400)
    assert slowest_mode(PAPER_L, PAPER_RA, 1000.0, q2=fine)[0] <= slow + 1e-9


def test_frozen_error_matrix_is_the_linear_error_dynamics():
    # (e, df) with df = f_hat - f: e' = (A - LC)e - N df, df' = Ga Ra C e
    M = frozen_error_matrix(PAPER_L, PAPER_RA, 1000.0, 0.4)
    A, C = state_matrices()
    assert np.allclose(M[:4, :4], A - PAPER_L @ C)
    assert np.allclose(M[:4, 4:], -_n_of(0.4))
    assert np.allclose(M[4:, :4], 1000.0 * PAPER_RA @ C) and M[4, 4] == 0.0
