"""The plant as a ROS 2 graph of separate processes (needs DDS; own domain per test process)."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sim_nodes.farm import FarmSim
from sim_nodes.scenario import scenario_sections
from wfc_ros.tools.scenarios import load_scenario
from wfc_ros.tools.graph import Children, NODE_MODULES, collect_run, node_command
from wfc_ros.ros.params_file import write_params_file


@pytest.mark.graph
def test_wfc_run_cli_writes_metrics(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--policy", "droop", "--kdf", "0.2",
                        "--duration", "3", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["path"] == "ros-graph" and m["steps"] == 30
    assert {"nadir_hz", "nadir_time_s", "rotor_speed_distortion_pu_per_s"} <= set(m)


class Probe:
    """A test node: watches the grid and one group, may publish P_ref for that group."""

    def __init__(self, gid=1):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from msg_schemas.msg import GridState, PowerCommand, TurbineGroupState
        from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DATA

        self.gid = gid
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node("probe", context=self.ctx)
        self.grid, self.state = [], []
        self.node.create_subscription(GridState, "/grid/state", self.grid.append, QOS_DATA)
        self.node.create_subscription(TurbineGroupState, f"/farm/group_{gid}/state", self.state.append, QOS_DATA)
        self.pub = self.node.create_publisher(PowerCommand, f"/farm/group_{gid}/p_ref", QOS_COMMAND)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.PowerCommand = PowerCommand

    def spin_until(self, cond, timeout=60.0, each=None):
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise TimeoutError("condition not reached")
            self.ex.spin_once(timeout_sec=0.02)
            if each:
                each()

    def command_last_step(self, p_ref_of_step, source="test"):
        """Publish a P_ref for the latest grid step k: p_ref_of_step(k) -> list of floats."""
        if self.grid:
            m = self.PowerCommand()
            m.header.stamp = self.grid[-1].header.stamp
            m.group_id = self.gid
            m.p_ref_pu = p_ref_of_step(self.grid[-1].step)
            m.source = source
            self.pub.publish(m)

    def close(self):
        import rclpy
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def start_plant(tmp_path, paper_case, probed_gid, **grid_over):
    sc = load_scenario(paper_case, {"control_mode": "droop"})
    sec = scenario_sections(sc)
    sec["grid"].update({"duration_s": 0.0, "real_time": False, "step_timeout_s": 0.5,
                        "min_subscribers": 4, **grid_over})
    for g in (1, 2, 3):
        sec[f"turbine_group_{g}"]["min_subscribers"] = 2 if g == probed_gid else 1  # grid (+ probe)
    pf = tmp_path / "params.yaml"
    write_params_file(pf, sec)
    ch = Children(tmp_path / "logs")
    for g in (1, 2, 3):
        ch.start(f"g{g}", node_command(NODE_MODULES["turbine_group"], pf, f"turbine_group_{g}"))
    ch.start("grid", node_command(NODE_MODULES["grid"], pf, "grid"))
    return ch, pf


@pytest.mark.graph
@pytest.mark.parametrize("case", ["paper_case", "ieee14_andes"])
def test_killed_node_leaves_others_running_and_rejoins(tmp_path, paper_case, case):
    """Lock-step with a group missing: the grid (one-machine or ANDES, issue 17) holds the
    missing group's power, lists it, goes on, and takes the group back when it returns."""
    if case == "ieee14_andes":
        pytest.importorskip("andes")
        paper_case = paper_case.parent / "ieee14_andes.yaml"
    probe = Probe(gid=2)
    ch, pf = start_plant(tmp_path, paper_case, 2)
    try:
        probe.spin_until(lambda: probe.grid and probe.grid[-1].step >= 20)
        name, victim = ch.procs[1]
        assert name == "g2"
        os.killpg(victim.pid, signal.SIGKILL)
        victim.wait()
        probe.spin_until(lambda: any(2 in m.groups_missing for m in probe.grid))
        k_killed = probe.grid[-1].step
        probe.spin_until(lambda: probe.grid[-1].step >= k_killed + 5)  # the others go on
        assert all(p.poll() is None for n, p in ch.procs if n != "g2")
        n_before = len(probe.state)
        ch.start("g2b", node_command(NODE_MODULES["turbine_group"], pf, "turbine_group_2"))
        probe.spin_until(lambda: len(probe.state) > n_before + 5 and not probe.grid[-1].groups_missing)
        last = probe.grid[-1]
        assert not last.groups_missing and last.step > k_killed + 5
        assert np.isfinite(probe.state[-1].omega_r_pu).all()
        assert all(np.isfinite(m.frequency_hz) and abs(m.frequency_hz - m.f_ref_hz) < 1.0 for m in probe.grid)
    finally:
        ch.stop()
        probe.close()
    assert all(p.poll() is not None for _, p in ch.procs)


