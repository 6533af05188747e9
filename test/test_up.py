"""`wfc up`: the whole graph from one scenario file; Ctrl-C, a dying child, bad scenarios;
the managed MPC node driven by `wfc lifecycle` and `wfc param` (operator commands)."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from conftest import PAPER_CASE, wait_for
from wfc_ros.tools.graph import up_exit_code   # the run's verdict, as wfc chaos judges it: a hung DDS teardown after the summary is not a failed run


def scenario(tmp_path, name="sc.yaml", **sections):
    """The paper case with extra or replaced sections/parameters."""
    doc = yaml.safe_load(PAPER_CASE.read_text())
    for node, params in sections.items():
        key = "/**" if node == "shared" else node
        doc.setdefault(key, {"ros__parameters": {}})["ros__parameters"].update(params)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc))
    return p


def wfc(*args, timeout=240, **kw):
    return subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", *args], capture_output=True, text=True,
                          timeout=timeout, **kw)


def start_up(*args):
    return subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", "up", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def children_alive(out):
    """Processes still running with this run's params file on their command line."""
    r = subprocess.run(["pgrep", "-f", str(out / "params.yaml")], capture_output=True, text=True)
    return [int(x) for x in r.stdout.split()]


@pytest.mark.graph
@pytest.mark.realtime
def test_up_runs_the_case_study_and_records_everything(tmp_path):
    out = tmp_path / "run"
    sc = scenario(tmp_path, grid={"duration_s": 2.0})
    r = wfc("up", str(sc), "--out", str(out))
    assert up_exit_code(r.returncode, out) == 0, r.stderr[-3000:]
    assert "the grid finished its duration" in r.stderr
    s = json.loads((out / "up_summary.json").read_text())
    assert s["exit_code"] == 0 and s["grid_samples_seen"] == 21 and s["mpc_steps_seen"] == 21
    assert s["mpc_fallbacks_seen"] == 0
    assert s["bag_topics"]["/grid/state"]["count"] == 21
    assert s["bag_topics"]["/farm/group_1/p_ref"]["count"] == 21
    assert s["bag_topics"]["/diagnostics"]["count"] >= 7  # every node, at least once
    # beside the bag, the live view's derived channels, for the Foxglove layout
    assert s["view_channels"]["/view/farm_response"] == 21 and (out / "bag" / "view_channels.mcap").exists()
    assert set(s["health"]) == {"grid", "turbine_group_1", "turbine_group_2", "turbine_group_3",
                                "identification", "mpc", "recorder"}
    # each node got its parameters from the one params file
    pf = yaml.safe_load((out / "params.yaml").read_text())
    assert pf["mpc"]["ros__parameters"]["autostart"] is True
    assert not children_alive(out)


@pytest.mark.graph
@pytest.mark.realtime
@pytest.mark.parametrize("case", ["ieee14_andes", "kundur_andes"])
def test_up_runs_each_andes_case(tmp_path, case):
    """The ANDES grid backend under wfc up (issue 17): the same nodes, the MPC in command."""
    pytest.importorskip("andes")
    doc = yaml.safe_load((PAPER_CASE.parent / f"{case}.yaml").read_text())
    doc["grid"]["ros__parameters"]["duration_s"] = 2.0
    sc = tmp_path / f"{case}.yaml"
    sc.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    r = wfc("up", str(sc), "--out", str(out))
    assert up_exit_code(r.returncode, out) == 0, r.stderr[-3000:]
    s = json.loads((out / "up_summary.json").read_text())
    assert s["exit_code"] == 0 and s["grid_samples_seen"] == 21 and s["mpc_steps_seen"] == 21
    assert s["mpc_fallbacks_seen"] == 0 and s["bag_topics"]["/grid/state"]["count"] == 21
    assert not children_alive(out)
    # the offline metrics find the event in the bag: Kundur's trip at 1 s (no load jump), the
    # 14-bus load step at 0.5 s; the metrics start one sample before it
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.tools import bag_tools
    m = bag_tools.metrics(read_bag(out / "bag"))
    assert m["rotor_speed_distortion_from_s"] == pytest.approx({"kundur_andes": 0.9, "ieee14_andes": 0.4}[case])


