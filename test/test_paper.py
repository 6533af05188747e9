"""`wfc paper` (= make run): Tables II and III on the paper's plant against the paper's numbers,
through the ROS graph and equal to the same cores in-process; GE's speed controller beside them
in the same report, and the figures (in-process: the graph path is the same for both plants)."""
import json
import subprocess
import sys

import pytest


def wfc_paper(out, *extra):
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "paper", *extra, "--out", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_graph")
    return out, wfc_paper(out, "--plant", "paper")


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_in_process")
    return out, wfc_paper(out, "--in-process")


def row(rows, plant, policy, kdf):
    (r,) = [x for x in rows if (x["plant"], x["policy"], x["kdf_pu_per_hz"]) == (plant, policy, kdf)]
    return r


@pytest.mark.graph
def test_the_papers_nadirs_on_the_papers_plant_through_the_graph(graph):
    """The paper's nadirs (section IV.B), within its 0.05 Hz, through the graph on the paper's
    Section II plant (config/paper_case.yaml): MPPT 49.3, droop and MPC 49.7 at K_df 0.2, MPC
    49.75 at K_df 0.3."""
    _, rows = graph
    assert all(x["path"] == "ros-graph" for x in rows)
    assert row(rows, "paper", "mppt", 0.2)["nadir_hz"] == pytest.approx(49.3, abs=0.05)
    assert row(rows, "paper", "droop", 0.2)["nadir_hz"] == pytest.approx(49.7, abs=0.05)
    assert row(rows, "paper", "mpc", 0.2)["nadir_hz"] == pytest.approx(49.7, abs=0.05)
    assert row(rows, "paper", "mpc", 0.3)["nadir_hz"] == pytest.approx(49.75, abs=0.05)


@pytest.mark.graph
@pytest.mark.parametrize("kdf", [0.2, 0.3])
def test_the_mpc_at_most_local_droops_gamma_and_the_requirement_every_step(graph, both, kdf):
    """On both plants: the MPC's gamma is at most local droop's, it delivers the droop
    requirement at every step with no fallback, and its nadir is droop's within 0.05 Hz."""
    for plant, rows in (("paper", graph[1]), ("ge", both[1])):
        mpc, droop = row(rows, plant, "mpc", kdf), row(rows, plant, "droop", kdf)
        g = "rotor_speed_distortion_pu_per_s"
        assert mpc[g] <= droop[g]
        assert mpc["mpc"]["steps"] >= 100 and mpc["mpc"]["fallbacks"] == 0
        assert mpc["mpc"]["max_droop_tracking_error_pu"] < 1e-6
        assert abs(mpc["nadir_hz"] - droop["nadir_hz"]) <= 0.05


@pytest.mark.graph
def test_the_report_gives_both_plants_every_target_and_the_figures(graph, both):
    out, rows = both
    md = (out / "results.md").read_text()
    assert {(x["plant"], x["policy"], x["kdf_pu_per_hz"]) for x in rows} == {
        (pl, p, k) for pl in ("paper", "ge") for p in ("mppt", "mpc", "droop") for k in (0.2, 0.3)}
    paper_at, ge_at = md.index("## On the paper's plant"), md.index("## On GE's speed controller")
    assert paper_at < ge_at and md.count("Table II: K_df = 0.2") == 2 and md.count("Table III: K_df = 0.3") == 2
    # every target stated met or missed, from the measured rows (not a fixed text)
    for plant, at in (("paper", paper_at), ("ge", ge_at)):
        for label, r, paper in (("MPPT nadir", row(rows, plant, "mppt", 0.2), 49.3),
                                ("local droop nadir at K_df 0.2", row(rows, plant, "droop", 0.2), 49.7),
                                ("MPC nadir at K_df 0.2", row(rows, plant, "mpc", 0.2), 49.7),
                                ("MPC nadir at K_df 0.3", row(rows, plant, "mpc", 0.3), 49.75)):
            met = "yes" if abs(r["nadir_hz"] - paper) <= 0.05 else "no"
            assert md.find(f"| {label}: {paper} +/- 0.05 Hz | {r['nadir_hz']:.3f} Hz | {met} |", at) > 0
    # GE's torque loop takes the droop offset back: less is delivered at 5 s, the nadir is lower
    p, g = row(rows, "paper", "droop", 0.2), row(rows, "ge", "droop", 0.2)
    assert g["delivered_ratio_5s"] < p["delivered_ratio_5s"] and g["nadir_hz"] < p["nadir_hz"]
    assert f"Local droop's nadir is {g['nadir_hz']:.3f} Hz there, against {p['nadir_hz']:.3f} Hz" in md
    # the set of Figs. 11-20 on the paper's plant and, per K_df, the response on both plants
    pngs = sorted(x.name for x in out.glob("fig_*.png"))
    assert len(pngs) == 12 and all((out / x).stat().st_size > 5000 for x in pngs)
    assert {"fig_response_kdf0.2.png", "fig_response_kdf0.3.png"} <= set(pngs)
    assert all(f"![{x}]({x})" in md for x in pngs)  # one report, figures embedded
    gout, _ = graph   # through the graph: the paper's plant, each run recorded
    assert "## On the paper's plant" in (gout / "results.md").read_text()
    assert all((gout / f"{pol}_kdf{k}" / "bag").is_dir() for pol in ("mpc", "droop") for k in (0.2, 0.3))


@pytest.mark.graph
def test_the_graph_equals_in_process(graph, both):
    """Every row of the report through the graph equals the in-process run of the same cores."""
    _, rows = graph
    for x in rows:
        y = row(both[1], x["plant"], x["policy"], x["kdf_pu_per_hz"])
        assert x["path"] == "ros-graph" and y["path"] == "in-process"
        assert abs(x["nadir_hz"] - y["nadir_hz"]) < 1e-6
        assert x["rotor_speed_distortion_pu_per_s"] == pytest.approx(y["rotor_speed_distortion_pu_per_s"], rel=1e-6)