@pytest.mark.graph
def test_bad_p_ref_over_dds_is_not_applied(tmp_path, paper_case):
    probe = Probe(gid=1)
    ch, _ = start_plant(tmp_path, paper_case, 1)
    try:
        probe.spin_until(lambda: probe.grid and probe.grid[-1].step >= 3)

        def send():
            probe.command_last_step(lambda k: [float("nan")] if k % 2 else [7.5])
        probe.spin_until(lambda: probe.state and probe.state[-1].commands_rejected >= 3
                         and probe.state[-1].commands_clamped >= 3, each=send)
        for s in probe.state:
            assert np.isfinite(s.p_ref_pu).all()
            assert s.p_min_pu - 1e-9 <= s.p_ref_pu[0] <= s.p_max_pu + 1e-9
            assert np.isfinite(s.p_e_pu).all() and s.p_e_pu[0] <= s.p_max_pu + 1e-9
    finally:
        ch.stop()
        probe.close()


def test_invalid_runtime_parameter_rejected_with_reason():
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sim_nodes.turbine_group_node import TurbineGroupNode

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = TurbineGroupNode(context=ctx)
        bad = node.set_parameters([Parameter("kdf_pu_per_hz", value=-1.0)])[0]
        assert not bad.successful and "kdf_pu_per_hz" in bad.reason and ">= 0.0" in bad.reason
        bad = node.set_parameters([Parameter("control_mode", value="pid")])[0]
        assert not bad.successful and "must be one of" in bad.reason
        ok = node.set_parameters([Parameter("kdf_pu_per_hz", value=0.3)])[0]
        assert ok.successful and node.plant.control.kdf_pu_per_hz == 0.3
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.graph
@pytest.mark.realtime
def test_real_time_mode_paces_by_wall_clock(tmp_path, paper_case):
    sc = load_scenario(paper_case, {"control_mode": "droop", "duration_s": 1.5})
    sc.grid["real_time"] = True
    log = collect_run(sc, tmp_path, timeout_s=120)
    # paced by the wall clock: steps come 0.1 s apart (unpaced they come about 1 ms apart).
    # The median, because a late first sample (start-up under load) is followed by a catch-up.
    assert float(np.median(log.step_wall_s)) >= 0.08
    fast = FarmSim(load_scenario(paper_case, {"control_mode": "droop", "duration_s": 1.5})).run(1.5)
    assert log.frequency_hz[-1] == pytest.approx(fast.frequency_hz[-1], abs=1e-9)


