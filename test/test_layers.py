"""The three floors import one way: core <- plant (sim_nodes) <- ROS shell <- tools.

Every import statement of every module is read (module level and inside functions), so a
lazy import cannot hide an arrow that runs back up."""
import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORE_THIRD_PARTY = {"numpy", "scipy", "osqp"}
# the plant may also run on a power-system simulator, imported lazily and optional (issue 17)
PLANT_OPTIONAL = {"andes"}

# floor of a module: 0 core, 1 plant core, 2 ROS shell, 3 tools
FLOOR_NAMES = {0: "wfc_ros.core", 1: "sim_nodes (plant core)", 2: "ROS shell", 3: "wfc_ros.tools"}


def floor(module: str) -> int | None:
    if module.startswith("wfc_ros.core"):
        return 0
    if module.startswith("sim_nodes."):
        return 2 if module.endswith("_node") else 1
    if module.startswith("wfc_ros.ros"):
        return 2
    if module.startswith("wfc_ros.tools"):
        return 3
    return None


def modules():
    for pkg in ("wfc_ros", "sim_nodes"):
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).with_suffix("")
            name = ".".join(rel.parts)
            yield name.removesuffix(".__init__"), p


def imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module in ("wfc_ros", "sim_nodes"):  # from wfc_ros import core
                yield from (f"{node.module}.{a.name}" for a in node.names)
            else:
                yield node.module


def test_every_module_has_a_floor():
    for name, _ in modules():
        if name in ("wfc_ros", "sim_nodes"):
            continue
        assert floor(name) is not None, f"{name} is on no floor (core, ros, tools, sim_nodes)"


def test_no_import_runs_up_a_floor():
    bad = []
    for name, path in modules():
        f = floor(name)
        if f is None:
            continue
        for imp in imports(path):
            g = floor(imp)
            if g is not None and g > f:
                bad.append(f"{name} ({FLOOR_NAMES[f]}) imports {imp} ({FLOOR_NAMES[g]})")
    assert not bad, "\n".join(bad)


def test_the_core_imports_numpy_scipy_osqp_and_the_standard_library_only():
    bad = []
    for name, path in modules():
        if floor(name) not in (0, 1):
            continue
        for imp in imports(path):
            top = imp.split(".")[0]
            if top in sys.stdlib_module_names or top in CORE_THIRD_PARTY or floor(imp) in (0, 1):
                continue
            if floor(name) == 1 and (top == "sim_nodes" or top in PLANT_OPTIONAL):
                continue
            bad.append(f"{name} imports {imp}")
    assert not bad, "\n".join(bad)


def test_the_whole_core_imports_without_rclpy():
    """Every core and plant-core module, imported in a fresh interpreter, pulls in no rclpy."""
    core = [n for n, _ in modules() if floor(n) in (0, 1)]
    code = ("import sys\n" + "".join(f"import {n}\n" for n in core)
            + "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'yaml', 'msg_schemas'))\n"
            "assert not bad, bad\nprint(len(sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
