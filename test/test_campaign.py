"""`wfc campaign` (issue 14): its files, the contract keys of campaign.json, the statistics,
and its refusals, on a small spec."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT

SPEC = ROOT / "test" / "data" / "campaign_small.yaml"
CONTRACT_METRICS = ("nadir_hz", "nadir_time_s", "max_rocof_hz_per_s", "qss_frequency_hz", "second_dip_hz",
                    "settling_time_s", "rotor_speed_distortion_pu_per_s", "min_rotor_speed_pu",
                    "energy_not_produced_mwh", "max_droop_tracking_error_pu", "fallbacks",
                    "delivered_ratio_5s", "delivered_ratio_10s", "delivered_ratio_30s",
                    "rotor_speed_distortion_detrended_pu_per_s")


def wfc(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    r = wfc("campaign", SPEC, "--seeds", 2, "--jobs", 2, "--out", out)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "[campaign] seed" in r.stderr             # progress
    return out, json.loads((out / "campaign.json").read_text())


@pytest.mark.slow
def test_files_and_contract_keys(campaign):
    out, res = campaign
    assert (out / "campaign.md").read_text().startswith("# Campaign")
    assert (out / "box_under_15s.png").stat().st_size > 10_000
    for policy in ("mppt", "droop", "mpc"):
        for k in CONTRACT_METRICS:
            stat = res["results"]["under_15s"][policy][k]
            assert set(stat) == {"mean", "ci95", "n"}, (policy, k)
    for k in CONTRACT_METRICS:
        assert set(res["paired"]["under_15s"]["mpc_vs_droop"][k]) == {"mean_diff", "ci95", "n"}
    assert len(res["runs"]) == 6 and {r["seed"] for r in res["runs"]} == {1, 2}


@pytest.mark.slow
def test_statistics_are_those_of_the_runs(campaign):
    _, res = campaign
    runs = {(r["policy"], r["seed"]): r for r in res["runs"]}
    x = [runs[("droop", s)]["nadir_hz"] for s in (1, 2)]
    stat = res["results"]["under_15s"]["droop"]["nadir_hz"]
    half = 12.706 * np.std(x, ddof=1) / math.sqrt(2)            # Student t, 1 degree of freedom
    assert stat["n"] == 2 and stat["mean"] == pytest.approx(np.mean(x))
    assert stat["ci95"] == pytest.approx([np.mean(x) - half, np.mean(x) + half], rel=1e-4)
    d = [runs[("mpc", s)]["rotor_speed_distortion_pu_per_s"] - runs[("droop", s)]["rotor_speed_distortion_pu_per_s"]
         for s in (1, 2)]
    assert res["paired"]["under_15s"]["mpc_vs_droop"]["rotor_speed_distortion_pu_per_s"]["mean_diff"] == \
        pytest.approx(np.mean(d))
    # undefined metrics are left out, not counted as zero: MPPT has no MPC fallbacks
    assert res["results"]["under_15s"]["mppt"]["fallbacks"]["n"] == 0


@pytest.mark.slow
def test_the_reserve_and_the_mpc_in_the_runs(campaign):
    _, res = campaign
    r = res["results"]["under_15s"]
    assert r["droop"]["nadir_hz"]["mean"] > r["mppt"]["nadir_hz"]["mean"] + 0.3
    assert r["mpc"]["fallbacks"]["mean"] == 0 and r["mpc"]["max_droop_tracking_error_pu"]["mean"] < 1e-9
    assert r["droop"]["energy_not_produced_mwh"]["mean"] > 0


def wfc_here(capsys, *args):
    """The CLI in this process, for checks that refuse before anything runs: (exit code, stderr)."""
    from wfc_ros.tools.cli import main
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:   # argparse's own refusals
        code = exc.code
    return code, capsys.readouterr().err


def test_bad_specs_and_arguments(tmp_path, capsys, monkeypatch):
    r = wfc("campaign", tmp_path / "missing.yaml", "--out", tmp_path)   # the entry point, once
    assert r.returncode == 2 and "cannot read the spec" in r.stderr
    monkeypatch.chdir(ROOT)
    bad = tmp_path / "bad.yaml"
    for text, expect in [
            ("policies: [mppt, fuzzy]\nscenarios: {a: {file: config/paper_case.yaml}}\n", "unknown policies ['fuzzy']"),
            ("scenarios: {a: {file: config/nope.yaml}}\n", "no file config/nope.yaml"),
            ("scenarios: {a: {file: config/paper_case.yaml, mpc: {rho_dev: -1}}}\n", "rho_dev"),
            ("scenarios: {a: {file: config/paper_case.yaml}}\ncompare: [[a, b]]\n",
             "compare: each entry is a pair of scenario names"),
            ("scenarios: {a: {file: config/paper_case.yaml, fit_method: newton}}\n",
             "fit_method 'newton'; known: ['paper', 'multistep', 'arx']")]:
        bad.write_text(text)
        code, err = wfc_here(capsys, "campaign", bad, "--out", tmp_path)
        assert code == 2 and expect in err, (text, err)
    code, err = wfc_here(capsys, "campaign", SPEC, "--seeds", 0, "--out", tmp_path)
    assert code == 2 and "--seeds" in err


@pytest.mark.slow
def test_a_scenarios_fit_method_chooses_the_mpcs_models(tmp_path, monkeypatch):
    """fit_method: multistep refines the MPC's pre-run models by the multi-step fit; the models
    are fitted once per plant and method, and the MPC runs on them."""
    import wfc_ros.tools.history as history
    from wfc_ros.tools.campaign import load_spec, run_seed
    spec = tmp_path / "spec.yaml"
    # the identity of ls and ls_again is the models', not the machine's: the MPC's wall-clock
    # budget at its upper bound, so that a loaded core's late solve is no fallback
    body = ("file: config/damped_grid.yaml, reserve_pu: 0.1, mpc: {rho_dev: 30.0, time_budget_s: 1.0}, "
            "set: {load_step_pu: 0.05, duration_s: 15.0}")
    spec.write_text(f"history_s: 120\npolicies: [mpc]\nscenarios:\n  ls: {{{body}}}\n"
                    f"  ms: {{{body}, fit_method: multistep}}\n  ls_again: {{{body}}}\n")
    calls, fit = [], history.history_models
    monkeypatch.setenv("WFC_MODEL_CACHE", "off")    # every fit counted, none read from the cache
    monkeypatch.setattr(history, "history_models", lambda *a, **k: calls.append(k["method"]) or fit(*a, **k))
    rows = {r["scenario"]: r for r in run_seed(load_spec(spec), 1)}
    assert calls == ["paper", "multistep"]                   # ls_again reuses ls's models
    assert rows["ls"]["rotor_speed_distortion_pu_per_s"] == rows["ls_again"]["rotor_speed_distortion_pu_per_s"]
    assert rows["ms"]["rotor_speed_distortion_pu_per_s"] != rows["ls"]["rotor_speed_distortion_pu_per_s"]
    assert rows["ms"]["fallbacks"] == 0


def test_arx_pre_run_models_and_their_sign_rule(monkeypatch):
    """fit_method arx gives each group its ARX; an ARX unfit for control (here more P_ref
    speeds the rotor up) is replaced by fit_for_control's SDMD model, with a
    warning (the MPC takes mixed models: test_mpc.py)."""
    import wfc_ros.core.arx as arx
    import wfc_ros.tools.history as history
    from wfc_ros.core.arx import ArxModel
    from wfc_ros.core.sdmd import SdmdModel
    real = arx.select_arx
    calls = []

    def flip_group_1(w, p, v, dt_s, pitch_deg, for_control):
        assert for_control      # the best candidate that slows the rotor (test_arx.py) ...
        m, scores = real(w, p, v, dt_s=dt_s, pitch_deg=pitch_deg, for_control=True)
        calls.append(pitch_deg.shape == w.shape)
        if len(calls) == 1:     # ... the first group's model turned around after it: caught still
            m.b = -m.b
        return m, scores
    monkeypatch.setattr(arx, "select_arx", flip_group_1)
    from wfc_ros.tools.scenarios import load_scenario
    sc = load_scenario("config/damped_grid.yaml", {"seed": 3, "reserve_pu": 0.1})
    with pytest.warns(UserWarning, match="group 1 unit 0: the ARX: 0.5 s response .* SDMD model instead"):
        models = history.history_models(sc, 120.0, method="arx")
    assert isinstance(models[1][0], SdmdModel)
    assert all(isinstance(models[g][0], ArxModel) and models[g][0].step_response_10s < 0 for g in (2, 3))
    assert calls == [True] * 3   # each fitted with its history's blade pitch (the ARX's regime)
    with pytest.raises(ValueError, match="unknown fit method 'newton'"):
        history.history_models(sc, 120.0, method="newton")


def test_two_scenarios_compared_paired_by_seed():
    """compare: a grid against its equivalent, per policy and paired by seed (a minus b), and
    each policy effect in both with its sign (synthetic rows with known differences)."""
    from wfc_ros.tools.campaign import compare_scenarios, markdown
    rows = []
    for seed in (1, 2, 3):
        for name, off in (("a", 0.0), ("b", 0.01 * seed)):
            for pol, nadir in (("mppt", 49.3), ("droop", 49.5), ("mpc", 49.51)):
                rows.append({"scenario": name, "policy": pol, "seed": seed, "nadir_hz": nadir - off,
                             "rotor_speed_distortion_pu_per_s": 1e-3, "nadir_time_s": 2.0,
                             "max_rocof_hz_per_s": None, "qss_frequency_hz": None})
    c = compare_scenarios(rows, "a", "b", ["mppt", "droop", "mpc"])
    assert c["mppt"]["nadir_hz"]["mean_diff"] == pytest.approx(0.02)
    assert c["mppt"]["nadir_hz"]["max_abs_diff"] == pytest.approx(0.03) and c["mppt"]["nadir_hz"]["n"] == 3
    assert c["droop"]["max_rocof_hz_per_s"]["n"] == 0
    e = c["effects"]["mpc_vs_droop"]["nadir_hz"]
    assert e["a"] == pytest.approx(0.01) and e["b"] == pytest.approx(0.01) and e["same_sign"] is True
    spec = {"path": "x.yaml", "kdf_pu_per_hz": 0.2, "compare": [["a", "b"]]}
    md = markdown({"results": {}, "paired": {}, "compare": {"a_vs_b": c}}, spec,
                  {"seeds": 3, "path": "in-process", "wall_s": 1.0})
    assert "## a against b (paired by seed, a minus b)" in md and "| mpc - droop | `nadir_hz` |" in md


def test_the_reserve_policy_holds_the_reserve_without_support_and_is_paired():
    """reserve: the scenario's reserve, local MPPT mode (the deloaded order, no droop); droop
    and the MPC are paired against it by seed (synthetic rows with known differences)."""
    from wfc_ros.tools.campaign import METRICS, _policy_overrides, summarise
    scen = {"set": {"load_step_pu": 0.05}, "reserve_pu": 0.1}
    o = _policy_overrides("reserve", scen, 3, 0.2)
    assert o["reserve_pu"] == 0.1 and o["control_mode"] == "mppt" and o["load_step_pu"] == 0.05
    assert _policy_overrides("mppt", scen, 3, 0.2)["reserve_pu"] == 0.0
    rows = []
    for seed in (1, 2, 3):
        for pol, g in (("reserve", 1.0e-3), ("droop", 1.2e-3 + 1e-5 * seed), ("mpc", 1.1e-3)):
            rows.append({"scenario": "u", "policy": pol, "seed": seed, **{k: None for k in METRICS},
                         "rotor_speed_distortion_pu_per_s": g})
    spec = {"scenarios": {"u": {}}, "policies": ["reserve", "droop", "mpc"]}
    p = summarise(rows, spec)["paired"]["u"]
    assert set(p) == {"mpc_vs_droop", "droop_vs_reserve", "mpc_vs_reserve"}
    g = "rotor_speed_distortion_pu_per_s"
    assert p["droop_vs_reserve"][g]["mean_diff"] == pytest.approx(2.2e-4)
    assert p["mpc_vs_reserve"][g]["mean_diff"] == pytest.approx(1.0e-4)
    assert p["mpc_vs_droop"][g]["mean_diff"] == pytest.approx(-1.2e-4) and p["mpc_vs_droop"][g]["n"] == 3
    assert "droop_vs_reserve" not in summarise(rows, {**spec, "policies": ["droop", "mpc"]})["paired"]["u"]


@pytest.mark.graph
def test_the_same_spec_through_the_graph(tmp_path):
    """--graph runs every run as ROS nodes; the plant is the in-process one, so local droop
    gives the same numbers both ways. The MPC also runs on ARX models through the graph: the
    identification node loads and publishes them (KoopmanModel, method arx)."""
    spec = ROOT / "test" / "data" / "campaign_graph.yaml"
    r = wfc("campaign", spec, "--seeds", 1, "--graph", "--out", tmp_path / "g")
    assert r.returncode == 0, r.stderr[-3000:]
    g = json.loads((tmp_path / "g" / "campaign.json").read_text())
    assert g["meta"]["path"] == "ros-graph" and len(g["runs"]) == 4
    r = wfc("campaign", spec, "--seeds", 1, "--jobs", 1, "--out", tmp_path / "i")
    assert r.returncode == 0, r.stderr[-3000:]
    i = json.loads((tmp_path / "i" / "campaign.json").read_text())
    gd, id_ = (next(x for x in res["runs"] if x["policy"] == "droop") for res in (g, i))
    assert gd["nadir_hz"] == pytest.approx(id_["nadir_hz"], abs=1e-9)
    for name in ("under_3s", "under_3s_arx"):
        gm = next(x for x in g["runs"] if x["policy"] == "mpc" and x["scenario"] == name)
        assert gm["fallbacks"] == 0 and gm["max_droop_tracking_error_pu"] < 1e-9
    run = tmp_path / "g" / "graph_runs" / "under_3s_arx_mpc_seed1"
    assert json.loads((run / "models" / "group_1.json").read_text())["format"] == "wfc_ros.arx/1"
    assert "initial arx model" in (run / "logs" / "identification.log").read_text()


@pytest.mark.parametrize("spec", sorted([*(ROOT / "config" / "campaigns").glob("*.yaml"),
                                         *(ROOT / "experiments").glob("*/*.yaml")]), ids=lambda p: p.name)
def test_every_shipped_spec_loads(spec):
    """The specs docs/ and experiments/ run are valid: their scenario files exist, their policies
    and MPC parameters are known."""
    from wfc_ros.tools.campaign import load_spec
    s = load_spec(spec)
    assert s["scenarios"] and s["policies"]


@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_same_campaign(campaign, tmp_path):
    """--scheduler local:2 (a LocalCluster of two workers): campaign.json equals --jobs 2's
    but for the timing fields and meta.scheduler, which says where it ran."""
    pytest.importorskip("distributed")
    from wfc_ros.tools.campaign import without_timing
    _, res = campaign
    r = wfc("campaign", SPEC, "--seeds", 2, "--scheduler", "local:2", "--out", tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "runs: 6 done, 0 failed, 0 remaining" in r.stderr      # the progress bar's last line
    dask = json.loads((tmp_path / "campaign.json").read_text())
    assert dask["meta"]["scheduler"] == {"address": "local:2", "workers": 2}
    assert dask["meta"]["jobs"] == res["meta"]["jobs"] == 2        # --jobs as given (its default here)
    assert without_timing(dask) == without_timing(res)
    assert json.dumps(dask["runs"]) != json.dumps(res["runs"])     # the timings differ, the rest is equal


@pytest.mark.slow
def test_a_failed_run_is_reported_and_loses_nothing_else(tmp_path):
    """A scenario whose file is gone when its runs start (on a Dask worker, and in this
    process): each of its runs is listed with its seed and reason, the other runs are kept."""
    pytest.importorskip("distributed")
    import shutil

    from wfc_ros.tools.campaign import load_spec, run_campaign
    shutil.copy(ROOT / "config" / "damped_grid.yaml", tmp_path / "gone.yaml")
    (tmp_path / "spec.yaml").write_text(
        "history_s: 120\npolicies: [droop]\nscenarios:\n"
        "  ok: {file: " + str(ROOT / "config" / "damped_grid.yaml") + ", set: {duration_s: 3.0}}\n"
        "  gone: {file: gone.yaml, set: {duration_s: 3.0}}\n")
    spec = load_spec(tmp_path / "spec.yaml")
    (tmp_path / "gone.yaml").unlink()
    lines = []
    for scheduler in ("local:2", None):
        res = run_campaign(spec, [1, 2], tmp_path / str(scheduler).replace(":", "_"), jobs=1,
                           scheduler=scheduler, progress=lines.append)
        assert [(r["scenario"], r["seed"]) for r in res["runs"]] == [("ok", 1), ("ok", 2)]
        assert [(f["scenario"], f["policy"], f["seed"]) for f in res["meta"]["failed"]] == \
            [("gone", "droop", 1), ("gone", "droop", 2)]
        assert all("gone.yaml" in f["reason"] for f in res["meta"]["failed"])
        assert res["results"]["ok"]["droop"]["nadir_hz"]["n"] == 2
    assert lines[-1].startswith("[campaign] seed") and "runs: 2 done, 2 failed, 0 remaining" in lines[-1]


def test_bad_schedulers_are_refused_with_a_reason(tmp_path):
    from wfc_ros.tools.executors import SchedulerError, parse_scheduler
    for bad in ("local:0", "local:two", "tcp://host 1"):
        with pytest.raises(SchedulerError, match="--scheduler"):
            parse_scheduler(bad)
    assert parse_scheduler("local:3") == ("local", 3)
    assert parse_scheduler("tcp://10.0.0.5:8786") == ("tcp://10.0.0.5:8786", None)
    r = wfc("campaign", SPEC, "--scheduler", "local:0", "--out", tmp_path)
    assert r.returncode == 2 and "local:N needs N >= 1" in r.stderr
    r = wfc("campaign", SPEC, "--graph", "--scheduler", "local:2", "--out", tmp_path)
    assert r.returncode == 2 and "--scheduler is for the in-process runs" in r.stderr


def test_an_unreachable_scheduler_says_so():
    pytest.importorskip("distributed")
    from wfc_ros.tools.executors import SchedulerError, dask_client
    with pytest.raises(SchedulerError, match="cannot reach the Dask scheduler"):
        dask_client("tcp://127.0.0.1:9", connect_timeout_s=2.0)


@pytest.mark.slow
def test_a_scheduler_at_an_address_runs_the_seeds(tmp_path):
    """--scheduler tcp://HOST:PORT: a `dask scheduler` and a `dask worker` of their own, as on a
    cluster; every process started here is stopped."""
    pytest.importorskip("distributed")
    import socket
    from pathlib import Path
    dask_cli = Path(sys.executable).parent / "dask"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    spec = tmp_path / "spec.yaml"
    spec.write_text("history_s: 120\npolicies: [droop]\nscenarios:\n"
                    "  ok: {file: config/damped_grid.yaml, set: {duration_s: 3.0}}\n")
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([str(dask_cli), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                       "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        r = wfc("campaign", spec, "--seeds", 2, "--scheduler", address, "--out", tmp_path / "out", timeout=300)
        assert r.returncode == 0, r.stderr[-3000:]
        res = json.loads((tmp_path / "out" / "campaign.json").read_text())
        assert res["meta"]["scheduler"] == {"address": address, "workers": 1}
        assert [r["seed"] for r in res["runs"]] == [1, 2] and res["meta"]["failed"] == []
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
