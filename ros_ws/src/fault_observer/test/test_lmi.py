"""LMI (9): certificates checked from eigenvalues, infeasibility refused, the paper's gains."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer.lmi import (PAPER_L, PAPER_RA, DesignError, LMIInputs, certificate,
                                design, find_p_for_gains, pi_matrix)


@pytest.fixture(scope='module')
def designed():
    return design(LMIInputs.for_arm())


def test_feasible_design_passes_its_certificate(designed):
    pi_eig, p_eig, poles = certificate(designed.P, designed.L, designed.Ra, designed.inputs)
    assert pi_eig.max() < -designed.inputs.epsilon * 0.999
    assert p_eig.min() >= 1.0 - 1e-6          # the normalisation P >= I
    assert np.all(poles.real < 0.0)           # A - L C Hurwitz
    # Y = P L is what the solver returned: Pi built from (P, P L, Ra) is the certified matrix
    Pi = pi_matrix(designed.P, designed.P @ designed.L, designed.Ra, designed.inputs)
    assert np.allclose(Pi, Pi.T)


def test_design_is_deterministic(designed):
    again = design(LMIInputs.for_arm())
    assert np.allclose(again.L, designed.L, rtol=1e-6, atol=1e-6)
    assert np.allclose(again.Ra, designed.Ra, rtol=1e-6, atol=1e-6)


def test_far_too_large_gamma_is_refused():
    with pytest.raises(DesignError):
        design(LMIInputs.for_arm(gamma=1e6))


def test_tampered_gains_fail_the_check(designed):
    # a P that certified L does not certify a destabilising gain
    inp = designed.inputs
    bad_L = -designed.L
    pi_eig, _, poles = certificate(designed.P, bad_L, designed.Ra, inp)
    assert pi_eig.max() > 0.0 and poles.real.max() > 0.0


def test_paper_gains_admit_a_p_under_our_assumptions():
    d = find_p_for_gains(PAPER_L, PAPER_RA, LMIInputs.for_arm())
    assert d.pi_eigenvalues.max() < -d.inputs.epsilon * 0.999 and d.p_eigenvalues.min() > 0


def test_cross_sign_changes_the_sign_of_ra():
    printed = design(LMIInputs.for_arm(cross_sign='printed'))
    derived = design(LMIInputs.for_arm(cross_sign='derived'))
    assert np.all(printed.Ra > 0) and derived.Ra[0, 1] < 0
