"""Typed parameter declaration with descriptors (description, range, read_only), one at a time
or from a component's spec (ftc_common.paramspec)."""
from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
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


def declare_spec(node: Node, spec, apply: Callable[[str, Any], None] | None = None) -> dict:
    """Declare every parameter of `spec` (ftc_common.paramspec.Spec) on `node`, check the
    start-up values (ValueError with the reason), and keep run-time changes to the spec:
    a value the spec refuses is rejected with its reason; an accepted change of a live
    parameter is handed to `apply(name, value)` (the node passes it to its runtime).
    Returns {name: value}."""
    values = {}
    for p in spec:
        values[p.name] = declare(node, p.name, p.default, p.doc + (f' [{p.unit}]' if p.unit
                                                                    else ''),
                                 read_only=p.read_only, min_value=p.min, max_value=p.max,
                                 additional_constraints=(f'one of {p.choices}' if p.choices
                                                         else ''))
        reason = p.validate(values[p.name])
        if reason:
            raise ValueError(f'invalid {spec.node} parameter: {reason}')

    def on_set(params) -> SetParametersResult:
        for prm in params:
            if prm.name in spec:
                reason = spec[prm.name].validate(prm.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def post_set(params) -> None:
        for prm in params:
            if prm.name in spec and not spec[prm.name].read_only and apply is not None:
                apply(prm.name, prm.value)

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return values
