"""Table I reproduction (issue 3): 100 scenarios, seed 1, on the paper's plant: the command and
its outputs."""
import json
import subprocess
import sys

import numpy as np
import pytest


def run_table1_cli(out, *args):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", *args, "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((out / "table1.json").read_text())


@pytest.fixture(scope="module")
def table1(tmp_path_factory):
    """The paper's table: 100 scenarios of seed 1 on the paper's plant, in one process (pytest's
    workers run beside it); GE's speed controller: test_table1_ge.py."""
    out = tmp_path_factory.mktemp("table1")
    return out, run_table1_cli(out, "--scenarios", "100", "--seed", "1", "--plant", "paper", "--table-only",
                               "--jobs", "1")


@pytest.mark.slow
def test_the_papers_table_is_on_the_papers_plant_and_ges_beside_it(tmp_path):
    """By default both plants: the paper's in DIR/, GE's in DIR/ge/ and beside it in table1.md
    and table1.json, its summary the same run's (a plant beside runs the table only)."""
    res = run_table1_cli(tmp_path, "--scenarios", "2", "--seed", "2", "--table-only")
    ge = json.loads((tmp_path / "ge" / "table1.json").read_text())
    assert res["plant"] == "paper" and res["speed_control"] == "static"
    assert ge["plant"] == "ge" and ge["speed_control"] == "ge"
    assert res["beside"]["ge"]["summary"] == ge["summary"]      # the same table, not a second run's
    assert "data_efficiency" not in res["summary"]["sdmd"]      # --table-only
    md = (tmp_path / "table1.md").read_text()
    assert md.index("speed_control static") < md.index("## Beside it: Table I on GE's speed controller") \
        < md.index("speed_control ge")
    assert (tmp_path / "ge" / "fig9_rmse_per_scenario.png").stat().st_size > 10_000


@pytest.mark.slow
def test_outputs_and_keys(table1):
    out, res = table1
    assert (out / "table1.md").read_text().startswith("On the paper's plant")
    assert (out / "fig9_rmse_per_scenario.png").stat().st_size > 10_000
    assert (out / "fig_control_questions.png").stat().st_size > 10_000
    s = res["summary"]
    assert s["sdmd"]["dim"] == 5 and s["edmd"]["dim"] == 101
    assert len(res["per_scenario"]) == 100
    for name in ("sdmd", "sdmd_inverse", "edmd", "sdmd_multistep", "arx"):
        lo = s[name]["lift_once"]
        assert lo["mean_step_rms_pu"] == pytest.approx(lo["mean_rmse_pu"] / 10.0)
        # the control questions (issue 15): skill against holding omega, and the input gain
        skill = [1 - r[name]["lift_once"] / r["persistence"]["lift_once"] for r in res["per_scenario"]]
        assert s[name]["skill_vs_persistence"]["median"] == pytest.approx(float(np.median(skill)))
        assert set(s[name]["gain_error"]) == {"1s", "5s", "10s"}
        assert all(s[name]["gain_error"][t]["n"] > 50 for t in ("1s", "5s", "10s"))
    # the window peer (what one fixed response curve fitted on the window can know)
    for m in ("10min", "2min"):
        assert res["gain_window_peer"][m]["tests"] == (19 if m == "10min" else 4)
        assert all(res["gain_window_peer"][m][t]["n"] > 50 for t in ("1s", "5s", "10s"))
        assert all(set(r["gain_window_peer"][m]) >= {"1s", "5s", "10s", "spread"} for r in res["per_scenario"])


@pytest.mark.slow
def test_the_data_efficiency_and_extrapolation_analyses(tmp_path):
    """Without --table-only: each method refitted on the last 1, 2 and 10 min of history, and
    across mean-wind bands; the 10 min history is the table's own window (the same models, the
    same median skill)."""
    res = run_table1_cli(tmp_path, "--scenarios", "6", "--seed", "2", "--plant", "paper")
    s = res["summary"]
    for name in ("sdmd", "sdmd_inverse", "edmd", "sdmd_multistep", "arx"):
        assert set(s[name]["data_efficiency"]) == {"1min", "2min", "10min"}
        assert s[name]["data_efficiency"]["10min"]["n"] == 6
        for k in ("low_to_high", "high_to_low"):
            e = s[name]["extrapolation"][k]
            assert e["train_scenarios"] > 0 and e["test_scenarios"] > 0 and "median" in e["skill_vs_persistence"]
    assert s["sdmd"]["data_efficiency"]["10min"]["skill_vs_persistence"]["median"] == \
        pytest.approx(s["sdmd"]["skill_vs_persistence"]["median"])
    assert "Median skill vs holding omega with less history" in (tmp_path / "table1.md").read_text()


