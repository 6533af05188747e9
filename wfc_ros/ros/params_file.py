"""ROS 2 params files (YAML): read, write, and one node's validated section."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import yaml

from wfc_ros.core.params import Param, ParamError, section_values


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 params file: {node_name: {param: value}} (node names without leading '/')."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParamError(f"{path}: cannot read parameter file: {exc.strerror}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ParamError(f"{path}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(doc, dict):
        raise ParamError(f"{path}: expected a mapping of node names to "
                         f"'ros__parameters', got {type(doc).__name__}")
    out: dict[str, dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or "ros__parameters" not in body:
            raise ParamError(f"{path}: section '{node}' has no 'ros__parameters' mapping")
        params = body["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ParamError(f"{path}: {node}.ros__parameters must be a mapping")
        out[str(node).lstrip("/")] = params
    return out


def load_node_params(path: str | Path, node_name: str, schema: Mapping[str, Param]) -> dict[str, Any]:
    """Validated parameters of one node from a params file.

    Wildcard ('/**') entries that the node does not know are ignored, as rclpy ignores
    undeclared overrides; an unknown name in the node's own section is an error.
    """
    return section_values(read_params_file(path), node_name, schema, str(path))


def write_params_file(path: str | Path, sections: Mapping[str, Mapping[str, Any]]) -> None:
    """Write {node_name: params} as a ROS 2 params file."""
    doc = {("/**" if n == "**" else n): {"ros__parameters": dict(p)} for n, p in sections.items()}
    Path(path).write_text(yaml.dump(doc, Dumper=_NoAliasDumper, sort_keys=False))


class _NoAliasDumper(yaml.SafeDumper):
    """rcl's params parser rejects YAML aliases (&id001 / *id001): write repeated values out."""

    def ignore_aliases(self, data):
        return True
