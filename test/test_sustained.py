"""A grid that behaves over minutes and response from a reserve (issue 14), in-process on
config/damped_grid.yaml. Steady wind isolates the grid's answer to the event (with turbulence
at 53 % wind penetration the wind's own power swings move the frequency by tenths of a Hz)."""
import pytest

from conftest import ROOT
from sim_nodes.farm import FarmSim
from wfc_ros.core.metrics import run_metrics
from wfc_ros.tools.scenarios import load_scenario

DAMPED = ROOT / "config" / "damped_grid.yaml"
STEADY = {"turbulence_ref": 0.0}
pytestmark = pytest.mark.slow     # 120 s runs


def metrics(**overrides):
    sc = load_scenario(DAMPED, {**STEADY, **overrides})
    return run_metrics(FarmSim(sc).run(sc.grid["duration_s"]))


@pytest.fixture(scope="module")
def runs():
    reserve = {"control_mode": "droop", "reserve_pu": 0.1}
    return {"mppt": metrics(), "droop": metrics(**reserve),
            "mppt_drop": metrics(load_step_pu=-0.05), "droop_drop": metrics(load_step_pu=-0.05, **reserve),
            "lfsm_o_drop": metrics(load_step_pu=-0.05, lfsm_o=True)}


def test_the_mppt_step_settles_and_keeps_the_papers_nadir(runs):
    m = runs["mppt"]
    assert m["nadir_hz"] == pytest.approx(49.3, abs=0.05)
    assert m["max_swing_ratio"] <= 0.5                          # each swing at most half the one before
    assert m["settling_time_s"] is not None and m["settling_time_s"] + 0.5 <= 60.0   # within 20 mHz from 60 s on
    assert m["second_dip_hz"] is None or m["second_dip_hz"] > m["nadir_hz"]


def test_droop_from_a_reserve_lifts_the_nadir_and_lasts(runs):
    m, mppt = runs["droop"], runs["mppt"]
    assert m["nadir_hz"] >= mppt["nadir_hz"] + 0.3
    for key in ("delivered_ratio_5s", "delivered_ratio_10s", "delivered_ratio_30s"):
        assert m[key] >= 0.95, key
    assert m["min_rotor_speed_pu"] >= 0.7 and (m["second_dip_hz"] is None or m["second_dip_hz"] > m["nadir_hz"])
    assert m["response_reference"].startswith("farm deloaded set-point")
    assert m["energy_not_produced_mwh"] > 0.2 > abs(mppt["energy_not_produced_mwh"])   # the reserve's cost


def test_a_load_drop_is_answered(runs):
    assert runs["droop_drop"]["peak_hz"] <= runs["mppt_drop"]["peak_hz"] - 0.3
    assert runs["lfsm_o_drop"]["peak_hz"] < runs["mppt_drop"]["peak_hz"] - 0.1
    assert runs["lfsm_o_drop"]["peak_hz"] > 50.2      # LFSM-O acts above its threshold only


def test_the_papers_case_is_unchanged():
    """config/paper_case.yaml keeps its grid: the damped scenario is a separate file."""
    from conftest import PAPER_CASE
    sc = load_scenario(PAPER_CASE)
    assert sc.grid["gov_t3_s"] == 1.0 and sc.grid["duration_s"] == 10.0
    assert all(g["reserve_pu"] == 0.0 for g in sc.groups)
