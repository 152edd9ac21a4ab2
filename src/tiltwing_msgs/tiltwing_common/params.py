"""Declare node parameters from one spec table: descriptor, range, validation on set.

Every parameter of the stack is declared through `declare(node, specs)`, so each has a
description with its unit, a range (numbers) or a set of choices (strings) that
`ros2 param describe` shows, and is checked both at start-up (values from the YAML
files in config/) and on every later `ros2 param set`, which is refused with a reason.
"""
from dataclasses import dataclass
import difflib
import math
import re
import sys
from typing import Any, Callable, Dict, List, Optional, Sequence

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
        # Array parameters arrive from rclpy as array.array (not list): iterate any sequence.
        values = list(value) if hasattr(value, '__iter__') and not isinstance(value, (str, bytes)) \
            else [value]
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


def params_files(argv: Optional[Sequence[str]] = None) -> List[str]:
    """The `--params-file` arguments of a command line (default: this process's)."""
    argv = list(sys.argv if argv is None else argv)
    return [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == '--params-file']


def _params_files() -> str:
    files = params_files()
    return ', '.join(files) if files else 'the command line'


def check_params_files(argv: Optional[Sequence[str]] = None) -> Optional[str]:
    """None if every `--params-file` reads as a ROS parameter file, else why not.

    rcl's own parser refuses a malformed file too, but only with a traceback from
    rclpy.init naming its C source; this names the file, the line and the section.
    """
    import yaml
    for path in params_files(argv):
        try:
            with open(path, encoding='utf-8') as f:
                doc = yaml.safe_load(f)
        except OSError as exc:
            return f"parameter file '{path}': cannot be read ({exc.strerror})"
        except yaml.YAMLError as exc:
            mark = getattr(exc, 'problem_mark', None)
            where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
            problem = getattr(exc, 'problem', None) or str(exc)
            return f"parameter file '{path}': malformed YAML{where}: {problem}"
        if not isinstance(doc, dict):
            return (f"parameter file '{path}': expected a mapping of node names "
                    f"('<node>: {{ros__parameters: {{...}}}}'), got {type(doc).__name__}")
        try:
            _sections(doc)
        except ValueError as exc:
            return f"parameter file '{path}': {exc}"
    return None


def _sections(doc: dict, prefix: str = '') -> List[tuple]:
    """[(node name, ros__parameters)] of a parameter file; nested namespaces are joined
    with '/', as rcl does. ValueError names a section that has no parameters mapping."""
    out = []
    for name, body in doc.items():
        full = f'{prefix}/{name}' if prefix else str(name)
        if isinstance(body, dict) and 'ros__parameters' in body:
            if not isinstance(body['ros__parameters'], dict):
                raise ValueError(f"section '{full}': 'ros__parameters' must be a mapping")
            out.append((full, body['ros__parameters']))
        elif isinstance(body, dict) and body and all(isinstance(v, dict) for v in body.values()):
            out += _sections(body, full)   # a namespace level
        else:
            stray = next((k for k, v in body.items() if not isinstance(v, dict)), None) \
                if isinstance(body, dict) else None
            raise ValueError(f"section '{full}' needs a 'ros__parameters' mapping"
                             + (f" ('{stray}' is directly under it)" if stray else ''))
    return out


def _section_matches(section: str, fqn: str) -> bool:
    """rcl's node-name matching of a parameter-file section: `/**`, `*`, relative names."""
    pat = section if section.startswith('/') else '/' + section
    rx = ''
    i = 0
    while i < len(pat):
        if pat.startswith('/**', i):
            rx += '(/.*)?'
            i += 3
        elif pat[i] == '*':
            rx += '[^/]*'
            i += 1
        else:
            rx += re.escape(pat[i])
            i += 1
    return re.fullmatch(rx, fqn) is not None


def _flat(d: dict, prefix: str = '') -> Dict[str, Any]:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f'{prefix}{k}.'))
        else:
            out[f'{prefix}{k}'] = v
    return out


def source_of(key: str, fqn: str, argv: Optional[Sequence[str]] = None) -> str:
    """Where the start-up value of `key` for node `fqn` came from: the command line
    (`-p key:=...`, which wins) or the last parameter file that sets it (rcl's order)."""
    import yaml
    argv = list(sys.argv if argv is None else argv)
    if any(a in ('-p', '--param') and b.startswith(f'{key}:=') for a, b in zip(argv, argv[1:])):
        return 'the command line'
    found = None
    for path in params_files(argv):
        try:
            with open(path, encoding='utf-8') as f:
                doc = yaml.safe_load(f) or {}
        except (OSError, yaml.YAMLError):
            continue
        try:
            sections = _sections(doc) if isinstance(doc, dict) else []
        except ValueError:
            continue
        for section, params in sections:
            if _section_matches(section, fqn) and key in _flat(params):
                found = path
    return f"parameter file '{found}'" if found else 'the command line'


def origin(node: Node, key: str) -> str:
    """Where `node`'s start-up value of `key` came from, for a node's own cross-checks' messages."""
    return source_of(key, node.get_fully_qualified_name())


#: Parameters rclpy itself declares or reads on every node.
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def declare(node: Node, specs: Sequence[ParamSpec],
            on_change: Optional[Callable[[Dict[str, Any]], Optional[str]]] = None,
            reject_unknown: bool = True) -> Dict[str, Any]:
    """Declare `specs` on `node`, validate the start-up values, install the on-set check.

    Returns {name: value}. Raises ParameterError naming the key and the parameter file
    that set it if a start-up value is invalid, or (`reject_unknown`, the default: call
    declare once with every parameter of the node) if a file or `-p` sets a parameter the
    node does not have, which would otherwise be ignored without a word (a typo).
    `on_change(changed)` may veto a later change by returning a reason, e.g. for
    cross-parameter constraints.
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
            raise ParameterError(f"{node.get_name()}: parameter '{s.name}' from "
                                 f"{source_of(s.name, node.get_fully_qualified_name())}: "
                                 f"{exc}; allowed {s.allowed()}") from None
        reason = s.check(p.value)
        if reason:
            raise ParameterError(f'{node.get_name()}: {reason} (from '
                                 f'{source_of(s.name, node.get_fully_qualified_name())})')
        values[s.name] = p.value
    if reject_unknown:
        unknown = sorted(k for k in overrides if k not in table and k not in RCLPY_PARAMETERS
                         and not k.startswith('qos_overrides.'))
        if unknown:
            k = unknown[0]
            close = difflib.get_close_matches(k, list(table), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ''
            raise ParameterError(
                f"{node.get_name()}: unknown parameter '{k}' from "
                f"{source_of(k, node.get_fully_qualified_name())}{hint} "
                f"(this node has no such parameter; unknown: {', '.join(unknown)})")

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
