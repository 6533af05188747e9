"""The layout scenarios (issue 33): Horns Rev 1's positions, each turbine's mean wind from FLORIS
(`wfc wake`), recorded in scenario files that run per turbine without it."""
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

LAYOUT = ROOT / "config" / "layouts" / "horns_rev_1.yaml"
SCENARIOS = {"horns_rev_270_8mps.yaml": (270.0, 8.0), "horns_rev_270_10mps.yaml": (270.0, 10.0),
             "horns_rev_222_8mps.yaml": (222.0, 8.0)}


def test_the_layout_is_horns_rev_1():
    """80 positions, ten columns of eight from the west, 560 m apart along and between columns."""
    from wfc_ros.tools.wake import load_layout
    lay = load_layout(LAYOUT)
    x, y = np.array(lay["x_m"]).reshape(10, 8), np.array(lay["y_m"]).reshape(10, 8)
    assert lay["turbines_per_column"] == 8 and x.size == 80
    assert np.all(np.diff(x[:, 0]) > 0)                                          # columns from the west
    np.testing.assert_allclose(np.hypot(np.diff(x, axis=1), np.diff(y, axis=1)), 560.0, atol=2.0)
    np.testing.assert_allclose(np.diff(x[:, 0]), 560.0, atol=30.0)


def test_bad_layouts_are_refused_with_the_reason(tmp_path):
    from wfc_ros.tools.wake import load_layout
    bad = tmp_path / "bad.yaml"
    bad.write_text("x_m: [0, 1, 2]\ny_m: [0, 1]\n")
    with pytest.raises(ValueError, match="x_m and y_m lists of the same length"):
        load_layout(bad)
    bad.write_text("x_m: [0, 1, 2]\ny_m: [0, 1, 2]\nturbines_per_column: 2\n")
    with pytest.raises(ValueError, match="3 turbines do not make columns of 2"):
        load_layout(bad)
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "wake", "--direction", "270", "--speed", "40",
                        "--out", str(tmp_path / "x.yaml")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--speed must be 3-25 m/s" in r.stderr


def test_the_actuator_disc_thrust():
    """Ct = 4a(1-a) where 4a(1-a)^2 = Cp: Betz's limit gives 8/9, a = 0.1 gives 0.36."""
    from wfc_ros.tools.wake import thrust_from_power_coefficient
    np.testing.assert_allclose(thrust_from_power_coefficient([16 / 27, 0.324, 0.0]), [8 / 9, 0.36, 0.0], atol=1e-9)


def test_the_rotor_of_the_plant_models_ge_unit():
    """0.5 rho A / 1.5 MW = 0.00159 (eq. 1): a 70.4 m rotor, the GE 1.5s's 70.5 m."""
    from sim_nodes.dfig import DfigParams
    from wfc_ros.tools.wake import rotor_diameter_m
    assert rotor_diameter_m(DfigParams(), 1.5) == pytest.approx(70.4, abs=0.1)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_each_scenarios_recorded_winds_are_floriss_of_its_recorded_inputs(name):
    """The winds the scenario carries are FLORIS's (its pinned version) for the inputs its header
    records, to the 4 decimals written; the first column meets the free stream, the others
    are in its wake."""
    import floris      # requirements-wake.txt: make test installs it

    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.tools.wake import default_make, load_layout, recorded_inputs, wake_winds
    path = ROOT / "config" / name
    rec = recorded_inputs(path)
    assert (rec["direction_deg"], rec["speed_mps"]) == SCENARIOS[name]
    assert rec["floris_version"] == floris.__version__
    w = wake_winds(load_layout(LAYOUT), rec["direction_deg"], rec["speed_mps"], rec["turbulence_intensity_ambient"],
                   *default_make())
    sc = load_scenario(path)
    recorded = np.concatenate([g["wind_means_mps"] for g in sc.groups])
    np.testing.assert_allclose(recorded, w["wind_means_mps"], atol=6e-5)
    cols = recorded.reshape(10, 8).mean(axis=1)
    assert cols[0] == pytest.approx(rec["speed_mps"], rel=0.01) and np.all(cols[1:] < 0.9 * rec["speed_mps"])


def test_a_layout_scenario_runs_per_turbine_and_its_waked_rows_run_slower():
    """80 units in 10 groups; under MPPT the waked columns' rotors turn slower than the first's,
    near omega_min at 8 m/s from the west."""
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario(ROOT / "config" / "horns_rev_270_8mps.yaml", {"duration_s": 2.0})
    sim = FarmSim(sc)
    assert sim.n == 80 and [p.n_units for p in sim.plants] == [8] * 10
    log = sim.run(2.0)
    w = np.array([log.group_array(g, "omega_r_pu")[0].mean() for g in sorted(log.groups)])
    assert np.all(w[1:] < w[0]) and 0.68 < w[1:].min() < 0.78


@pytest.mark.graph
def test_a_layout_scenario_runs_through_the_graph_with_a_central_baseline(tmp_path):
    """The 80 turbines of Horns Rev as ten group nodes, the MPC node on its available-power-order
    allocation (no models needed), 3 s through DDS; each group's units in the bag's log."""
    import json
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--scenario",
                        str(ROOT / "config" / "horns_rev_270_8mps.yaml"), "--policy", "available_power_order",
                        "--duration", "3", "--no-bag", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["path"] == "ros-graph" and m["per_turbine"] and m["steps"] == 30
    assert m["mpc"]["fallbacks"] == 0 and m["mpc"]["steps"] >= 29
    assert m["units_below_omega_min_before_event"] >= 0 and "support_energy_10s_mj" in m
