"""Rigid-body model of the planar two-link arm of section 5 of the paper.

Joint angles q [rad] are measured from the horizontal (q1) and relative to link 1 (q2); point
masses m1, m2 [kg] sit at the ends of links of lengths l1, l2 [m]; gravity g [m/s^2] acts along
-y. Torques are in N*m. Joint velocity is dq [rad/s], acceleration ddq [rad/s^2].

Eq. (1), M(q) ddq + C(q, dq) dq + g(q) = tau, is written once, in the plain scalar functions
`mass_terms`, `coriolis_coefficient`, `gravity_terms`, `friction_terms`, `mass_solve_scalar`
and `forward_dynamics_scalar` (floats in, floats out, params p = TwoLinkArm.params).
TwoLinkArm's methods call them, and the compiled kernels (manip_model.kernels, and the
observers' in fault_observer) are compiled from them: change the equations here only.

The paper prints the second row of C(q, dq) dq as m2 l1 l2 sin(q2) dq2^2; the physically
correct term (and the one for which Mdot - 2C is skew-symmetric) is m2 l1 l2 sin(q2) dq1^2,
which is what this module implements (DESIGN.md section 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .errors import NonFiniteError, ParameterError, ShapeError


# |position| [rad], |velocity| [rad/s], |torque| [N m] beyond this are no measurement or
# estimate of an arm: inputs that large are refused as implausible, not computed with
PLAUSIBLE = 1e6


def as_vector(value, n: int, name: str) -> np.ndarray:
    """Return `value` as a finite float vector of length n, or raise a typed error."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f'{name} must have shape ({n},), got {arr.shape}')
    if not np.isfinite(arr).all():  # (the method: half the cost of np.all, on every input)
        raise NonFiniteError(f'{name} contains a non-finite value: {arr}')
    return arr


# -- eq. (1), scalar: the one implementation (also compiled by manip_model.kernels) ------------
# p = (l1, l2, m1, m2, g, b1, b2, c1, c2, v_s) (TwoLinkArm.params) as a tuple or a float64
# array. No validation: the inner loops.

def mass_terms(p, cos_q2):
    """(m11, m12, m22) of M(q) in eq. (1), section 5 [kg m^2]; cos_q2 a float or an ndarray."""
    l1, l2, m1, m2 = p[0], p[1], p[2], p[3]
    m2l1l2 = m2 * l1 * l2
    m22 = m2 * l2 * l2
    m11 = (m1 + m2) * l1 * l1 + m22 + 2.0 * m2l1l2 * cos_q2
    m12 = m22 + m2l1l2 * cos_q2
    return m11, m12, m22


def coriolis_coefficient(p, sin_q2):
    """h = m2 l1 l2 sin(q2) [kg m^2]: C(q, dq) of eq. (1) is [[-h dq2, -h (dq1 + dq2)],
    [h dq1, 0]] (section 5, row 2 corrected to dq1, DESIGN.md section 3)."""
    return p[3] * p[0] * p[1] * sin_q2


def gravity_terms(p, q1, q2):
    """(g1, g2) of g(q) in eq. (1), section 5 [N m]: the gradient of the potential energy."""
    l1, l2, m1, m2, g = p[0], p[1], p[2], p[3], p[4]
    g2 = m2 * l2 * g * math.cos(q1 + q2)
    g1 = (m1 + m2) * l1 * g * math.cos(q1) + g2
    return g1, g2


def mass_solve_scalar(p, cos_q2, r1, r2):
    """M(q)^-1 r [rad/s^2 per N m of r]: the 2x2 solve of eq. (1) (M from cos(q2))."""
    m11, m12, m22 = mass_terms(p, cos_q2)
    det = m11 * m22 - m12 * m12
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


