"""`wfc chaos --quick` (issue 16): the graph without a fault, then three faults, scored."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from wfc_ros.tools.chaos import FAULTS, QUICK, fault_times, published_counts

ROOT = Path(__file__).resolve().parent.parent
ENTRY_KEYS = {"fault", "at_s", "survived", "p_ref_outside_envelope", "local_fallback_steps", "recovery_s",
              "nadir_change_hz", "bag_messages_lost"}


def test_fault_times_are_seeded_and_the_same_for_any_subset():
    all_ = fault_times([n for n, _, _ in FAULTS], 10.0, 0.1, 0)
    assert fault_times(list(QUICK), 10.0, 0.1, 0) == {n: all_[n] for n in QUICK}
    assert all(1.0 <= t <= 6.0 for t in all_.values())
    assert fault_times(list(QUICK), 10.0, 0.1, 1) != fault_times(list(QUICK), 10.0, 0.1, 0)


def test_published_counts_add_up_every_instance(tmp_path):
    (tmp_path / "a.log").write_text('x\n[INFO] [1] [mpc]: published: {"/t": 3, "/u": 1}\n'
                                    '--- restarted ---\n[INFO] [2] [mpc]: published: {"/t": 2}\n')
    assert published_counts([tmp_path / "a.log", tmp_path / "missing.log"]) == {"/t": 5, "/u": 1}


@pytest.mark.realtime
@pytest.mark.graph
def test_chaos_quick(tmp_path):
    out = tmp_path / "chaos"
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "chaos", str(ROOT / "config" / "paper_case.yaml"),
                        "--out", str(out), "--quick"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads((out / "chaos.json").read_text())
    assert [f["fault"] for f in res["faults"]] == list(QUICK)
    assert res["baseline"]["survived"] and res["baseline"]["bag_messages_lost"] == 0
    # the timing figures mean what they say only if the plant kept real time (chaos checks it:
    # its longest step within 0.5 s); otherwise this machine was too loaded to judge them
    for f in [res["baseline"], *res["faults"]]:
        assert f["plant_kept_real_time"] is not False, (
            f"{f.get('fault', 'baseline')}: the plant's longest step took {f['plant_max_step_wall_s']} s: "
            "it did not keep real time here, and fallback and recovery figures cannot be judged")
    assert res["baseline"]["local_fallback_steps"] == 0 and res["baseline"]["messages_published"] > 900
    for f in res["faults"]:
        assert ENTRY_KEYS <= set(f), f
        assert f["survived"], f
        assert f["p_ref_outside_envelope"] == 0, f
        assert f["bag_messages_lost"] == 0, f      # the killed recorder's down time is sent again
        assert isinstance(f["teardown_bounded"], list), f
    by = {f["fault"]: f for f in res["faults"]}
    # the MPC killed: the turbines ran their local mode until it was back, and said so
    kill = by["kill_mpc"]
    assert kill["restarts"]["mpc"] == 1 and kill["local_fallback_steps"] > 0 and kill["recovery_s"] > 0
    up_log = (out / "runs" / "kill_mpc.log").read_text()   # `wfc up`'s own report
    assert "node 'mpc' exited with code -9; restarting it in 0.25 s" in up_log
    summary = json.loads((out / "runs" / "kill_mpc" / "up_summary.json").read_text())
    assert len(summary["restart_to_first_command_s"]["mpc"]) == 1 and summary["mpc_steps_seen"] < 101
    assert any(n.startswith("turbine_group_") and lv == "WARN" and "no fresh central P_ref" in msg
               for n, (lv, msg) in kill["diagnostics"].items()), kill["diagnostics"]
    assert "ERROR" not in [lv for lv, _ in kill["diagnostics"].values()]
    # the killed MPC's lingering writer is not a second writer beside its successor
    assert not any("writers on" in msg for _, msg in kill["diagnostics"].values()), kill["diagnostics"]
    # a second writer jumping between the limits: the envelope holds, and it is reported
    hostile = by["p_ref_writer_jumping"]
    assert hostile["local_fallback_steps"] <= 1   # by design: the fault node's own DDS start may delay one command
    assert any("writers on /farm/group_1/p_ref" in msg for _, msg in hostile["diagnostics"].values())
    # the recorder killed: a second split, nothing missing from /grid/state
    rec = by["kill_recorder"]
    assert rec["restarts"]["recorder"] == 1
    assert "node 'recorder' exited with code -9; restarting it in 0.25 s" in (out / "runs" / "kill_recorder.log").read_text()
    info = json.loads(subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "bag", "info",
                                      str(out / "runs" / "kill_recorder" / "bag")], capture_output=True, text=True).stdout)
    assert len(info["splits"]) == 2 and info["grid_steps_missing"] == []
    # Fast DDS read the project's profile (it says so on stderr when it cannot)
    for log in (out / "runs").rglob("*.log"):
        assert "XMLPARSER" not in log.read_text(errors="replace"), log
    t = res["total"]
    assert t["faults"] == t["survived"] == 3 and t["p_ref_outside_envelope"] == 0
    md = (out / "chaos.md").read_text()
    assert "| kill_mpc |" in md and "Reproduce: `wfc chaos" in md
