"""`wfc paper`: Tables II and III and the figure set (in-process; the graph path is the
same `wfc run` tested in test_mpc_node.py)."""
import json
import subprocess
import sys


def test_paper_writes_tables_and_figures(tmp_path):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "paper", "--in-process", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    md = (tmp_path / "results.md").read_text()
    assert "Table II: K_df = 0.2" in md and "Table III: K_df = 0.3" in md
    rows = json.loads((tmp_path / "results.json").read_text())
    assert {(x["policy"], x["kdf_pu_per_hz"]) for x in rows} == {
        (p, k) for p in ("mppt", "mpc", "droop") for k in (0.2, 0.3)}
    for x in rows:
        if x["policy"] == "mpc":
            assert x["mpc"]["fallbacks"] == 0 and x["mpc"]["max_droop_tracking_error_pu"] < 1e-6
    pngs = sorted(p.name for p in tmp_path.glob("fig_*.png"))
    # the set of Figs. 11-20 and, per K_df, the response as a TSO meters it
    assert len(pngs) == 12 and all((tmp_path / p).stat().st_size > 5000 for p in pngs)
    assert {"fig_response_kdf0.2.png", "fig_response_kdf0.3.png"} <= set(pngs)
    assert all(f"![{p}]({p})" in md for p in pngs)  # one report, figures embedded
    # the targets, each stated met or missed from the measured rows (not a fixed text)
    assert "## Targets" in md
    mpc02 = next(x for x in rows if x["policy"] == "mpc" and x["kdf_pu_per_hz"] == 0.2)
    met = "yes" if abs(mpc02["nadir_hz"] - 49.7) <= 0.05 else "no"
    assert f"| MPC nadir at K_df 0.2: 49.7 +/- 0.05 Hz | {mpc02['nadir_hz']:.3f} Hz | {met} |" in md