def friction_terms(p, dq1, dq2):
    """(F1, F2) [N m]: the joint friction F(dq) = b dq + c tanh(dq / v_s), viscous b plus a
    smooth Coulomb term of level c (within 76 % of it from |dq| = v_s on), per joint; zero for
    the nominal model. p[5:10] = (b1, b2, c1, c2, v_s)."""
    return (p[5] * dq1 + p[7] * math.tanh(dq1 / p[9]),
            p[6] * dq2 + p[8] * math.tanh(dq2 / p[9]))


def forward_dynamics_scalar(p, q1, q2, dq1, dq2, tau1, tau2):
    """(ddq1, ddq2) [rad/s^2] solving eq. (1) with joint friction,
    M(q) ddq + C(q, dq) dq + g(q) + F(dq) = tau (F = 0 in the paper's arm)."""
    h = coriolis_coefficient(p, math.sin(q2))
    g1, g2 = gravity_terms(p, q1, q2)
    fr1, fr2 = friction_terms(p, dq1, dq2)
    # rhs = tau - C dq - g - F (F = 0.0 leaves every bit of the frictionless rhs)
    r1 = tau1 + h * (2.0 * dq1 * dq2 + dq2 * dq2) - g1 - fr1
    r2 = tau2 - h * dq1 * dq1 - g2 - fr2
    return mass_solve_scalar(p, math.cos(q2), r1, r2)