@pytest.mark.graph
@pytest.mark.realtime
def test_ctrl_c_stops_every_child_finalises_the_bag_and_exits_0(tmp_path):
    from wfc_ros.ros.bag import read_bag
    out = tmp_path / "run"
    sc = scenario(tmp_path, grid={"duration_s": 0.0, "real_time": True})
    p = start_up(str(sc), "--out", str(out), "--no-history")
    try:
        wait_for(lambda: (out / "logs" / "grid.log").exists() and "start:" in (out / "logs" / "grid.log").read_text(),
                 120, "the grid to start")
        time.sleep(2.0)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert up_exit_code(p.returncode, out) == 0, err[-3000:]
    assert "interrupted: stopping the graph" in err
    assert not children_alive(out)
    s = json.loads((out / "up_summary.json").read_text())
    b = read_bag(out / "bag")
    assert not b.problems
    n_grid = sum(m.topic == "/grid/state" for m in b.messages)
    assert n_grid >= 15 and n_grid == s["grid_samples_seen"]  # nothing the graph published is missing
    # every P_ref the MPC published (one per grid step) is in the bag
    n_status = sum(m.topic == "/mpc/status" for m in b.messages)
    assert sum(m.topic == "/farm/group_2/p_ref" for m in b.messages) == n_status >= n_grid - 1


@pytest.mark.graph   # not realtime: the exit code and the report, however long the start takes
def test_a_child_that_dies_is_reported_and_the_exit_code_says_so(tmp_path):
    out = tmp_path / "run"
    sc = scenario(tmp_path, grid={"duration_s": 0.0, "real_time": True})
    p = start_up(str(sc), "--out", str(out), "--no-history", "--policy", "droop")
    try:
        wait_for(lambda: (out / "logs" / "grid.log").exists() and "start:" in (out / "logs" / "grid.log").read_text(),
                 120, "the grid to start")
        pid = next(int(x) for x in subprocess.run(["pgrep", "-f", "__node:=turbine_group_2"],
                                                   capture_output=True, text=True).stdout.split()
                   if int(x) in children_alive(out))
        os.kill(pid, signal.SIGKILL)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert up_exit_code(p.returncode, out) == 1
    assert "node 'turbine_group_2' exited with code -9" in err
    assert not children_alive(out)
    assert (out / "bag" / "metadata.yaml").exists()


@pytest.mark.graph   # not realtime: the reason and the exit code, however long the failures take
def test_a_node_that_fails_to_start_is_reported_with_its_reason(tmp_path):
    out = tmp_path / "run"
    # a grid that runs until stopped: the run ends at the node's last failure (about 12 s to fail
    # four times here), however long a loaded machine takes to start it, not at the grid's end
    sc = scenario(tmp_path, identification={"initial_model_files": ["/nonexistent/g1.json", "/x/g2.json",
                                                                    "/x/g3.json"]}, grid={"duration_s": 0.0})
    r = wfc("up", str(sc), "--out", str(out), timeout=120)
    assert "no restarts left" in r.stderr
    assert up_exit_code(r.returncode, out) == 1
    assert "node 'identification' exited with code 2" in r.stderr
    assert "/nonexistent/g1.json" in r.stderr  # the node's own message, from its log
    assert not children_alive(out)


@pytest.mark.parametrize("text, expect", [
    ("grid: {ros__parameters: {duration_s: [1, 2}", "not valid YAML at line 1"),
    ("mpc: {ros__parameters: {policy: pid}}", "mpc: parameter 'policy': must be one of"),
    ("mpc: {ros__parameters: {horizon: 10}}", "mpc: unknown parameter 'horizon'"),
    ("turbine_group_7: {ros__parameters: {n_turbines: 5}}", "section 'turbine_group_7' is not a node"),
    ("grid: {ros__parameters: {group_ids: [1, 2]}}\nmpc: {ros__parameters: {group_ids: [1, 2, 3]}}",
     "group_ids and dt_s must be the grid's"),
])
def test_malformed_scenario_is_refused_before_anything_starts(tmp_path, text, expect):
    sc = tmp_path / "bad.yaml"
    sc.write_text(text)
    out = tmp_path / "run"
    r = wfc("up", str(sc), "--out", str(out), "--no-history", timeout=60)
    assert r.returncode == 2
    assert expect in r.stderr and str(sc) in r.stderr
    assert not (out / "logs").exists()


