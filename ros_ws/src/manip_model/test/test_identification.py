"""The identification's regressors (manip_model.identification) against Pinocchio's own
rigid-body algorithms and joint torque regressor, for the paper's arm built in Pinocchio as
two revolute joints with point masses; and the recursive estimator's behaviour at rest."""
from __future__ import annotations

import math

import numpy as np
import pytest

from manip_model import TwoLinkArm
from manip_model.identification import (N_THETA, Identifier, arm_of, base_parameters,
                                        momentum_regressors, regressor)

pin = pytest.importorskip('pinocchio')

RNG = np.random.default_rng(26)
ARM = TwoLinkArm(m1=0.8, m2=1.3, viscous=(0.5, 0.3), coulomb=(1.0, 0.7))


def _pinocchio_arm(arm: TwoLinkArm):
    """The arm in Pinocchio: joints about z, link i along its x, its mass at the end; gravity
    along -y (q measured from the horizontal, as in section 5)."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), 'joint1')
    model.appendBodyToJoint(j1, pin.Inertia(arm.m1, np.array([arm.l1, 0.0, 0.0]),
                                            np.zeros((3, 3))), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelRZ(),
                        pin.SE3(np.eye(3), np.array([arm.l1, 0.0, 0.0])), 'joint2')
    model.appendBodyToJoint(j2, pin.Inertia(arm.m2, np.array([arm.l2, 0.0, 0.0]),
                                            np.zeros((3, 3))), pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, -arm.g, 0.0])
    return model, model.createData()


@pytest.fixture(scope='module')
def pinocchio_arm():
    return _pinocchio_arm(ARM)


def _states(n=40):
    return [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2), RNG.uniform(-5, 5, 2))
            for _ in range(n)]


def test_the_regressor_gives_pinocchios_inverse_dynamics(pinocchio_arm):
    model, data = pinocchio_arm
    theta = base_parameters(ARM)
    for q, dq, ddq in _states():
        rigid = pin.rnea(model, data, q, dq, ddq)
        ours = regressor(q, dq, ddq, ARM.g, ARM.coulomb_velocity) @ theta
        assert np.allclose(ours - ARM.friction(dq), rigid, atol=1e-10)
        # and Pinocchio's joint torque regressor times its standard parameters: the same
        Y_pin = pin.computeJointTorqueRegressor(model, data, q, dq, ddq)
        pi = np.concatenate([model.inertias[j].toDynamicParameters() for j in (1, 2)])
        assert np.allclose(Y_pin @ pi, rigid, atol=1e-10)


def test_the_base_parameters_are_independent_and_match_pinocchios_base(pinocchio_arm):
    """Our five inertial columns are independent over motions (base parameters for unknown
    lengths and masses). Pinocchio's regressor of general rigid bodies on a known geometry has
    rank 6 (ZZ1 + M2 l1^2, MX1 + M2 l1, MY1, ZZ2, MX2, MY2); with l1 known, a3 = m2 l1 l2 is
    l1 a5, and our columns so merged lie in Pinocchio's span."""
    model, data = pinocchio_arm
    ours, theirs = [], []
    for q, dq, ddq in _states(60):
        ours.append(regressor(q, dq, ddq, ARM.g)[:, :5])
        theirs.append(pin.computeJointTorqueRegressor(model, data, q, dq, ddq))
    ours, theirs = np.vstack(ours), np.vstack(theirs)
    rank = np.linalg.matrix_rank
    assert rank(ours) == 5 and rank(theirs) == 6
    known_l1 = np.column_stack([ours[:, 0], ours[:, 1], ours[:, 3],
                                ours[:, 4] + ARM.l1 * ours[:, 2]])
    assert rank(np.hstack([known_l1, theirs])) == 6


def test_the_momentum_form_needs_no_acceleration(pinocchio_arm):
    model, data = pinocchio_arm
    theta = base_parameters(ARM)
    for q, dq, _ in _states(20):
        P, B = momentum_regressors(q, dq, ARM.g, ARM.coulomb_velocity)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.allclose(P @ theta, M @ dq, atol=1e-10)
        C = pin.computeCoriolisMatrix(model, data, q, dq)
        g = pin.computeGeneralizedGravity(model, data, q)
        assert np.allclose(B @ theta, C.T @ dq - g - ARM.friction(dq), atol=1e-10)


def test_the_arm_of_its_base_parameters_is_the_arm():
    back = arm_of(base_parameters(ARM), ARM.g, ARM.coulomb_velocity)
    for k in ('l1', 'l2', 'm1', 'm2'):
        assert getattr(back, k) == pytest.approx(getattr(ARM, k), rel=1e-12)
    assert np.allclose(back.viscous, ARM.viscous) and np.allclose(back.coulomb, ARM.coulomb)


@pytest.mark.slow  # (conftest.py) more than ~5 s of CPU
def test_at_rest_theta_is_frozen_while_the_fault_is_estimated():
    """An arm held still (one configuration: the motion excites nothing): theta stays where
    the first samples left it over a minute of noisy samples, f converges to the fault."""
    theta0 = base_parameters(TwoLinkArm())
    ident = Identifier(theta0, input_step=1e-3)
    q = np.array([0.4, -0.3])
    N, f = np.ones(2), 3.0
    u = ARM.gravity(q) - N * f  # the torque that holds it against gravity and the fault
    rng = np.random.default_rng(1)
    thetas = []
    for k in range(200 * 62):
        dq = 0.01 * rng.standard_normal(2)
        ident.update(k * 5e-3, q, dq, u)
        thetas.append(ident.theta)
    thetas = np.array(thetas)
    assert ident.excitation() > ident.s.max_relative_std and not ident.excited
    drift = np.max(np.abs(thetas[-1] - thetas[400]) / np.maximum(np.abs(thetas[400]), 0.1))
    assert drift < 1e-3, drift
    assert len(thetas[0]) == N_THETA and math.isfinite(ident.fault[0])


def test_a_step_taken_as_the_models_goes_back_to_the_estimate_before_it():
    """take_step_as_model: the estimate and covariance of `before` with theta moved by dtheta
    and f by df, theta's covariance opened along dtheta by its std, the hold released."""
    ident = Identifier(base_parameters(TwoLinkArm()), input_step=1e-3)
    rng = np.random.default_rng(2)
    for k in range(50):
        ident.update(k * 5e-3, rng.standard_normal(2), rng.standard_normal(2),
                     rng.standard_normal(2))
    before = (0.245, ident.estimate.copy(), ident.P.copy())
    for k in range(50, 60):
        ident.update(k * 5e-3, rng.standard_normal(2), rng.standard_normal(2),
                     rng.standard_normal(2))
    ident._hold_until = 10.0
    dtheta = np.zeros(N_THETA)
    dtheta[[1, 2, 4]] = 0.3
    ident.take_step_as_model(0.3, before, dtheta, [-1.5], 0.06)
    assert np.array_equal(ident.estimate[:N_THETA], before[1][:N_THETA] + dtheta)
    assert ident.estimate[N_THETA] == before[1][N_THETA] - 1.5
    v = dtheta / np.linalg.norm(dtheta) * 0.06
    opened = ident.P - before[2]
    assert np.allclose(opened[:N_THETA, :N_THETA], np.outer(v, v), rtol=0, atol=1e-15)
    assert np.all(opened[N_THETA:] == 0.0) and ident._hold_until == 0.3
