"""End-to-end latency: a frequency sample published by one process to the resulting P_ref
received by another, through the identification and MPC nodes.

    .venv/bin/python bench/bench_e2e.py [--steps 300]

Three processes besides the nodes: bench/e2e_source.py publishes the group states of step k
and then the frequency sample of step k (10 Hz of wall time, a recorded closed-loop run
played back); this process receives every group's P_ref for step k. Latency = arrival of
the last group's P_ref - publication of the frequency sample (CLOCK_MONOTONIC, one host).
The peer, measured in the same run: the same graph with the MPC node's policy `mppt` (no QP:
topics, node and executor only), so the ratio is what the QP step adds to the transport.
Goal (issue 6): p99 < 20 ms with 150 turbines.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from sim_nodes.scenario import load_scenario  # noqa: E402
from wfc_ros.closed_loop import mpc_scenario, run_mpc_in_process  # noqa: E402
from wfc_ros.graph import NODE_MODULES, Children, node_command  # noqa: E402
from wfc_ros.history import history_models, save_models  # noqa: E402
from wfc_ros.params import write_params_file  # noqa: E402

SCENARIO = ROOT / "config" / "paper_case.yaml"


def playback(per_turbine: bool, steps: int, out: Path):
    """A closed-loop MPC run (in-process) of `steps` steps, and the group models, to play back."""
    sc = mpc_scenario(load_scenario(SCENARIO, {"per_turbine": per_turbine, "duration_s": steps * 0.1}), 0.2)
    log, _ = run_mpc_in_process(sc, 0.2)
    models = history_models(sc, per_unit=False)
    paths = save_models(models, out / "models")
    d = {"group_ids": np.array([g["group_id"] for g in sc.groups]), "frequency_hz": np.array(log.frequency_hz),
         "limits": np.array([0.1, 1.12, 0.7, 1.3])}
    for g in sc.groups:
        gid = g["group_id"]
        d[f"g{gid}_rating_mw"] = np.array(log.unit_rating_mw[gid])
        d[f"g{gid}_turbines_per_unit"] = np.array(log.turbines_per_unit[gid])
        for f in ("omega_r_pu", "omega_g_pu", "wind_speed_mps", "pitch_deg", "p_mech_pu", "p_e_pu",
                  "p_e_mean_pu", "p_mppt_pu", "p_ref_pu"):
            d[f"g{gid}_{f}"] = log.group_array(gid, f)
    np.savez(out / "playback.npz", **d)
    return out / "playback.npz", [paths[g["group_id"]][0] for g in sc.groups], [g["group_id"] for g in sc.groups]


def measure(pb: Path, model_files, gids, policy: str, work: Path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from msg_schemas.msg import PowerCommand
    from wfc_ros.node_util import QOS_COMMAND

    pf = work / f"params_{policy}.yaml"
    write_params_file(pf, {"identification": {"group_ids": gids, "initial_model_files": model_files},
                           "mpc": {"group_ids": gids, "autostart": True, "policy": policy}})
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("e2e_receiver", context=ctx)
    got: dict = {}

    def on_cmd(g, m):
        k = round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e8)
        got.setdefault(k, {})[g] = time.monotonic_ns()
    for g in gids:
        node.create_subscription(PowerCommand, f"/farm/group_{g}/p_ref", lambda m, g=g: on_cmd(g, m), QOS_COMMAND)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    sent_file = work / f"sent_{policy}.json"
    try:
        with Children(work / f"logs_{policy}") as ch:
            ch.start("identification", node_command(NODE_MODULES["identification"], str(pf), "identification"))
            ch.start("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))
            end = time.monotonic() + 60
            while node.count_publishers(f"/farm/group_{gids[0]}/p_ref") < 1 and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            src = ch.start("source", [sys.executable, str(ROOT / "bench" / "e2e_source.py"), str(pb), str(sent_file)])
            while src.poll() is None:
                ex.spin_once(timeout_sec=0.01)
            t_end = time.monotonic() + 0.5
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.01)
            if src.returncode != 0:
                raise RuntimeError((work / f"logs_{policy}" / "source.log").read_text()[-2000:])
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    sent = {int(k): v for k, v in json.loads(sent_file.read_text()).items()}
    lat = [(max(got[k].values()) - sent[k]) * 1e-9 for k in sorted(sent) if k in got and len(got[k]) == len(gids)]
    missing = sum(1 for k in sent if k not in got or len(got[k]) < len(gids))
    return np.array(lat), missing


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="frequency samples per row (10 Hz)")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for per, name in ((False, "3 groups"), (True, "150 turbines")):
            work = Path(d) / name.replace(" ", "_")
            work.mkdir()
            print(f"[e2e] {name}: preparing the playback ...", file=sys.stderr, flush=True)
            pb, files, gids = playback(per, a.steps, work)
            res = {}
            for policy in ("mpc", "mppt"):
                print(f"[e2e] {name}: policy {policy}, {a.steps} samples at 10 Hz ...", file=sys.stderr, flush=True)
                res[policy] = measure(pb, files, gids, policy, work)
            rows.append((name, res))
    ms = lambda x: f"{x * 1e3:.2f}"  # noqa: E731
    print("| farm | MPC policy | samples | lost | median (ms) | p99 (ms) | max (ms) | p99 ratio vs mppt peer | goal p99 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, res in rows:
        peer99 = np.percentile(res["mppt"][0], 99)
        for policy in ("mpc", "mppt"):
            lat, lost = res[policy]
            goal = "20" if name == "150 turbines" and policy == "mpc" else "-"
            print(f"| {name} | {policy} | {len(lat)} | {lost} | {ms(np.median(lat))} | {ms(np.percentile(lat, 99))} | "
                  f"{ms(lat.max())} | {np.percentile(lat, 99) / peer99:.2f} | {goal} |")


if __name__ == "__main__":
    main()