@dataclass(frozen=True)
class TwoLinkArm:
    """The arm of eq. (1) with the coefficient matrices of section 5.

    The matrix methods take q, dq (shape (2,)) in rad and rad/s, validate them and return
    ndarrays; `params` is the p tuple of the scalar functions above. Joint friction
    (`friction_terms`: viscous [N m s/rad] per joint, Coulomb level [N m] per joint, smoothed
    over coulomb_velocity [rad/s]) is the real arm's; the paper's arm and every model the
    controller and the observer hold have none.
    """

    l1: float = 1.0
    l2: float = 0.8
    m1: float = 1.0
    m2: float = 1.0
    g: float = 9.81
    viscous: tuple[float, float] = (0.0, 0.0)
    coulomb: tuple[float, float] = (0.0, 0.0)
    coulomb_velocity: float = 0.01

    n: ClassVar[int] = 2  # degrees of freedom

    def __post_init__(self) -> None:
        for name in ('l1', 'l2', 'm1', 'm2'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f'{name} must be finite and > 0, got {value}')
        if not (math.isfinite(self.g) and self.g >= 0.0):
            raise ParameterError(f'g must be finite and >= 0, got {self.g}')
        for name in ('viscous', 'coulomb'):
            value = tuple(float(v) for v in getattr(self, name))
            if len(value) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in value):
                raise ParameterError(f'{name} friction must be two finite values >= 0, got '
                                     f'{getattr(self, name)}')
            object.__setattr__(self, name, value)  # hashable, whatever sequence was given
        if not (math.isfinite(self.coulomb_velocity) and self.coulomb_velocity > 0.0):
            raise ParameterError(f'coulomb_velocity must be finite and > 0, got '
                                 f'{self.coulomb_velocity}')

    @property
    def params(self) -> tuple[float, ...]:
        """(l1, l2, m1, m2, g, b1, b2, c1, c2, v_s), the p of the scalar functions and of the
        compiled kernels."""
        return (self.l1, self.l2, self.m1, self.m2, self.g, *self.viscous, *self.coulomb,
                self.coulomb_velocity)

    @property
    def has_friction(self) -> bool:
        return any(self.viscous) or any(self.coulomb)

    def friction(self, dq) -> np.ndarray:
        """F(dq) [N m], the joint friction (friction_terms)."""
        dq = as_vector(dq, 2, 'dq')
        return np.array(friction_terms(self.params, dq[0], dq[1]))

    # -- coefficient matrices -------------------------------------------------------------
    def mass_terms(self, cos_q2):
        """(m11, m12, m22) of M(q) [kg m^2] from cos(q2), a float or an ndarray (no checks)."""
        return mass_terms(self.params, cos_q2)

    def mass_matrix_from_cos(self, cos_q2) -> np.ndarray:
        """M(q) [kg m^2] from cos(q2) (no checks): for callers that hold the cosine already."""
        m11, m12, m22 = mass_terms(self.params, cos_q2)
        return np.array([[m11, m12], [m12, m22]])

    def coriolis_matrix_from_sin(self, sin_q2, dq) -> np.ndarray:
        """C(q, dq) from sin(q2) and dq (no checks); see `coriolis_matrix`."""
        h = coriolis_coefficient(self.params, sin_q2)
        return np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg m^2], symmetric positive definite."""
        q = as_vector(q, 2, 'q')
        return self.mass_matrix_from_cos(math.cos(q[1]))

    def mass_matrix_dot(self, q, dq) -> np.ndarray:
        """dM/dt along (q, dq) [kg m^2/s]."""
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        h = coriolis_coefficient(self.params, math.sin(q[1])) * dq[1]
        return np.array([[-2.0 * h, -h], [-h, 0.0]])

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """C(q, dq) from the Christoffel symbols, so that Mdot - 2C is skew-symmetric."""
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        return self.coriolis_matrix_from_sin(math.sin(q[1]), dq)

    def gravity(self, q) -> np.ndarray:
        """g(q) [N m], the gradient of the potential energy."""
        q = as_vector(q, 2, 'q')
        return np.array(gravity_terms(self.params, q[0], q[1]))

    # -- dynamics --------------------------------------------------------------------------
    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """ddq [rad/s^2] solving eq. (1), M(q) ddq + C(q, dq) dq + g(q) = tau.

        tau is the total generalised torque [N m]: command plus fault plus disturbance.
        """
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        tau = as_vector(tau, 2, 'tau')
        return np.array(forward_dynamics_scalar(self.params, q[0], q[1], dq[0], dq[1],
                                                tau[0], tau[1]))

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """tau [N m] = M(q) ddq + C(q, dq) dq + g(q) + F(dq), eq. (1) with friction."""
        ddq = as_vector(ddq, 2, 'ddq')
        return (self.mass_matrix(q) @ ddq + self.coriolis_matrix(q, dq) @ np.asarray(dq, float)
                + self.gravity(q) + self.friction(dq))

    def energy(self, q, dq) -> float:
        """Total mechanical energy [J]: kinetic 0.5 dq' M dq plus potential (zero at
        q1 = q1 + q2 = 0)."""
        q = as_vector(q, 2, 'q')
        dq = as_vector(dq, 2, 'dq')
        kinetic = 0.5 * float(dq @ self.mass_matrix(q) @ dq)
        potential = self.g * ((self.m1 + self.m2) * self.l1 * math.sin(q[0])
                              + self.m2 * self.l2 * math.sin(q[0] + q[1]))
        return kinetic + potential

    def inertia_bounds(self) -> tuple[float, float]:
        """(m_lo, m_hi) of Property 2.1: m_lo |k|^2 <= k' M(q) k <= m_hi |k|^2 for every q.

        The eigenvalues of M depend on q2 only, through cos(q2) in [-1, 1]; the extremes over
        that interval bound them (the eigenvalues are continuous and the interval is sampled
        densely; the bound is checked, not assumed, by the tests).
        """
        c = np.linspace(-1.0, 1.0, 2001)
        m11, m12, m22 = mass_terms(self.params, c)
        tr = m11 + m22
        det = m11 * m22 - m12 * m12
        disc = np.sqrt(np.maximum(tr * tr / 4.0 - det, 0.0))
        return float(np.min(tr / 2.0 - disc)), float(np.max(tr / 2.0 + disc))

    def accel(self, q1: float, q2: float, dq1: float, dq2: float,
              tau1: float, tau2: float) -> tuple[float, float]:
        """forward_dynamics_scalar with this arm's params: floats in, (ddq1, ddq2) out."""
        return forward_dynamics_scalar(self.params, q1, q2, dq1, dq2, tau1, tau2)