@pytest.mark.graph
@pytest.mark.realtime
def test_deactivated_or_silent_mpc_turbines_fall_back_after_the_timeout(tmp_path):
    """The managed MPC node: `wfc lifecycle mpc deactivate` stops its P_ref, and the groups
    fall back to local droop after command_timeout_s; activate brings central control back.
    A frozen MPC process (SIGSTOP: silent, not dead) has the same effect. `wfc param` changes
    K_df at run time and reports a refused value with the node's reason."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray
    from msg_schemas.msg import TurbineGroupState
    from wfc_ros.ros.node_util import QOS_DATA, QOS_DIAGNOSTICS

    out = tmp_path / "run"
    sc = scenario(tmp_path, grid={"duration_s": 0.0, "real_time": True},
                  shared={"command_wait_s": 0.2})
    p = start_up(str(sc), "--out", str(out), "--no-bag")
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("fallback_probe", context=ctx)
    modes = []   # (wall, step, mode of group 1)
    node.create_subscription(TurbineGroupState, "/farm/group_1/state",
                             lambda m: modes.append((time.monotonic(), round(m.header.stamp.sec * 10 + m.header.stamp.nanosec / 1e8), int(m.mode[0]))),
                             QOS_DATA)
    diag = []    # (wall, name, level, message)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda a: diag.extend((time.monotonic(), s.name, s.level[0], s.message) for s in a.status),
                             QOS_DIAGNOSTICS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin_for(s):
        end = time.monotonic() + s
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)

    def spin_until(pred, s, what):
        end = time.monotonic() + s
        while time.monotonic() < end and not pred():
            ex.spin_once(timeout_sec=0.05)
        assert pred(), what

    def wfc_spinning(*args):
        """wfc, the probe receiving meanwhile (so that each state's wall time is its arrival)."""
        c = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", *args], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        spin_until(lambda: c.poll() is not None, 30, f"wfc {' '.join(args)}")
        out, err = c.communicate()
        return subprocess.CompletedProcess(c.args, c.returncode, out, err)

    try:
        spin_until(lambda: any(m == 2 for _, _, m in modes), 120, "central control")
        r = wfc("lifecycle", "mpc", "get", timeout=30)
        assert r.stdout.strip() == "active", r.stderr
        r = wfc_spinning("lifecycle", "mpc", "deactivate")
        assert r.returncode == 0 and r.stdout.strip() == "inactive", r.stderr
        t_off = time.monotonic()
        spin_until(lambda: modes[-1][2] == 1 and modes[-1][0] > t_off, 30, "local droop after deactivate")
        # the fallback comes within command_timeout_s (0.35 s: 3 steps) of the last fresh
        # command, and then stays: once local, no step is central again
        after = sorted((k, m) for w, k, m in modes if w > t_off)
        first_local = next(k for k, m in after if m == 1)
        assert not any(m == 2 for k, m in after if k > first_local), after
        assert sum(m == 2 for k, m in after) <= 4, after   # at most the timeout's 3 steps and one in flight
        spin_for(2.5)   # two diagnostics periods: operators see why
        seen = [(n, lvl, msg) for w, n, lvl, msg in diag if w > t_off]
        assert any(n == "mpc: controller" and lvl == 1 and "inactive" in msg for n, lvl, msg in seen), seen
        assert any(n == "turbine_group_1: commands" and lvl == 1 and "no fresh central P_ref" in msg
                   for n, lvl, msg in seen), seen
        r = wfc("lifecycle", "mpc", "configure", timeout=30)   # not available when inactive
        assert r.returncode == 1 and "refused" in r.stderr
        r = wfc("lifecycle", "mpc", "activate", timeout=30)
        assert r.returncode == 0 and r.stdout.strip() == "active"
        t_on = time.monotonic()
        spin_until(lambda: modes[-1][2] == 2 and modes[-1][0] > t_on, 30, "central control again")
        # silent: the MPC process frozen
        mpc_pid = next(int(x) for x in subprocess.run(["pgrep", "-f", "__node:=mpc"], capture_output=True,
                                                       text=True).stdout.split() if int(x) in children_alive(out))
        os.kill(mpc_pid, signal.SIGSTOP)
        t_stop = time.monotonic()
        try:
            spin_until(lambda: modes[-1][2] == 1 and modes[-1][0] > t_stop, 30, "local droop while the MPC is silent")
        finally:
            os.kill(mpc_pid, signal.SIGCONT)
        spin_until(lambda: modes[-1][2] == 2 and modes[-1][0] > time.monotonic() - 0.5, 30, "central after SIGCONT")
        # operator parameters
        r = wfc("param", "set", "mpc", "kdf_pu_per_hz", "0.3", timeout=30)
        assert r.returncode == 0, r.stderr
        assert json.loads(wfc("param", "get", "mpc", "kdf_pu_per_hz", timeout=30).stdout) == 0.3
        r = wfc("param", "set", "mpc", "policy", "pid", timeout=30)
        assert r.returncode == 1 and "must be one of" in r.stderr
        spin_for(0.5)
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        os.killpg(p.pid, signal.SIGINT)
        try:
            p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
    assert up_exit_code(p.returncode, out) == 0
    assert not children_alive(out)
    assert np.isfinite([k for _, k, _ in modes]).all()


HANG_NODE = '''
import time
import rclpy.node
from wfc_ros.ros import node_util
from std_msgs.msg import String

class Hangs(rclpy.node.Node):
    done = True
    def __init__(self):
        super().__init__("hangs")
        node_util.counted(self.create_publisher(String, "/hangs/out", 1)).publish(String())
    def destroy_node(self):
        time.sleep(60)  # a DDS teardown that never returns

raise SystemExit(node_util.run_node(lambda argv: Hangs(), "hangs", {}))
'''


@pytest.mark.graph
def test_a_hung_dds_teardown_is_bounded_and_not_a_failure_of_the_run(tmp_path):
    """run_node ends a node whose teardown hangs (SIGALRM, after its work was logged), and
    wfc up reads that exit as the bound, not as a node that failed."""
    from wfc_ros.tools.graph import teardown_bounded
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", HANG_NODE], capture_output=True, text=True, timeout=60)
    assert r.returncode == -signal.SIGALRM, r.stderr[-2000:]
    assert time.monotonic() - t0 < 30
    assert teardown_bounded(r.returncode, r.stderr)
    assert not teardown_bounded(r.returncode, "[INFO] [hangs]: start")   # died before its work was done
    assert not teardown_bounded(1, r.stderr) and not teardown_bounded(-signal.SIGKILL, r.stderr)


def test_supervisor_backs_off_caps_and_never_restarts_the_plant():
    from wfc_ros.tools.graph import Supervisor
    sup = Supervisor(max_restarts=3, backoff_s=0.5)
    delays = []
    for k in range(4):
        delays.append(sup.died("mpc", 100.0 * k))
        if delays[-1] is not None:
            assert sup.take_due(100.0 * k) == [] and sup.take_due(100.0 * k + delays[-1]) == ["mpc"]
    assert delays == [0.5, 1.0, 2.0, None] and sup.restarts["mpc"] == 3
    assert sup.died("grid", 0.0) is None and sup.died("turbine_group_1", 0.0) is None
    assert Supervisor(max_restarts=10, backoff_s=1.0).died("recorder", 0.0) == 1.0


@pytest.mark.graph
@pytest.mark.realtime
def test_a_warm_up_without_history_shows_no_error(tmp_path):
    """--no-history: no model for the first window; the MPC runs the droop allocation, and the
    designed warm-up is OK, not ERROR (issue 16's level rules)."""
    out = tmp_path / "run"
    sc = scenario(tmp_path, grid={"duration_s": 8.0, "real_time": True})
    r = wfc("up", str(sc), "--out", str(out), "--no-history", "--no-bag")
    assert up_exit_code(r.returncode, out) == 0, r.stderr[-3000:]
    s = json.loads((out / "up_summary.json").read_text())
    assert s["mpc_fallbacks_seen"] == s["mpc_steps_seen"] > 60   # droop allocation throughout
    assert "ERROR" not in s["health"].values(), s["health"]
    progress = [ln for ln in r.stderr.splitlines() if "| grid:" in ln]   # once a second, every node's level
    assert progress and not [ln for ln in progress if ":ERROR" in ln], progress
    assert all("identification:OK" in ln for ln in progress if "identification:" in ln), progress


def test_a_hung_dds_teardown_of_the_launching_process_is_bounded_and_its_verdict_kept(tmp_path):
    """`wfc up` writes up_summary.json, then closes its own DDS session under the nodes' teardown
    bound: a close that hangs ends the process by SIGALRM within that bound, and up_exit_code
    takes the verdict from the summary (what `wfc chaos` counts); without a summary, the signal."""
    from wfc_ros.ros.node_util import TEARDOWN_TIMEOUT_S
    code = ("import sys, time; from pathlib import Path; from wfc_ros.tools.graph import Children, Session\n"
            "class Hung(Session):\n"
            "    def __init__(self): self.ch = Children(Path(sys.argv[1]))\n"
            "    def close(self): time.sleep(120)\n"
            "Hung().close_bounded()\n")
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "logs")], timeout=60)
    assert r.returncode == -signal.SIGALRM and time.monotonic() - t0 < TEARDOWN_TIMEOUT_S + 20
    assert up_exit_code(r.returncode, tmp_path) == -signal.SIGALRM        # no summary: the signal
    (tmp_path / "up_summary.json").write_text(json.dumps({"exit_code": 0}))
    assert up_exit_code(r.returncode, tmp_path) == 0
    (tmp_path / "up_summary.json").write_text(json.dumps({"exit_code": 1}))
    assert up_exit_code(r.returncode, tmp_path) == 1 and up_exit_code(0, tmp_path) == 0
