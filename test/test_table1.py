"""Table I reproduction (issue 3): 100 scenarios, seed 1, the command and its outputs."""
import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def table1(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--scenarios", "100", "--seed", "1",
                        "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    return out, json.loads((out / "table1.json").read_text())


def test_outputs_and_keys(table1):
    out, res = table1
    assert (out / "table1.md").read_text().startswith("Table I")
    assert (out / "fig9_rmse_per_scenario.png").stat().st_size > 10_000
    s = res["summary"]
    assert s["sdmd"]["dim"] == 5 and s["edmd"]["dim"] == 101
    assert len(res["per_scenario"]) == 100
    for name in ("sdmd", "sdmd_inverse", "edmd"):
        lo = s[name]["lift_once"]
        assert lo["mean_step_rms_pu"] == pytest.approx(lo["mean_rmse_pu"] / 10.0)


def test_sdmd_meets_the_paper_rmse(table1):
    _, res = table1
    assert res["summary"]["sdmd"]["lift_once"]["mean_rmse_pu"] <= 0.082


def test_bad_arguments(tmp_path):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--scenarios", "0", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--scenarios" in r.stderr
