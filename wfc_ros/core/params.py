"""Parameter schemas: one source of truth for every node's parameters (no I/O, no rclpy).

Every node declares its parameters from a schema defined next to the numerics that use
them (a tuple of :class:`Param`). The same schema validates a ``--params-file`` YAML
(wfc_ros.ros.params_file) for the in-process simulation, so both paths read one source of
truth and reject the same bad values with the same message.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping


class ParamError(ValueError):
    """A parameter file or value is invalid; the message names the file and the field."""


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    unit: str = ""
    doc: str = ""
    source: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False  # True: value must be strictly greater than lo
    choices: tuple | None = None
    research: str = ""     # a research setting, not for operation: the experiments/ folder that uses it

    @property
    def kind(self) -> type:
        d = self.default
        if isinstance(d, bool):
            return bool
        if isinstance(d, int):
            return int
        if isinstance(d, float):
            return float
        if isinstance(d, str):
            return str
        if isinstance(d, (list, tuple)):
            return list
        raise TypeError(f"unsupported default for {self.name}: {d!r}")

    def check(self, value: Any) -> Any:
        """Return the value coerced to the parameter's type, or raise ValueError with a reason."""
        kind = self.kind
        if kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"expected true/false, got {value!r}")
            return value
        if kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"expected a number [{self.unit}], got {value!r}")
            if kind is int and not float(value).is_integer():
                raise ValueError(f"expected an integer, got {value!r}")
            value = kind(value)
            if not math.isfinite(value):
                raise ValueError(f"must be finite, got {value!r}")
            if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
                op = ">" if self.lo_open else ">="
                raise ValueError(f"must be {op} {self.lo} {self.unit}, got {value}".rstrip())
            if self.hi is not None and value > self.hi:
                raise ValueError(f"must be <= {self.hi} {self.unit}, got {value}".rstrip())
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f"expected a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ValueError(f"must be one of {list(self.choices)}, got {value!r}")
            return value
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"expected a list, got {value!r}")
        item_kind = type(self.default[0]) if self.default else float
        if item_kind is str:
            if not all(isinstance(v, str) for v in value):
                raise ValueError(f"expected a list of strings, got {value!r}")
            return [str(v) for v in value]
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"expected a list of numbers, got {value!r}")
            out.append(item_kind(v))
        if self.lo is not None and any(v < self.lo for v in out):
            raise ValueError(f"every entry must be >= {self.lo}, got {out}")
        return out


def spec(*groups: Iterable[Param]) -> dict[str, Param]:
    """Merge parameter tuples into one name -> Param mapping (later groups may not redefine)."""
    out: dict[str, Param] = {}
    for g in groups:
        for p in g:
            if p.name in out:
                raise TypeError(f"parameter {p.name} defined twice")
            out[p.name] = p
    return out


def validate(values: Mapping[str, Any], schema: Mapping[str, Param], where: str,
             allow_unknown: Iterable[str] = ()) -> dict[str, Any]:
    """Check values against schema; fill defaults. ``where`` prefixes every error message."""
    allowed = set(allow_unknown)
    out = {name: p.default for name, p in schema.items()}
    for name, value in values.items():
        if name not in schema:
            if name in allowed:
                continue
            raise ParamError(f"{where}: unknown parameter '{name}' "
                             f"(known: {', '.join(sorted(schema))})")
        try:
            out[name] = schema[name].check(value)
        except ValueError as exc:
            raise ParamError(f"{where}: parameter '{name}': {exc}") from None
    return out


# Parameters every ROS node has; a params file may set them for any node.
ROS_BUILTIN = ("use_sim_time", "start_type_description_service")


def section_values(file_params: Mapping[str, Mapping[str, Any]], node_name: str, schema: Mapping[str, Param],
                   where: str, defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Validated parameters of one node from read_params_file sections: ``defaults``, then
    the '/**' entries the schema knows, then the node's own section."""
    shared = {k: v for k, v in file_params.get("**", {}).items() if k in schema}
    values = {**(defaults or {}), **shared, **file_params.get(node_name, {})}
    return validate(values, schema, f"{where}: {node_name}", allow_unknown=ROS_BUILTIN)


# Parameters every node of the graph shares (one definition, one documentation).
DT_S = Param("dt_s", 0.1, "s", "control step (the paper's simulation and MPC step)", "paper IV.A", lo=0.001, hi=1.0)


def group_ids_param(doc: str) -> Param:
    return Param("group_ids", [1, 2, 3], "", doc, "paper IV.A (three groups)", lo=1)
