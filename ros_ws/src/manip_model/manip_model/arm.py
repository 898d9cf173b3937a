"""Rigid-body model of the planar two-link arm of section 5 of the paper.

Joint angles q [rad] are measured from the horizontal (q1) and relative to link 1 (q2); point
masses m1, m2 [kg] sit at the ends of links of lengths l1, l2 [m]; gravity g [m/s^2] acts along
-y. Torques are in N*m.

The paper prints the second row of C(q, qd) qd as m2 l1 l2 sin(q2) qd2^2; the physically
correct term (and the one for which Mdot - 2C is skew-symmetric) is m2 l1 l2 sin(q2) qd1^2,
which is what this module implements (DESIGN.md section 3).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .errors import NonFiniteError, ParameterError, ShapeError


def as_vector(value, n: int, name: str) -> np.ndarray:
    """Return `value` as a finite float vector of length n, or raise a typed error."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ShapeError(f'{name} must have shape ({n},), got {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f'{name} contains a non-finite value: {arr}')
    return arr


@dataclass(frozen=True)
class TwoLinkArm:
    """The arm of eq. (1) with the coefficient matrices of section 5.

    All methods take q, qd (shape (2,)) in rad and rad/s and return ndarrays.
    """

    l1: float = 1.0
    l2: float = 0.8
    m1: float = 1.0
    m2: float = 1.0
    g: float = 9.81

    n: ClassVar[int] = 2  # degrees of freedom

    def __post_init__(self) -> None:
        for name in ('l1', 'l2', 'm1', 'm2'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f'{name} must be finite and > 0, got {value}')
        if not (math.isfinite(self.g) and self.g >= 0.0):
            raise ParameterError(f'g must be finite and >= 0, got {self.g}')

    # -- coefficient matrices -------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg m^2], symmetric positive definite."""
        q = as_vector(q, 2, 'q')
        m11, m12, m22 = self._mass_terms(math.cos(q[1]))
        return np.array([[m11, m12], [m12, m22]])

    def mass_matrix_dot(self, q, qd) -> np.ndarray:
        """dM/dt along (q, qd) [kg m^2/s]."""
        q = as_vector(q, 2, 'q')
        qd = as_vector(qd, 2, 'qd')
        h = self.m2 * self.l1 * self.l2 * math.sin(q[1]) * qd[1]
        return np.array([[-2.0 * h, -h], [-h, 0.0]])

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, qd) from the Christoffel symbols, so that Mdot - 2C is skew-symmetric."""
        q = as_vector(q, 2, 'q')
        qd = as_vector(qd, 2, 'qd')
        h = self.m2 * self.l1 * self.l2 * math.sin(q[1])
        return np.array([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], 0.0]])

    def gravity(self, q) -> np.ndarray:
        """g(q) [N m], the gradient of the potential energy."""
        q = as_vector(q, 2, 'q')
        c1 = math.cos(q[0])
        c12 = math.cos(q[0] + q[1])
        return np.array([
            (self.m1 + self.m2) * self.l1 * self.g * c1 + self.m2 * self.l2 * self.g * c12,
            self.m2 * self.l2 * self.g * c12,
        ])

    # -- dynamics --------------------------------------------------------------------------
    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd [rad/s^2] solving M(q) qdd + C(q, qd) qd + g(q) = tau.

        tau is the total generalised torque [N m]: command plus fault plus disturbance.
        """
        q = as_vector(q, 2, 'q')
        qd = as_vector(qd, 2, 'qd')
        tau = as_vector(tau, 2, 'tau')
        a1, a2 = self.accel(q[0], q[1], qd[0], qd[1], tau[0], tau[1])
        return np.array([a1, a2])

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau [N m] = M(q) qdd + C(q, qd) qd + g(q)."""
        qdd = as_vector(qdd, 2, 'qdd')
        return (self.mass_matrix(q) @ qdd + self.coriolis_matrix(q, qd) @ np.asarray(qd, float)
                + self.gravity(q))

    def energy(self, q, qd) -> float:
        """Total mechanical energy [J]: kinetic 0.5 qd' M qd plus potential (zero at q1 = q1+q2 = 0)."""
        q = as_vector(q, 2, 'q')
        qd = as_vector(qd, 2, 'qd')
        kinetic = 0.5 * float(qd @ self.mass_matrix(q) @ qd)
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
        m11, m12, m22 = self._mass_terms(c)
        tr = m11 + m22
        det = m11 * m22 - m12 * m12
        disc = np.sqrt(np.maximum(tr * tr / 4.0 - det, 0.0))
        return float(np.min(tr / 2.0 - disc)), float(np.max(tr / 2.0 + disc))

    # -- scalar kernel ---------------------------------------------------------------------
    def _mass_terms(self, c2):
        m2l1l2 = self.m2 * self.l1 * self.l2
        m22 = self.m2 * self.l2 * self.l2
        m11 = (self.m1 + self.m2) * self.l1 * self.l1 + m22 + 2.0 * m2l1l2 * c2
        m12 = m22 + m2l1l2 * c2
        return m11, m12, m22

    def accel(self, q1: float, q2: float, qd1: float, qd2: float,
              tau1: float, tau2: float) -> tuple[float, float]:
        """Scalar forward dynamics, no validation: the inner loop of integrators and predictors."""
        s2 = math.sin(q2)
        c2 = math.cos(q2)
        m2l1l2 = self.m2 * self.l1 * self.l2
        m22 = self.m2 * self.l2 * self.l2
        m11 = (self.m1 + self.m2) * self.l1 * self.l1 + m22 + 2.0 * m2l1l2 * c2
        m12 = m22 + m2l1l2 * c2
        h = m2l1l2 * s2
        g12 = self.m2 * self.l2 * self.g * math.cos(q1 + q2)
        g1 = (self.m1 + self.m2) * self.l1 * self.g * math.cos(q1) + g12
        # rhs = tau - C qd - g
        r1 = tau1 + h * (2.0 * qd1 * qd2 + qd2 * qd2) - g1
        r2 = tau2 - h * qd1 * qd1 - g12
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det
