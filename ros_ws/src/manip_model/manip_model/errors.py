"""Typed errors shared by the math modules of the workspace."""
from __future__ import annotations


class ModelError(ValueError):
    """Base class for invalid input to a model or control-law function."""


class ShapeError(ModelError):
    """An array argument has the wrong shape."""


class ParameterError(ModelError):
    """A physical or tuning parameter is out of its valid range."""


class NonFiniteError(ModelError):
    """An input contains NaN or infinity."""