@pytest.mark.slow
def test_the_arx_on_delays_meets_issue_15s_numbers_on_the_papers_plant(table1):
    """Issue 15's targets (mean skill against holding omega at least 0.5, median gain error below
    10 % at 1, 5 and 10 s) on the paper's plant; on GE's: test_table1_ge.py."""
    _, res = table1
    s = res["summary"]["arx"]
    assert s["skill_vs_persistence"]["mean"] >= 0.5
    assert all(s["gain_error"][t]["median"] < 0.10 for t in ("1s", "5s", "10s"))
    assert sum(s["lags"].values()) == 100 and sum(s["window_steps"].values()) == 100


@pytest.mark.slow
def test_sdmd_meets_the_paper_rmse(table1):
    """Table I's SDMD row on the paper's plant: the paper's 0.082 p.u. at most."""
    _, res = table1
    assert res["plant"] == "paper"
    assert res["summary"]["sdmd"]["lift_once"]["mean_rmse_pu"] <= 0.082


@pytest.mark.slow
def test_the_multistep_fit_predicts_better_than_eq20_and_than_holding_omega(table1):
    """The prediction-error fit minimises the error Table I scores (on the history, not on the
    scored horizon): it must beat eq. (20)'s fit and holding omega there, scenario by scenario
    in the median."""
    _, res = table1
    s = res["summary"]
    assert s["sdmd_multistep"]["lift_once"]["median_rmse_pu"] < s["sdmd"]["lift_once"]["median_rmse_pu"]
    assert s["sdmd_multistep"]["skill_vs_persistence"]["median"] > 0.0


def test_bad_arguments(tmp_path):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--scenarios", "0", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--scenarios" in r.stderr
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--jobs", "0", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--jobs must be at least 1" in r.stderr
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--dither-pu", "-0.1", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--dither-pu" in r.stderr
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--turbine-model", "nrel_5mw", "--plant",
                        "ge", "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "nrel_5mw runs on its own" in r.stderr


def test_the_dither_moves_only_the_history_of_the_same_scenarios():
    """--dither-pu adds a +/- amplitude square wave (levels held 0.5-3 s) to the history's P_ref
    offset; the winds, the dispatch and the predicted horizon are those of the seed."""
    from wfc_ros.tools.table1 import HISTORY_STEPS, draw_scenarios
    a = draw_scenarios(3, seed=2)
    b = draw_scenarios(3, seed=2, dither_pu=0.02)
    np.testing.assert_array_equal(a.v_mps, b.v_mps)
    np.testing.assert_array_equal(a.cap_pu, b.cap_pu)
    np.testing.assert_array_equal(a.dp_pu[HISTORY_STEPS:], b.dp_pu[HISTORY_STEPS:])
    d = b.dp_pu[:HISTORY_STEPS] - a.dp_pu[:HISTORY_STEPS]
    np.testing.assert_allclose(np.abs(d), 0.02, atol=1e-15)
    for j in range(3):                                   # each level held 5-30 steps
        runs = np.diff(np.flatnonzero(np.diff(np.sign(d[:, j]))))
        assert runs.min() >= 5 and runs.max() <= 30


@pytest.mark.slow
def test_table1_per_make_and_whatever_the_processes():
    """--turbine-model nrel_5mw: the NREL 5 MW unit's own plant and fits. Every method's
    figures are the same whatever --jobs (BLAS on one thread everywhere: the multi-step fit's
    Levenberg-Marquardt path follows its last bits)."""
    from wfc_ros.tools.table1 import run_table1
    one, two = run_table1(2, seed=2, turbine_model="nrel_5mw"), run_table1(2, seed=2, jobs=2, turbine_model="nrel_5mw")
    assert one["turbine_model"] == "nrel_5mw" and one["per_scenario"][0]["persistence"]["lift_once"] > 0
    assert np.isfinite(one["summary"]["sdmd_multistep"]["lift_once"]["mean_rmse_pu"])
    for a, b in zip(one["per_scenario"], two["per_scenario"]):
        for key in ("wind_mean_mps", "turbulence_ref", "persistence", "sdmd", "sdmd_inverse", "edmd",
                    "sdmd_multistep"):
            assert json.dumps(a[key]) == json.dumps(b[key])
    assert json.dumps(one["summary"]) == json.dumps(two["summary"])
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--turbine-model", "vestas",
                        "--out", "x"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "invalid choice: 'vestas'" in r.stderr



class _LinearModel:
    """omega_k+1 = a omega_k + b P_k (+ c v_k): a model whose step response is known exactly."""
    def __init__(self, a, b):
        self.a, self.b = a, b

    def predict_at(self, omega, p_ref, v, k0, u, relift=False):
        out, x = [], omega[k0]
        for p, _ in u:
            x = self.a * x + self.b * p
            out.append(x)
        return np.array(out)


