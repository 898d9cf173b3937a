"""ROS-free model of the paper's two-link manipulator: dynamics, integrator, trajectory."""
from __future__ import annotations

from .arm import (PLAUSIBLE, TwoLinkArm, as_vector, coriolis_coefficient, forward_dynamics_scalar,
                  gravity_terms, mass_terms)
from .errors import ModelError, NonFiniteError, ParameterError, ShapeError
from .integrators import rk4_arm_step, rk4_arm_step_scalar, rk4_integrate, rk4_step
from .trajectory import RejoinedTrajectory, SinusoidalTrajectory

__all__ = [
    'PLAUSIBLE', 'ModelError', 'NonFiniteError', 'ParameterError', 'ShapeError',
    'RejoinedTrajectory', 'SinusoidalTrajectory',
    'TwoLinkArm', 'as_vector', 'coriolis_coefficient', 'forward_dynamics_scalar',
    'gravity_terms', 'mass_terms', 'rk4_arm_step', 'rk4_arm_step_scalar', 'rk4_integrate',
    'rk4_step',
]
