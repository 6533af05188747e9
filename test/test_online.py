"""Online models only (issue 32): the identifier starts from nothing, the MPC takes each group's
models as they arrive, a group without one on its local droop share; the same engines in the
graph and in-process."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _online_in_process(scenario="damped_grid.yaml", warmup_s=50.0, duration_s=10.0, **ident):
    from wfc_ros.tools.closed_loop import run_mpc_in_process
    from wfc_ros.tools.scenarios import load_scenario, with_warmup
    sc = with_warmup(load_scenario(ROOT / "config" / scenario, {"duration_s": duration_s, "seed": 3}), warmup_s)
    return run_mpc_in_process(sc, 0.2, {"time_budget_s": 1.0}, model_source="online", ident_values=ident or None)


@pytest.fixture(scope="module")
def online():
    return _online_in_process()


def test_the_qp_starts_within_a_minute_and_groups_wait_on_their_droop_share(online):
    from wfc_ros.core.metrics import mpc_summary
    log, status, ctrl = online
    s = mpc_summary(status, 0.1)
    assert s["first_qp_step_s"] is not None and s["first_qp_step_s"] <= 60.0
    # before its first model a group is on its droop share; the farm never falls back for it
    first = next(r for r in status if not r["fallback"])
    assert all(r["fallback"] and "no model" in r["fallback_reason"] for r in status[:first["step"]])
    partial = [r for r in status if not r["fallback"] and r["groups_on_droop_share"]]
    assert all(abs(r["droop_tracking_error_pu"]) < 1e-9 for r in status if not r["fallback"] and not r["saturated"])
    assert s["first_full_qp_step_s"] is not None and (partial or s["first_full_qp_step_s"] == s["first_qp_step_s"])
    # every model the QP took slows the rotor over 10 s; none was refused (the identifier keeps them)
    responses = ctrl.accepted_responses()
    assert responses and all(r < 0 for _, _, r in responses) and s["models_rejected"] == 0
    assert s["models_accepted"] == len(responses)
    # a model reaches the QP model_apply_delay_s after its newest sample
    assert s["first_qp_step_s"] == pytest.approx(min(t for _, t, _ in responses) + 2.0, abs=0.11)


@pytest.mark.graph
def test_online_through_the_graph_equals_in_process(tmp_path):
    """wfc run --models online: the identification node's models reach the MPC node at the
    same step as in-process, so every P_ref is the same."""
    out = {}
    for path, extra in (("in-process", ["--in-process"]), ("ros-graph", ["--no-bag"])):
        r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--scenario",
                            str(ROOT / "config" / "damped_grid.yaml"), "--policy", "mpc", "--models", "online",
                            "--warmup", "50", "--duration", "10", "--seed", "3", "--mpc-set", "time_budget_s=1.0",
                            "--out", str(tmp_path / path), *extra], capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr[-3000:]
        m = json.loads((tmp_path / path / "metrics.json").read_text())
        with open(tmp_path / path / "timeseries.csv") as fh:
            rows = list(csv.DictReader(fh))
        out[path] = (m, np.array([[float(x[f"g{g}_p_ref_pu"]) for g in (1, 2, 3)] for x in rows]))
    (a, pa), (b, pb) = out["in-process"], out["ros-graph"]
    assert a["warmup_s"] == b["warmup_s"] == 50.0 and a["mpc"]["models"] == "online"
    for k in ("first_qp_step_s", "first_full_qp_step_s", "models_accepted", "models_rejected", "fallbacks"):
        assert a["mpc"][k] == b["mpc"][k], k
    assert a["mpc"]["first_qp_step_s"] <= 60.0
    np.testing.assert_allclose(pa, pb, atol=1e-9)
    assert a["nadir_hz"] == pytest.approx(b["nadir_hz"], abs=1e-9)


def test_a_bad_model_source_or_warmup_is_refused(tmp_path):
    for args, msg in ((["--policy", "droop", "--models", "online"], "--models: the MPC's models need --policy mpc"),
                      (["--policy", "mpc", "--warmup", "-5"], "--warmup: warmup_s must be >= 0")):
        r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", *args, "--in-process",
                            "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and msg in r.stderr, r.stderr
