"""Typed parameter declaration with descriptors (description, range, read_only)."""
from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node


def declare(node: Node, name: str, default: Any, description: str, *, read_only: bool = False,
            min_value: float | int | None = None, max_value: float | int | None = None,
            additional_constraints: str = '') -> Any:
    """Declare `name` with a typed default and a descriptor; return its current value.

    A range is given when both bounds are: a float default gets a FloatingPointRange, an int
    default an IntegerRange (rcl then rejects out-of-range values itself with the reason).
    """
    desc = ParameterDescriptor(description=description, read_only=read_only,
                               additional_constraints=additional_constraints)
    if min_value is not None and max_value is not None:
        if isinstance(default, bool):
            raise TypeError(f'{name}: a bool parameter takes no range')
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(min_value), to_value=int(max_value),
                                               step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(min_value), to_value=float(max_value), step=0.0)]
    return node.declare_parameter(name, default, desc).value
