"""Table I on GE's speed controller (issue 15's measurements): 100 scenarios of seed 1, the
table only (`wfc table1 --plant ge --table-only`)."""
import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def table1_ge(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1_ge")
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "table1", "--scenarios", "100", "--seed", "1",
                        "--plant", "ge", "--table-only", "--jobs", "1", "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    return out, json.loads((out / "table1.json").read_text())


@pytest.mark.slow
def test_the_arx_on_delays_meets_issue_15s_numbers_on_this_make(table1_ge):
    """Issue 15's targets on Table I's scenarios (GE 1.5 MW, seed 1, the evaluation seed): mean
    skill against holding omega at least 0.5, and a median gain error below 10 % at 1, 5 and
    10 s. Its window and delays are chosen per history, among the candidates of arx.py."""
    _, res = table1_ge
    assert res["plant"] == "ge" and res["speed_control"] == "ge"
    s = res["summary"]["arx"]
    assert s["skill_vs_persistence"]["mean"] >= 0.5
    assert all(s["gain_error"][t]["median"] < 0.10 for t in ("1s", "5s", "10s"))
    assert sum(s["lags"].values()) == 100 and sum(s["window_steps"].values()) == 100
    assert set(s["lags"]) <= {"5", "10", "20"}


@pytest.mark.slow
def test_the_arx_is_of_the_pitch_regime_at_the_test_and_the_split_is_reported(table1_ge):
    """The ARX is fitted on the rows of the latest sample's pitch regime (arx.select_arx, '' where
    too few rows of it); the gain error is also given split by the pitch loop at the test's step,
    for every method and the window peer, and the split covers every scored scenario (GE's
    speed controller, where issue 15 measured it)."""
    _, res = table1_ge
    per = res["per_scenario"]
    for r in per:
        assert r["arx"]["regime"] in ("", "pitch_on" if r["pitch_on"] else "pitch_off")
    assert sum(bool(r["arx"]["regime"]) for r in per) >= 90
    for name in ("sdmd", "sdmd_inverse", "edmd", "sdmd_multistep", "arx"):
        s = res["summary"][name]
        for t in ("1s", "5s", "10s"):
            assert sum(s["gain_error_by_pitch"][g][t]["n"] for g in ("pitch_off", "pitch_on")) == s["gain_error"][t]["n"]
    assert all(res["summary"]["arx"]["gain_error_by_pitch"]["pitch_off"][t]["median"] < 0.10 for t in ("1s", "5s", "10s"))
    for m in ("10min", "2min"):   # the peer as a whole, and from the tests of the step's own regime
        for name in ("by_pitch", "same_pitch_by_pitch"):
            assert set(res["gain_window_peer"][m][name]) == {"pitch_off", "pitch_on"}
        for r in per:
            same = r["gain_window_peer"][f"{m}_same_pitch"]
            assert 0 <= same["tests"] <= r["gain_window_peer"][m]["tests"]


