import subprocess
import sys

import pytest

from conftest import ROOT

from sim_nodes.scenario import GROUP_NODE_PARAMS
from wfc_ros.tools.scenarios import load_scenario
from wfc_ros.core.params import ParamError
from wfc_ros.ros.params_file import load_node_params, read_params_file


def write(tmp_path, text, name="bad.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_paper_case_loads(paper_case):
    sc = load_scenario(paper_case)
    assert [g["group_id"] for g in sc.groups] == [1, 2, 3]
    assert sc.grid["load_step_pu"] == 0.05
    assert [g["wind_mean_mps"] for g in sc.groups] == [10.0, 9.0, 8.0]


def test_malformed_yaml_names_file_and_line(tmp_path):
    p = write(tmp_path, "grid:\n  ros__parameters:\n    dt_s: [0.1\n")
    with pytest.raises(ParamError, match=r"bad\.yaml: not valid YAML at line"):
        read_params_file(p)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParamError, match="nope.yaml: cannot read"):
        read_params_file(tmp_path / "nope.yaml")


def test_section_without_ros_parameters(tmp_path):
    p = write(tmp_path, "grid:\n  dt_s: 0.1\n")
    with pytest.raises(ParamError, match="section 'grid' has no 'ros__parameters'"):
        read_params_file(p)


@pytest.mark.parametrize("section,field,value,message", [
    ("grid", "h_system_s", "-1.0", "parameter 'h_system_s': must be >= 0.5"),
    ("grid", "h_sytem_s", "4.0", "unknown parameter 'h_sytem_s'"),
    ("grid", "real_time", "3", "parameter 'real_time': expected true/false"),
    ("turbine_group_2", "control_mode", "pid", "parameter 'control_mode': must be one of"),
    ("turbine_group_2", "n_turbines", "2.5", "parameter 'n_turbines': expected an integer"),
    ("turbine_group_2", "wind_mean_mps", ".nan", "parameter 'wind_mean_mps': must be finite"),
    ("turbine_group_2", "group_id", "7", "'group_id' is 7, expected 2"),
])
def test_bad_field_named(tmp_path, paper_case, section, field, value, message):
    import yaml  # merge into the section (a duplicate YAML key would replace it whole)
    doc = yaml.safe_load(paper_case.read_text())
    doc.setdefault(section, {"ros__parameters": {}})["ros__parameters"][field] = yaml.safe_load(value)
    p = write(tmp_path, yaml.safe_dump(doc))
    with pytest.raises(ParamError) as e:
        load_scenario(p)
    assert str(p) in str(e.value) and section in str(e.value) and message in str(e.value)


def test_integer_for_float_accepted(tmp_path):
    p = write(tmp_path, "turbine_group_1:\n  ros__parameters:\n    wind_mean_mps: 10\n")
    v = load_node_params(p, "turbine_group_1", GROUP_NODE_PARAMS)
    assert v["wind_mean_mps"] == 10.0 and isinstance(v["wind_mean_mps"], float)


@pytest.mark.parametrize("module,name", [("sim_nodes.grid_node", "grid"),
                                         ("sim_nodes.turbine_group_node", "turbine_group_1")])
@pytest.mark.graph
def test_node_refuses_bad_file_with_clear_message(tmp_path, module, name):
    p = write(tmp_path, f"{name}:\n  ros__parameters:\n    dt_s: -3.0\n")
    r = subprocess.run([sys.executable, "-m", module, "--ros-args", "--params-file", str(p),
                        "-r", f"__node:={name}"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert str(p) in r.stderr and "dt_s" in r.stderr and "must be >= 0.001" in r.stderr


@pytest.mark.graph
def test_wfc_run_bad_scenario_exit_code(tmp_path):
    p = write(tmp_path, "grid:\n  ros__parameters:\n    duration_s: ten\n")
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--policy", "mppt", "--in-process",
                        "--scenario", str(p), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert str(p) in r.stderr and "duration_s" in r.stderr


@pytest.mark.parametrize("args, message", [
    (["--policy", "mpc", "--mpc-set", "time_budget=0.1"], "--mpc-set: unknown parameter 'time_budget'"),
    (["--policy", "mpc", "--mpc-set", "time_budget_s=5"], "--mpc-set: parameter 'time_budget_s'"),
    (["--policy", "mpc", "--mpc-set", "rho_dev"], "--mpc-set: 'rho_dev' is not NAME=VALUE"),
    (["--policy", "droop", "--mpc-set", "rho_dev=3"], "--mpc-set: the MPC's parameters need --policy mpc"),
])
def test_wfc_run_refuses_bad_mpc_settings_before_it_starts(tmp_path, args, message):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", *args, "--in-process",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and message in r.stderr, r.stderr[-500:]
    assert not (tmp_path / "o").exists()          # refused before anything ran or was written


@pytest.mark.parametrize("path", sorted((ROOT / "config").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path):
    """Every scenario in config/ (the template a new one starts from included) is valid."""
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario(path)
    assert sc.groups and sc.grid["dt_s"] > 0
