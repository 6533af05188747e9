"""A SCADA gateway that is not ROS (plain Cyclone DDS, test/dds_gateway.py) drives the graph:
it publishes grid frequency and receives each group's P_ref; the MPC responds to its
frequency. It also repeats a sample, sends an old one and goes silent for 2 s: each is
rejected or reported (diagnostics), nothing is stepped twice, nothing is lost from the bag."""
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

HERE = Path(__file__).resolve().parent


@pytest.mark.graph
def test_non_ros_gateway_frequency_in_p_ref_out(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from diagnostic_msgs.msg import DiagnosticArray
    from msg_schemas.msg import MpcStatus, TurbineGroupState
    from conftest import PAPER_CASE
    from sim_nodes.scenario import group_node_name, scenario_sections
    from wfc_ros.tools.scenarios import load_scenario
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.tools.scenarios import mpc_scenario
    from wfc_ros.tools.graph import NODE_MODULES, Children, node_command
    from wfc_ros.tools.history import history_models, save_models
    from wfc_ros.ros.node_util import QOS_DATA, QOS_DIAGNOSTICS
    from wfc_ros.ros.params_file import write_params_file

    kdf, df_step, steps, step_at = 0.2, -0.2, 40, 10
    sc = mpc_scenario(load_scenario(PAPER_CASE, {}), kdf)
    paths = save_models(history_models(sc, history_s=300.0, per_unit=False), tmp_path / "models")
    sections = {group_node_name(g["group_id"]): v for g, v in zip(sc.groups, list(scenario_sections(sc).values())[1:])}
    gids = [1, 2, 3]
    sections["identification"] = {"group_ids": gids, "initial_model_files": [paths[g][0] for g in gids]}
    sections["mpc"] = {"group_ids": gids, "autostart": True, "kdf_pu_per_hz": kdf}
    sections["recorder"] = {"bag_path": str(tmp_path / "bag")}
    pf = tmp_path / "params.yaml"
    write_params_file(pf, sections)

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("gateway_probe", context=ctx)
    status, states, diag = {}, {g: {} for g in gids}, []
    node.create_subscription(MpcStatus, "/mpc/status", lambda m: status.setdefault(m.step, []).append(m), QOS_DATA)
    for g in gids:
        node.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                 lambda m, g=g: states[g].__setitem__(
                                     round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e8), m), QOS_DATA)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda a: diag.extend((s.name, s.level[0], s.message) for s in a.status
                                                   if s.name == "mpc: frequency input"), QOS_DIAGNOSTICS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    out = tmp_path / "gateway.json"
    try:
        with Children(tmp_path / "logs") as ch:
            for name in list(sections)[:3]:
                ch.start(name, node_command(NODE_MODULES["turbine_group"], str(pf), name))
            for name in ("identification", "mpc", "recorder"):
                ch.start(name, node_command(NODE_MODULES[name], str(pf), name))
            end = time.monotonic() + 60   # the probe listens before the gateway starts
            while time.monotonic() < end and not (all(0 in states[g] for g in gids)
                                                  and node.count_publishers("/mpc/status") >= 1):
                ex.spin_once(timeout_sec=0.05)
            t_end = time.monotonic() + 1.0
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            gw = ch.start("gateway", [sys.executable, str(HERE / "dds_gateway.py"), os.environ["ROS_DOMAIN_ID"],
                                      str(out), "--steps", str(steps), "--step-at", str(step_at),
                                      "--delta-f", str(df_step), "--duplicate-at", "15", "--old-at", "20",
                                      "--silent-at", "25", "--silent-s", "2.5", "--readers", "5"])
            end = time.monotonic() + 60
            while gw.poll() is None and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            t_end = time.monotonic() + 1.5
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            assert gw.returncode == 0, (tmp_path / "logs" / "gateway.log").read_text()[-3000:]
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)

    log = json.loads(out.read_text())
    assert log["timeouts"] == []                       # a P_ref for every sample it sent
    assert sorted(status) == list(range(steps))        # one MPC step per step: none twice
    assert all(len(v) == 1 for v in status.values())
    for k in range(steps):
        s = status[k][0]
        df = df_step if k >= step_at else 0.0
        assert s.delta_f_hz == pytest.approx(df, abs=1e-12)
        assert not s.fallback, (k, s.fallback_reason)
        # what the gateway received: the rating-weighted sum of P_ref - P_MPPT is -K_df delta_f
        p = log["p_ref"][str(k)]
        dp = np.mean([p[str(g)][0] - states[g][k].p_mppt_pu[0] for g in gids])
        assert dp == pytest.approx(-kdf * df, abs=1e-6)
    levels = [lvl for _, lvl, _ in diag]
    assert 3 in levels, diag                           # STALE while the gateway was silent
    assert any(lvl == 1 and "rejected" in msg for _, lvl, msg in diag), diag  # the repeat and the old sample
    stale_at = levels.index(3, levels.index(0))        # (after the start, before which it is STALE too)
    assert 0 in levels[stale_at:]                      # OK again once the samples resumed
    bag = read_bag(tmp_path / "bag")
    n = sum(m.topic == "/grid/state" for m in bag.messages)
    assert n == len(log["sent"]) == steps + 2          # every sample, the bad two included
