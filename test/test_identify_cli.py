"""`wfc identify` on CSV history: a user's own data path."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from wfc_ros.core.models import unfit_for_control
from wfc_ros.core.sdmd import SdmdModel
from wfc_ros.tools.table1 import draw_scenarios, simulate


def write_csv(path, t, w, p, v):
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["t_s", "omega_r_pu", "p_ref_pu", "wind_speed_mps"])
        for row in zip(t, w, p, v):
            wr.writerow(row)


@pytest.fixture
def history_csv(tmp_path):
    """A 5 min Table I history of one unit as CSV, and its arrays."""
    sc = draw_scenarios(1, seed=5, steps=3000)
    w, p = simulate(sc)
    f = tmp_path / "hist.csv"
    write_csv(f, np.arange(3000) * 0.1, w[:, 0], p[:, 0], sc.v_mps[:, 0])
    return f, w[:, 0], p[:, 0], sc.v_mps[:, 0]


def run(*args):
    return subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "identify", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_identify_csv_with_bad_rows(tmp_path):
    sc = draw_scenarios(1, seed=5, steps=2000)
    w, p = simulate(sc)
    t = np.arange(2000) * 0.1
    w, p, v = w[:, 0].copy(), p[:, 0].copy(), sc.v_mps[:, 0].copy()
    w[100] = np.nan
    v[200] = -1.0
    t[300] = t[299]
    f = tmp_path / "hist.csv"
    write_csv(f, t, w, p, v)
    out = tmp_path / "m.json"
    r = run(f, "--out", out)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert (rep["rejected_nonfinite"], rep["rejected_wind"], rep["rejected_stamp"]) == (1, 1, 1)
    m = SdmdModel.load(out)
    assert m.alpha == rep["alpha"] and m.n_samples > 1000


def test_identify_errors_are_clear(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t_s,omega\n0,1\n")
    r = run(f)
    assert r.returncode == 2 and "missing column 'omega_r_pu'" in r.stderr
    r = run(tmp_path / "nope.csv")
    assert r.returncode == 2 and "cannot read" in r.stderr


@pytest.mark.slow
def test_identify_method_by_validation(tmp_path, history_csv):
    f = history_csv[0]
    out = tmp_path / "m.json"
    r = run(f, "--method", "auto", "--out", out)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    scores = rep["method_scores"]
    assert set(scores) == {"paper", "multistep"} and rep["method"] == min(scores, key=scores.get)
    assert SdmdModel.load(out).method == rep["method"]
    r = run(f, "--method", "multistep", "--out", out)
    assert r.returncode == 0 and json.loads(r.stdout)["method"] == "multistep" and "method_scores" not in r.stdout
    # whether the MPC may optimise through it is said, on stdout and, if not, on stderr
    unfit = json.loads(r.stdout)["unfit_for_control"]
    assert unfit == unfit_for_control(SdmdModel.load(out))
    assert (f"is unfit for the MPC: {unfit}" in r.stderr) == bool(unfit)
    r = run(f, "--method", "newton")
    assert r.returncode == 2 and "invalid choice: 'newton'" in r.stderr


def test_identify_an_arx_for_the_mpc_and_the_node(tmp_path, history_csv):
    """--method arx writes the ARX on delays in its own format, which the identification node and
    the MPC node load as initial_model_files (models.load_model); a window too short says so."""
    from wfc_ros.core.arx import ArxModel
    from wfc_ros.core.models import load_model
    f, w, p, v = history_csv
    out = tmp_path / "arx.json"
    r = run(f, "--method", "arx", "--out", out)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    m = load_model(out)
    assert isinstance(m, ArxModel) and rep["method"] == "arx" and rep["lags"] == m.lags in (5, 10, 20)
    assert rep["step_response_10s_pu_per_pu"] == pytest.approx(m.step_response_10s)
    assert rep["unfit_for_control"] == unfit_for_control(m)
    write_csv(f, np.arange(300) * 0.1, w[:300], p[:300], v[:300])
    r = run(f, "--method", "arx", "--out", out)
    assert r.returncode == 2 and "cannot fit" in r.stderr and "too short" in r.stderr


def test_identify_arx_takes_the_recorded_pitch_when_there_is_one(tmp_path, history_csv):
    """A pitch_deg column gives the ARX its pitch regime (here the pitch never leaves fine pitch:
    every row is of the latest sample's regime, pitch_off); a non-finite pitch in the segment,
    or no such column, fits all rows ("all")."""
    f, w, p, v = history_csv
    out = tmp_path / "arx.json"
    for pitch, want in ((np.zeros(3000), "pitch_off"), (np.r_[np.zeros(2999), np.nan], "all")):
        g = tmp_path / "pitch.csv"
        with open(g, "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["t_s", "omega_r_pu", "p_ref_pu", "wind_speed_mps", "pitch_deg"])
            wr.writerows(zip(np.arange(3000) * 0.1, w, p, v, pitch))
        r = run(g, "--method", "arx", "--out", out)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["pitch_regime"] == want
    r = run(f, "--method", "arx", "--out", out)
    assert json.loads(r.stdout)["pitch_regime"] == "all"
