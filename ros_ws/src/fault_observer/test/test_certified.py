"""The certified design (fault_observer.certified): the certificate rebuilt from eigenvalues
at the vertices and off the design grid, along a q2 that varies every substep, the discrete
eigenvalues at 200 Hz, the admissible Gamma_a range, and refusal of gains that break it."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fault_observer.certified import (CertificateError, CertifiedGains, CertifiedSpec,
                                      certify_gains, check_certificate, check_vertices,
                                      closed_loop, design_certified, fault_input,
                                      gamma_a_range, q2_vertices)
from fault_observer.lmi import DesignError
from manip_model import ParameterError, TwoLinkArm

ARM = TwoLinkArm()
N = np.ones((2, 1))


@pytest.fixture(scope='module')
def d():
    return design_certified()


def test_design_certifies_the_requested_decay_rate(d):
    c, spec = d.certificate, d.spec
    assert c.alpha == spec.alpha >= 5.0                   # goal 5 1/s (needed: 2 1/s)
    assert np.linalg.eigvalsh(c.P).min() >= 1.0 - 1e-6    # normalisation P >= I
    chk = check_vertices(d.gains, c.P, c.alpha, c.vertices, spec.substep, spec.bandwidth)
    assert chk.ok, chk.reason
    assert chk.decay_rate.min() >= c.alpha and chk.sampled_rate.min() >= c.alpha
    assert chk.p_norm.max() <= spec.bandwidth
    # a step is certified to be within 1 % after ln(100 kappa) / alpha <= 0.3 s
    assert 1.0 <= c.kappa and c.settle_1pct <= 0.3
    assert c.l2_gain is not None and 0.0 < c.l2_gain < 0.1


def test_vertices_enclose_b_of_q2_for_every_q2():
    verts, grid = q2_vertices(ARM, N)
    poly = verts[:, :, 0]
    # convex polygon (counter-clockwise): every B(q2) on the left of every edge
    edges = np.roll(poly, -1, axis=0) - poly
    for q2 in np.linspace(-math.pi, math.pi, 5001):
        b = fault_input(ARM, N, q2)[:, 0]
        cross = edges[:, 0] * (b[1] - poly[:, 1]) - edges[:, 1] * (b[0] - poly[:, 0])
        assert np.all(cross >= -1e-12), q2
    # the deviation estimate on the sub-grid is converged (the 10 % inflation is headroom)
    fine, _ = q2_vertices(ARM, N, dense=2048, inflate=1.0)
    coarse, _ = q2_vertices(ARM, N, dense=64, inflate=1.0)
    assert np.max(np.abs(np.sort(fine.ravel()) - np.sort(coarse.ravel()))) < 1e-4


def test_certificate_holds_off_the_design_grid(d):
    c, spec = d.certificate, d.spec
    rng = np.random.default_rng(11)
    grid = np.linspace(-math.pi, math.pi, spec.segments + 1)
    q2 = np.concatenate([rng.uniform(-math.pi, math.pi, 1500),
                         0.5 * (grid[:-1] + grid[1:]), [0.0, math.pi, -math.pi]])
    chk = check_certificate(d.gains, c.P, c.alpha, q2, ARM, N, spec.substep, spec.bandwidth)
    assert chk.ok, chk.reason
    m = chk.margins()
    assert m['decay'] > 0 and m['sampled'] > 0 and m['frozen_poles'] > 0
    assert m['radius'] > 0 and m['bandwidth'] > 0


def test_lyapunov_decrease_with_q2_changing_every_substep(d):
    """One P for all q2: V_{i+1} <= rho^2 V_i along the Euler recursion of the observer's
    error even when q2 jumps arbitrarily between substeps (no frozen-q2 argument)."""
    c, h = d.certificate, d.spec.substep
    rng = np.random.default_rng(12)
    xi = rng.normal(size=5)
    V = xi @ c.P @ xi
    for q2 in rng.uniform(-math.pi, math.pi, 3000):
        xi = xi + h * closed_loop(d.gains, fault_input(ARM, N, q2)) @ xi
        V_next = xi @ c.P @ xi
        assert V_next <= c.rho ** 2 * V * (1 + 1e-9)
        V = V_next
        xi /= math.sqrt(V)   # renormalise (linear), keep the ratio test meaningful
        V = 1.0


def test_discrete_eigenvalues_at_200_hz(d):
    """Five 1 ms Euler substeps per 5 ms sample: the sample-to-sample error map, q2 frozen."""
    h, rho = d.spec.substep, d.certificate.rho
    for q2 in np.linspace(-math.pi, math.pi, 73):
        Phi = np.eye(5) + h * closed_loop(d.gains, fault_input(ARM, N, q2))
        radius = np.abs(np.linalg.eigvals(np.linalg.matrix_power(Phi, 5))).max()
        assert radius <= rho ** 5
        assert radius < 0.8       # about exp(-50 x 5 ms): the frozen poles are faster


def test_gains_that_break_the_certificate_are_refused(d):
    a, h = d.spec.alpha, d.spec.substep
    with pytest.raises(CertificateError, match='Euler spectral radius'):
        certify_gains(d.gains.scaled(10.0), a, substep=h)
    with pytest.raises(CertificateError, match='frozen-q2 pole'):
        certify_gains(d.gains.scaled(0.2), a, substep=h)
    with pytest.raises(CertificateError, match='frozen-q2 pole'):
        certify_gains(CertifiedGains(L=-d.gains.L, Ra=d.gains.Ra), a, substep=h)
    # the design's own P does not certify scaled gains: the check says where
    chk = check_certificate(d.gains.scaled(3.0), d.certificate.P, a, [0.0, 1.0], substep=h)
    assert not chk.ok and 'not certified' in chk.reason
    with pytest.raises(CertificateError):
        chk.require()


@pytest.mark.slow
def test_largest_admissible_gamma_a(d):
    # 8 bisections of each half, [1/30, 1] and [1, 30] in log, leave each bound on the
    # certified side within 1.34 % of the LMI's limit: 1.05x the upper one is past it. The
    # certified range inside the frozen one is then checked to that 1.34 %
    rng = gamma_a_range(d, iters=8)
    lo, hi = rng['certified']
    f_lo, f_hi = rng['frozen']
    assert lo < 1.0 < hi and f_lo <= lo * (1 + 1e-3) and hi <= f_hi * (1 + 1e-3)
    a, h = d.spec.alpha, d.spec.substep
    cert = certify_gains(d.gains.scaled(0.98 * hi), a, substep=h)
    assert cert.alpha == a
    with pytest.raises(CertificateError, match='no common P'):
        certify_gains(d.gains.scaled(1.05 * hi), a, substep=h)


def test_specs_that_cannot_be_met_are_refused():
    with pytest.raises(DesignError, match='infeasible'):
        design_certified(spec=CertifiedSpec(alpha=300.0, bandwidth=400.0))
    with pytest.raises(ParameterError):
        CertifiedSpec(alpha=5.0, bandwidth=4.0)
    with pytest.raises(ParameterError):
        CertifiedSpec(alpha=-1.0)
    with pytest.raises(ParameterError):
        CertifiedGains(L=np.eye(4)[:, :2], Ra=np.zeros((1, 4)))
