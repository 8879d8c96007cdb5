"""Declaring and validating node parameters with ranges and descriptions.

A node lists its parameters as :class:`ParamSpec` rows, declares them with
:func:`declare_parameters` and hands a ``build`` function that turns a complete set of values
into the core's frozen config (raising ``ValueError`` with a readable message when the set is
inconsistent, e.g. ``n_c > n_p``). :func:`declare_parameters` then rejects any live change
that ``build`` refuses, and calls ``apply`` with the new config when it is accepted.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from fpj_common.machine_profile import DEFAULT_MACHINE, MachineProfile, load_machine_profile

T = TypeVar("T")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type fixes the ROS type), description, range."""

    name: str
    default: Any
    description: str
    min: float | None = None
    max: float | None = None
    read_only: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ROS descriptor; rclpy enforces the range on every set."""
        desc = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.min is not None and self.max is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [
                    IntegerRange(from_value=int(self.min), to_value=int(self.max), step=1)
                ]
            elif isinstance(self.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(self.min), to_value=float(self.max))
                ]
        return desc


def declare_parameters(
    node: Node,
    specs: Sequence[ParamSpec],
    build: Callable[[dict[str, Any]], T],
    apply: Callable[[T], None],
) -> T:
    """Declare ``specs`` on ``node``, validate the start values and every live change.

    Args:
        node: the node.
        specs: the parameters.
        build: values by name -> config; raises ``ValueError`` when they are inconsistent.
        apply: takes an accepted config (called for live changes only).

    Returns:
        The config built from the start values.

    Raises:
        ValueError: the start values (defaults or a parameter file) are inconsistent.
    """
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            msg = f"parameter {spec.name}: {exc}"
            raise ValueError(msg) from None
        try:
            node.get_parameter(spec.name)
        except ParameterUninitializedException:
            # e.g. ``-p include:=[]``: an empty list on the command line has no type
            msg = (
                f"parameter {spec.name} needs a value like {spec.default!r} "
                "(an empty list [] has no type: give at least one element)"
            )
            raise ValueError(msg) from None
    names = [spec.name for spec in specs]

    def current() -> dict[str, Any]:
        return {name: node.get_parameter(name).value for name in names}

    config = build(current())

    def on_set(params: list[Parameter]) -> SetParametersResult:
        values = current()
        for param in params:
            if param.name in values:
                values[param.name] = param.value
        try:
            new_config = build(values)
        except ValueError as exc:
            node.get_logger().warning(f"rejected parameter change: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        apply(new_config)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return config


#: the machine profile parameter of every node that enforces the machine's limits (the
#: simulated machine, both MPC nodes): fixed for the node's life
MACHINE_PROFILE_PARAM = ParamSpec(
    "machine_profile",
    DEFAULT_MACHINE,
    "machine profile: a name (share/fpj_common/config/machines/<name>.yaml) or a YAML path; "
    "its limits bound the commands and the limit parameters",
    read_only=True,
)


def declare_machine_profile(node: Node) -> MachineProfile:
    """Declare :data:`MACHINE_PROFILE_PARAM` on ``node`` and load the profile it names.

    Raises:
        ValueError: the profile is unknown, unreadable or invalid (one line).
    """
    return declare_parameters(
        node,
        (MACHINE_PROFILE_PARAM,),
        lambda values: load_machine_profile(values[MACHINE_PROFILE_PARAM.name]),
        lambda profile: None,  # read-only: never changes
    )
