"""The paper's baseline results (Fig. 11, section IV.B), in-process."""
import pytest

from sim_nodes.farm import FarmSim
from wfc_ros.tools.scenarios import load_scenario
from wfc_ros.core.metrics import run_metrics


def metrics(paper_case, **overrides):
    sc = load_scenario(paper_case, overrides)
    return run_metrics(FarmSim(sc).run(sc.grid["duration_s"]))


@pytest.fixture(scope="module")
def runs():
    from conftest import PAPER_CASE
    return {
        "mppt": metrics(PAPER_CASE, control_mode="mppt"),
        "droop0.2": metrics(PAPER_CASE, control_mode="droop", kdf_pu_per_hz=0.2),
        "droop0.3": metrics(PAPER_CASE, control_mode="droop", kdf_pu_per_hz=0.3),
    }


def test_mppt_nadir(runs):
    assert runs["mppt"]["nadir_hz"] == pytest.approx(49.3, abs=0.05)


def test_droop_lifts_the_nadir(runs):
    assert runs["droop0.2"]["nadir_hz"] > runs["mppt"]["nadir_hz"]


def test_droop_nadir_is_the_papers_on_the_papers_plant_and_lower_on_ges(runs, paper_case):
    """The paper's local-droop nadir (49.7 Hz) holds on the paper's Section II plant, which the
    paper's case selects (speed_control static). On GE's speed controller the torque loop takes
    the droop offset back within seconds and the nadir is lower (docs/results.md)."""
    assert runs["droop0.2"]["nadir_hz"] == pytest.approx(49.7, abs=0.05)
    ge = metrics(paper_case, control_mode="droop", speed_control="ge")
    assert ge["nadir_hz"] < runs["droop0.2"]["nadir_hz"] - 0.1


def test_higher_droop_gain_higher_nadir(runs):
    assert runs["droop0.3"]["nadir_hz"] > runs["droop0.2"]["nadir_hz"]


def test_metrics_keys(runs):
    for k in ("nadir_hz", "nadir_time_s", "rotor_speed_distortion_pu_per_s"):
        assert k in runs["mppt"]
    assert runs["mppt"]["nadir_time_s"] > 0.5  # after the load step


def test_same_seed_same_run(paper_case):
    a = metrics(paper_case, control_mode="droop", seed=5)
    b = metrics(paper_case, control_mode="droop", seed=5)
    c = metrics(paper_case, control_mode="droop", seed=6)
    assert a == b
    assert a["nadir_hz"] != c["nadir_hz"]


def test_per_turbine_mode_150_units(paper_case):
    sc = load_scenario(paper_case, {"per_turbine": True, "control_mode": "droop"})
    sim = FarmSim(sc)
    assert sim.n == 150
    log = sim.run(sc.grid["duration_s"])
    m = run_metrics(log)
    assert log.group_array(1, "omega_r_pu").shape == (101, 50)
    # same group means and droop: the farm-level response is close to the aggregated one
    assert m["nadir_hz"] == pytest.approx(metrics(paper_case, control_mode="droop")["nadir_hz"], abs=0.05)
