"""Declare node parameters from one spec table: descriptor, range, validation on set.

Every parameter of the stack is declared through `declare(node, specs)`, so each has a
description with its unit, a range (numbers) or a set of choices (strings) that
`ros2 param describe` shows, and is checked both at start-up (values from the YAML
files in config/) and on every later `ros2 param set`, which is refused with a reason.
"""
from dataclasses import dataclass
import math
import sys
from typing import Any, Callable, Dict, Optional, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type fixes the parameter type), meaning and limits."""

    name: str
    default: Any
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    choices: Optional[Sequence[str]] = None
    read_only: bool = False
    #: Whether a change after start-up takes effect; dynamic=False parameters are read once.
    dynamic: bool = True

    def allowed(self) -> str:
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.lo is not None or self.hi is not None:
            lo = '-inf' if self.lo is None else f'{self.lo:g}'
            hi = 'inf' if self.hi is None else f'{self.hi:g}'
            return f'[{lo}, {hi}]'
        return 'any value of its type'

    def check(self, value: Any) -> Optional[str]:
        """Return None if `value` is acceptable, else the reason it is not."""
        if self.choices is not None:
            if value not in self.choices:
                return f"parameter '{self.name}' = {value!r}: allowed {self.allowed()}"
            return None
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not math.isfinite(float(v)):
                return f"parameter '{self.name}' = {v!r} is not finite: allowed {self.allowed()}"
            if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                return f"parameter '{self.name}' = {v!r} is out of range: allowed {self.allowed()}"
        return None

    def descriptor(self) -> ParameterDescriptor:
        # Start-up-only parameters are not marked read_only: rclpy's refusal would not say why;
        # the on-set check refuses them with "read at start-up only" instead.
        d = ParameterDescriptor(name=self.name, read_only=self.read_only,
                                description=self.description
                                + ('' if self.dynamic else ' (read at start-up)'))
        d.additional_constraints = f'allowed: {self.allowed()}'
        scalar = self.default
        if isinstance(scalar, bool) or self.lo is None or self.hi is None:
            return d
        if isinstance(scalar, int):
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=0)]
        elif isinstance(scalar, float):
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo),
                                                         to_value=float(self.hi), step=0.0)]
        return d


class ParameterError(RuntimeError):
    """A parameter given at start-up (YAML file or command line) is invalid."""


def _params_files() -> str:
    files = [sys.argv[i + 1] for i, a in enumerate(sys.argv[:-1]) if a == '--params-file']
    return ', '.join(files) if files else 'the command line'


def declare(node: Node, specs: Sequence[ParamSpec],
            on_change: Optional[Callable[[Dict[str, Any]], Optional[str]]] = None) -> Dict[str, Any]:
    """Declare `specs` on `node`, validate the start-up values, install the on-set check.

    Returns {name: value}. Raises ParameterError naming the key (and the parameter files
    given to the process) if a start-up value is invalid. `on_change(changed)` may veto a
    later change by returning a reason, e.g. for cross-parameter constraints.
    """
    table = {s.name: s for s in specs}
    values: Dict[str, Any] = {}
    overrides = node._parameter_overrides  # noqa: SLF001 - no public API to read them
    for s in specs:
        # `-p rate:=0` and launch `value="0"` arrive as INTEGER: accept them for a DOUBLE.
        given = overrides.get(s.name)
        if isinstance(s.default, float) and given is not None \
                and given.type_ == Parameter.Type.INTEGER:
            overrides[s.name] = Parameter(s.name, Parameter.Type.DOUBLE, float(given.value))
        elif isinstance(s.default, list) and s.default and isinstance(s.default[0], float) \
                and given is not None and given.type_ == Parameter.Type.INTEGER_ARRAY:
            overrides[s.name] = Parameter(s.name, Parameter.Type.DOUBLE_ARRAY,
                                          [float(v) for v in given.value])
        try:
            p = node.declare_parameter(s.name, s.default, s.descriptor())
        except Exception as exc:  # rclpy raises several types for bad overrides
            raise ParameterError(f"{node.get_name()}: parameter '{s.name}' from {_params_files()}: "
                                 f"{exc}; allowed {s.allowed()}") from None
        reason = s.check(p.value)
        if reason:
            raise ParameterError(f'{node.get_name()}: {reason} (from {_params_files()})')
        values[s.name] = p.value

    def _on_set(params: Sequence[Parameter]) -> SetParametersResult:
        changed = {}
        for p in params:
            s = table.get(p.name)
            if s is None:
                continue
            if not s.dynamic:
                return SetParametersResult(successful=False,
                                           reason=f"parameter '{s.name}' is read at start-up only")
            reason = s.check(p.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            changed[p.name] = p.value
        if changed and on_change is not None:
            reason = on_change(changed)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        values.update(changed)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(_on_set)
    return values