def test_gain_error_against_a_plant_whose_gain_is_known():
    """The plant x+ = 0.99 x - 0.01 P: its response to a P step dp is -dp (1 - 0.99^k). The
    exact model scores 0 at 1, 5 and 10 s; one with twice the input gain scores 100 %. The same
    plant as an ARX model on its delays (one delay, no wind term) scores 0 by the same path."""
    from wfc_ros.core.arx import ArxModel
    from wfc_ros.tools.table1 import gain_errors, model_step_response
    u = np.column_stack([np.full(100, 0.6), np.full(100, 9.0)])
    k = np.arange(1, 101)
    plant_dw = -0.05 * (1 - 0.99 ** k)
    w, p, v = np.array([1.0]), np.array([0.6]), np.array([9.0])
    step = lambda m: gain_errors(model_step_response(m, w, p, v, 0, u, 0.05), plant_dw)  # noqa: E731
    exact, double = step(_LinearModel(0.99, -0.01)), step(_LinearModel(0.99, -0.02))
    arx = step(ArxModel(1, np.array([0.99]), np.zeros(1), np.array([-0.01]), 0.0))
    assert set(exact) == {"1s", "5s", "10s"}
    for t in exact:
        assert exact[t] == pytest.approx(0.0, abs=1e-12) and double[t] == pytest.approx(1.0, rel=1e-9)
        assert arx[t] == pytest.approx(0.0, abs=1e-12)
    # a plant that does not move (pitch holding the speed) is not scored
    assert gain_errors(model_step_response(_LinearModel(0.99, -0.01), w, p, v, 0, u, 0.05),
                       np.zeros(100))["1s"] is None


def test_the_window_peer_scores_the_windows_mean_plant_response():
    """The window peer's answer is the mean of the window's responses per pu of step: responses
    of r and 3 r (one test a step down) average to 2 r, which scores 0 against an end response of
    2 r and 50 % against 4 r; their spread is std / |mean| = 0.5. Only the tests within the last
    2 min count for the 2 min window."""
    from wfc_ros.tools.table1 import HISTORY_STEPS, HORIZON_STEPS, gain_window_points, window_gain_errors
    pts = gain_window_points()
    assert pts[0] == HISTORY_STEPS - 1 - 300 and len(pts) == 19
    assert all(k >= 0 and k + HORIZON_STEPS <= HISTORY_STEPS for k in pts)
    k0 = HISTORY_STEPS - 1
    r = -(1 - 0.99 ** np.arange(1, 101))[:, None]          # per pu of step, one unit
    dw = {k0 - 300: 0.05 * r, k0 - 600: -0.05 * 3 * r, k0 - 3000: 0.05 * 100 * r}
    dp = {k0 - 300: np.array([0.05]), k0 - 600: np.array([-0.05]), k0 - 3000: np.array([0.05])}
    (row,) = window_gain_errors(dw, dp, 0.05 * 2 * r, np.array([0.05]), k0)
    assert row["2min"]["tests"] == 2 and row["10min"]["tests"] == 3
    for t in ("1s", "5s", "10s"):
        assert row["2min"][t] == pytest.approx(0.0, abs=1e-12)
        assert row["2min"]["spread"][t] == pytest.approx(0.5)
        assert row["10min"][t] == pytest.approx((104 / 3 - 2) / 2)
    (row,) = window_gain_errors(dw, dp, -0.05 * 4 * r, np.array([-0.05]), k0)
    assert row["2min"]["1s"] == pytest.approx(0.5)


def test_the_plants_step_response_starts_as_its_inertia():
    """In the first second a P_ref step dp decelerates the rotor by about dp / (2 H omega) per
    second (H = H_R + H_G; the converter lag and the speed-dependent aerodynamics are slower)."""
    import copy as _copy
    from sim_nodes.dfig import DfigParams, TurbineArray
    from wfc_ros.tools.table1 import plant_step_response
    p = DfigParams()
    arr = TurbineArray(p, 1).init_steady_state(np.array([8.0]))
    v = np.full((10, 1), 8.0)
    dw = plant_step_response(_copy.deepcopy(arr), v, np.full((10, 1), float(arr.p_e[0])), np.array([0.05]))
    expected = -0.05 * 1.0 / (2 * (p.h_turbine_s + p.h_generator_s) * arr.omega_r[0])
    assert dw[-1, 0] == pytest.approx(expected, rel=0.15)


def test_simulate_dispatch_records_the_units_own_values_without_changing_them():
    """record fills the named TurbineArray attributes before each step; the run is the same."""
    from sim_nodes.dfig import DfigParams
    from wfc_ros.tools.table1 import simulate_dispatch
    v = np.column_stack([np.full(200, 8.0), np.full(200, 16.0)])
    zero, one = np.zeros_like(v), np.ones_like(v)
    rec = {"theta": None, "omega_r": None}
    w, p = simulate_dispatch(DfigParams(), v, zero, one, record=rec)
    w0, p0 = simulate_dispatch(DfigParams(), v, zero, one)
    assert np.array_equal(w, w0) and np.array_equal(p, p0)
    assert np.array_equal(rec["omega_r"], w)              # omega is recorded before each step too
    assert rec["theta"].shape == (200, 2)
    assert np.all(rec["theta"][:, 0] == 0.0) and np.all(rec["theta"][:, 1] > 1.0)  # pitch above rated only