@pytest.mark.graph
def test_a_run_whose_mpc_never_publishes_status_is_an_error(tmp_path, paper_case, monkeypatch):
    """collect_run waits for the MPC's /mpc/status (so that no step's status is lost), and a
    run in which it never came says so instead of returning a run without the MPC."""
    import wfc_ros.tools.graph as graph
    monkeypatch.setattr(graph, "RECORDER_WAIT_S", 2.0)
    monkeypatch.setattr(graph, "STATUS_GRACE_S", 1.0)
    sc = load_scenario(paper_case, {"duration_s": 2.0})
    # an MPC that reads its inputs (so the graph starts) but never publishes a status
    reader = ("import rclpy; from rclpy.node import Node; from msg_schemas.msg import GridState, TurbineGroupState; "
              "from wfc_ros.ros.node_util import QOS_DATA; rclpy.init(); n = Node('mpc'); "
              "n.create_subscription(GridState, '/grid/state', print, QOS_DATA); "
              "[n.create_subscription(TurbineGroupState, f'/farm/group_{g}/state', print, QOS_DATA) for g in (1, 2, 3)]; "
              "rclpy.spin(n)")
    silent = ("mpc", [sys.executable, "-c", reader])
    with pytest.raises(RuntimeError, match="published no /mpc/status"):
        collect_run(sc, tmp_path, extra_nodes=[silent], timeout_s=120)


@pytest.mark.graph
def test_mixed_farm_runs_through_the_graph_with_the_mpc(tmp_path):
    """config/mixed_farm.yaml: group 3 is the NREL 5 MW make. Identification (pre-run models)
    and the MPC run on it unchanged; the graph equals the in-process run (a generous time
    budget: the paths are compared, not the latency)."""
    from pathlib import Path
    scen = Path(__file__).resolve().parent.parent / "config" / "mixed_farm.yaml"
    assert load_scenario(scen).groups[2]["turbine_model"] == "nrel_5mw"
    out = {}
    for path in ("graph", "in-process"):
        d = tmp_path / path
        r = subprocess.run([sys.executable, "-m", "wfc_ros.tools.cli", "run", "--policy", "mpc", "--kdf", "0.2",
                            "--scenario", str(scen), "--out", str(d), "--mpc-set", "time_budget_s=1.0"]
                           + (["--in-process"] if path != "graph" else []),
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        out[path] = json.loads((d / "metrics.json").read_text())
    g, i = out["graph"], out["in-process"]
    assert g["mpc"]["fallbacks"] == 0
    assert abs(g["nadir_hz"] - i["nadir_hz"]) < 1e-6
    assert g["rotor_speed_distortion_pu_per_s"] == pytest.approx(i["rotor_speed_distortion_pu_per_s"], rel=1e-9)


@pytest.mark.graph
@pytest.mark.realtime
def test_two_writers_are_reported_and_a_hostile_one_moves_the_unit_only_at_the_rate_limit(tmp_path, paper_case):
    """The issue's case: a second writer on /farm/group_1/p_ref answering every step with 0.0
    or 1.2 pu. The group's envelope holds (rate limit, limits) and /diagnostics says WARN."""
    from diagnostic_msgs.msg import DiagnosticArray
    from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DIAGNOSTICS
    probe = Probe(gid=1)
    probe.node.create_publisher(probe.PowerCommand, "/farm/group_1/p_ref", QOS_COMMAND)  # the second writer
    diags = []
    probe.node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS_DIAGNOSTICS)
    ch, _ = start_plant(tmp_path, paper_case, 1, real_time=True)
    try:
        probe.spin_until(lambda: probe.grid and probe.grid[-1].step >= 3)

        def send():
            probe.command_last_step(lambda k: [0.0] if k % 2 else [1.2], "hostile")

        def warned():
            return any(s.name.startswith("turbine_group_1") and "2 writers on /farm/group_1/p_ref" in s.message
                       for a in diags for s in a.status)
        probe.spin_until(lambda: warned() and len(probe.state) > 40, each=send)
        p = np.array([s.p_ref_pu[0] for s in probe.state if s.header.stamp.sec or s.header.stamp.nanosec])
        assert np.abs(np.diff(p)).max() <= 0.045 + 1e-9      # 0.45 pu/s at 0.1 s
        assert p.min() >= probe.state[-1].p_min_pu - 1e-9 and p.max() <= probe.state[-1].p_max_pu + 1e-9
    finally:
        ch.stop()
        probe.close()
