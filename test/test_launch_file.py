"""launch/paper_case.launch.py, checked without ROS launch (not on PyPI): with stand-ins for
the launch API it must start every node of the graph under the name its params-file
section uses, with an executable that setup.py installs, all reading the params file."""
import importlib.util
import re
import sys
import types

from conftest import ROOT


class Recorded:
    def __init__(self, *args, **kw):
        self.args, self.kw = args, kw


def fake_modules():
    mods = {}
    for name in ("launch", "launch.actions", "launch.conditions", "launch.substitutions", "launch_ros",
                 "launch_ros.actions", "ament_index_python", "ament_index_python.packages"):
        mods[name] = types.ModuleType(name)
    mods["launch"].LaunchDescription = lambda entities: list(entities)
    for cls in ("DeclareLaunchArgument",):
        setattr(mods["launch.actions"], cls, type(cls, (Recorded,), {}))
    mods["launch.conditions"].IfCondition = type("IfCondition", (Recorded,), {})
    mods["launch.substitutions"].LaunchConfiguration = type("LaunchConfiguration", (Recorded,), {})
    mods["launch_ros.actions"].Node = type("Node", (Recorded,), {})
    mods["launch_ros.actions"].LifecycleNode = type("LifecycleNode", (Recorded,), {})
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: f"/opt/share/{pkg}"
    return mods


def test_launch_file_starts_the_whole_graph(monkeypatch):
    for name, mod in fake_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("paper_case_launch", ROOT / "launch" / "paper_case.launch.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    entities = mod.generate_launch_description()
    nodes = [e for e in entities if type(e).__name__ in ("Node", "LifecycleNode")]
    scripts = set(re.findall(r'"(\w+) = ', (ROOT / "setup.py").read_text()))
    names = {n.kw["name"]: n for n in nodes}
    from sim_nodes.scenario import load_scenario
    gids = load_scenario(ROOT / "config" / "paper_case.yaml").grid["group_ids"]
    assert set(names) == {"grid", "identification", "mpc", "recorder", *(f"turbine_group_{g}" for g in gids)}
    for n in nodes:
        assert n.kw["package"] == "wfc_ros" and n.kw["executable"] in scripts
        assert type(n.kw["parameters"][0]).__name__ == "LaunchConfiguration"
        assert n.kw["parameters"][0].args == ("params_file",)
    assert type(names["mpc"]).__name__ == "LifecycleNode" and {"autostart": True} in names["mpc"].kw["parameters"]
    args = {e.args[0]: e.kw.get("default_value") for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    assert args["params_file"].endswith("/wfc_ros/config/paper_case.yaml")
