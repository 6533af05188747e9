"""msg_schemas/README.md is the interface contract: it lists every parameter of every node
(from the schemas), every message type, and the QoS the code uses."""
import re

from conftest import ROOT

README = (ROOT / "msg_schemas" / "README.md").read_text()


def section(title):
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.S | re.M)
    assert m, f"no section {title!r}"
    return m.group(1)


def test_every_parameter_is_documented_in_its_node_section():
    from wfc_ros.tools.graph import node_schemas
    for title, schema in node_schemas().items():
        body = section(title)
        for p in schema.values():
            row = next((ln for ln in body.splitlines() if ln.startswith(f"| `{p.name}` |")), None)
            assert row, f"{title}: parameter {p.name} missing from msg_schemas/README.md (run `wfc params`)"
            assert f"| {p.default} | {p.unit} |" in row, f"{title}.{p.name}: default/unit out of date: {row}"


def test_every_message_type_and_the_command_qos_are_documented():
    from wfc_ros.ros.node_util import COMMAND_DEADLINE_S, QOS_COMMAND, QOS_MODEL
    for f in (ROOT / "msg_schemas" / "msg").glob("*.msg"):
        assert f"msg_schemas/msg/{f.stem}" in README, f.stem
    assert QOS_COMMAND.depth == 1 and f"deadline {COMMAND_DEADLINE_S:g} s" in README
    assert QOS_MODEL.depth == 1 and "transient local" in README
