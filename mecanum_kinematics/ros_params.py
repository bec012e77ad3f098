"""Declare a node's :class:`~mecanum_kinematics.params.ParamSpec` table on an rclpy node."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from mecanum_kinematics.errors import ParameterError
from mecanum_kinematics.params import NodeParams, ParamSpec, ParamValue, validate_value


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        description=spec.description + f" (allowed: {spec.range_text})",
        read_only=True,
        dynamic_typing=True,  # typing is checked by validate_value, with one message for all
    )
    finite_bounds = spec.min_value is not None and spec.max_value is not None
    if finite_bounds and isinstance(spec.default, float):
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=spec.min_value, to_value=spec.max_value, step=0.0)
        ]
    elif finite_bounds and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        descriptor.integer_range = [
            IntegerRange(
                from_value=int(spec.min_value or 0), to_value=int(spec.max_value or 0), step=1
            )
        ]
    return descriptor


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, ParamValue]:
    """Declare every parameter (read-only after start) and return the validated values.

    Raises:
        ParameterError: A value given at start-up is of the wrong type or out of range.
    """
    values: dict[str, ParamValue] = {}
    for spec in specs:
        try:
            parameter = node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        except ParameterException as err:
            msg = f"parameter '{spec.name}': {err}; allowed: {spec.range_text}"
            raise ParameterError(msg) from err
        # rclpy checks the range of floats and ints; validate_value also checks types, lists,
        # choices and non-finite values, with the same wording for every node.
        values[spec.name] = validate_value(spec, parameter.value)
    return values


_P = TypeVar("_P", bound=NodeParams)


def declare_node_params(node: Node, params_type: type[_P]) -> _P:
    """Declare a node's :class:`~mecanum_kinematics.params.NodeParams` and return its config.

    Raises:
        ParameterError: A value given at start-up is of the wrong type or out of range.
    """
    return params_type.from_values(declare_parameters(node, params_type.specs()))
