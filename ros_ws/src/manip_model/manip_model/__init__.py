"""ROS-free model of the paper's two-link manipulator: dynamics, integrator, trajectory."""
from __future__ import annotations

from .arm import TwoLinkArm, as_vector
from .errors import ModelError, NonFiniteError, ParameterError, ShapeError
from .integrators import rk4_arm_step, rk4_integrate, rk4_step
from .trajectory import SinusoidalTrajectory

__all__ = [
    'ModelError', 'NonFiniteError', 'ParameterError', 'ShapeError', 'SinusoidalTrajectory',
    'TwoLinkArm', 'as_vector', 'rk4_arm_step', 'rk4_integrate', 'rk4_step',
]
