"""launch/paper_case.launch.py, checked without ROS launch (not on PyPI): with stand-ins for
the launch API it must start every node of the graph under the name its params-file
section uses, with an executable that setup.py installs, all reading the params file; and
run as `ros2 launch` would run it (each node's console script with --ros-args, its name
remapped, its parameter files and dicts in order), the graph does the paper case end to end."""
import importlib.util
import re
import shutil
import sys
import time
import types
from pathlib import Path

import pytest
import yaml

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
    for cls in ("DeclareLaunchArgument", "OpaqueFunction"):
        setattr(mods["launch.actions"], cls, type(cls, (Recorded,), {}))
    mods["launch.conditions"].IfCondition = type("IfCondition", (Recorded,), {})
    # LaunchConfiguration(name).perform(context): the launch argument's value, as in launch
    mods["launch.substitutions"].LaunchConfiguration = type(
        "LaunchConfiguration", (Recorded,), {"perform": lambda self, ctx: ctx.launch_configurations[self.args[0]]})
    mods["launch_ros.actions"].Node = type("Node", (Recorded,), {})
    mods["launch_ros.actions"].LifecycleNode = type("LifecycleNode", (Recorded,), {})
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: f"/opt/share/{pkg}"
    return mods


def launch_nodes(monkeypatch, **arguments):
    """The launch file's nodes for these launch arguments (the others at their defaults)."""
    for name, mod in fake_modules().items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("paper_case_launch", ROOT / "launch" / "paper_case.launch.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    entities = mod.generate_launch_description()
    args = {e.args[0]: e.kw.get("default_value") for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    ctx = types.SimpleNamespace(launch_configurations={**args, **arguments})
    nodes = []
    for e in entities:
        if type(e).__name__ == "OpaqueFunction":
            nodes += e.kw["function"](ctx)
        elif type(e).__name__ in ("Node", "LifecycleNode"):
            nodes.append(e)
    return args, nodes


def test_launch_file_starts_the_whole_graph(monkeypatch):
    args, nodes = launch_nodes(monkeypatch)
    assert args["params_file"].endswith("/wfc_ros/config/paper_case.yaml")
    scripts = set(re.findall(r'"(\w+) = ', (ROOT / "setup.py").read_text()))
    names = {n.kw["name"]: n for n in nodes}
    from wfc_ros.tools.scenarios import load_scenario
    gids = load_scenario(ROOT / "config" / "paper_case.yaml").grid["group_ids"]
    assert set(names) == {"grid", "identification", "mpc", "recorder", *(f"turbine_group_{g}" for g in gids)}
    for n in nodes:
        assert n.kw["package"] == "wfc_ros" and n.kw["executable"] in scripts
        assert n.kw["parameters"][0] == args["params_file"]
    assert type(names["mpc"]).__name__ == "LifecycleNode" and {"autostart": True} in names["mpc"].kw["parameters"]
    # the start-up counts of `wfc up`: groups + MPC + recorder read /grid/state; grid +
    # identification + MPC + recorder read each group's state
    assert {"min_subscribers": len(gids) + 2} in names["grid"].kw["parameters"]
    assert {"min_subscribers": 4} in names["turbine_group_1"].kw["parameters"]
    # controller-side nodes respawn (as `wfc up` restarts them), the plant does not
    for name, n in names.items():
        want = name in ("identification", "mpc", "recorder")
        assert n.kw.get("respawn", False) is want and (not want or n.kw["respawn_delay"] > 0), name
    assert {"bag_path": "", "append": True} in names["recorder"].kw["parameters"] or \
        any(isinstance(p, dict) and p.get("append") is True for p in names["recorder"].kw["parameters"])
    _, without = launch_nodes(monkeypatch, record="false")
    assert "recorder" not in {n.kw["name"] for n in without}
    assert {"min_subscribers": len(gids) + 1} in [n for n in without if n.kw["name"] == "grid"][0].kw["parameters"]


def ros2_run_command(node, tmp: Path) -> list:
    """What launch_ros runs for a Node action: the executable with --ros-args, the node name
    remapped, each parameter file, and each dict written to a file of its own, in order."""
    exe = shutil.which(node.kw["executable"], path=str(Path(sys.executable).parent))
    assert exe, f"console script {node.kw['executable']} is not installed"
    cmd = [exe, "--ros-args", "-r", f"__node:={node.kw['name']}"]
    for i, p in enumerate(node.kw["parameters"]):
        if isinstance(p, dict):
            f = tmp / f"{node.kw['name']}_{i}.yaml"
            f.write_text(yaml.safe_dump({"/**": {"ros__parameters": p}}))
            p = str(f)
        cmd += ["--params-file", p]
    return cmd


@pytest.mark.graph
def test_launch_file_run_as_ros2_launch_does_the_paper_case(tmp_path, monkeypatch):
    """The paper case for 3 s with models fitted on pre-run history (what `wfc identify`
    would give): every node starts from the launch file's actions, the grid runs to its
    last step, and the bag holds every grid sample, every MPC status (no fallback) and the
    MPC's P_ref for every step; every node then stops cleanly on SIGINT."""
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.tools.scenarios import mpc_scenario
    from wfc_ros.tools.graph import Children
    from wfc_ros.tools.history import history_models, save_models
    doc = yaml.safe_load((ROOT / "config" / "paper_case.yaml").read_text())
    doc["grid"]["ros__parameters"]["duration_s"] = 3.0
    sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml", {}), 0.2)
    paths = save_models(history_models(sc, per_unit=False), tmp_path / "models")
    doc["identification"] = {"ros__parameters": {"initial_model_files": [paths[g][0] for g in (1, 2, 3)]}}
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(doc, sort_keys=False))
    bag = tmp_path / "bag"
    _, nodes = launch_nodes(monkeypatch, params_file=str(params), bag_path=str(bag))
    with Children(tmp_path / "logs") as ch:
        procs = {n.kw["name"]: ch.start(n.kw["name"], ros2_run_command(n, tmp_path)) for n in nodes}
        end = time.monotonic() + 120
        while procs["grid"].poll() is None and time.monotonic() < end:
            time.sleep(0.1)
        assert procs["grid"].returncode == 0, (tmp_path / "logs" / "grid.log").read_text()[-2000:]
        time.sleep(1.0)  # the last P_ref and status reach the recorder
        assert not [d for d in ch.dead() if d[1] != 0], ch.dead()
        assert ch.stop(timeout_s=20) == []  # SIGINT was enough for every node
    for name, p in procs.items():
        assert p.returncode == 0, (name, (tmp_path / "logs" / f"{name}.log").read_text()[-2000:])
    counts = {}
    for m in read_bag(bag).messages:
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts["/grid/state"] == 31
    assert counts["/mpc/status"] == 31, counts
    for g in (1, 2, 3):
        assert counts[f"/farm/group_{g}/state"] >= 31
        assert counts[f"/farm/group_{g}/p_ref"] == 31, counts
    from wfc_ros.ros.bag import deserialize
    status = [deserialize(m) for m in read_bag(bag).messages if m.topic == "/mpc/status"]
    assert not any(s.fallback for s in status), [s.fallback_reason for s in status if s.fallback][:3]
