"""End-to-end latency: a frequency sample published by one process to the resulting P_ref
received by another, through the identification and MPC nodes.

    .venv/bin/python bench/bench_e2e.py [--seeds 3] [--steps 100] [--farms 3 150] [--thread-priority N] [--view]

Besides the identification and MPC nodes: bench/e2e_source.py is the plant (farm and grid
simulated in real time, 10 Hz of wall time); it publishes the group states of step k, then
the frequency sample of step k, and applies the P_ref it gets back (closed loop). This
process, another one, receives every group's P_ref for step k. Latency = arrival of
the last group's P_ref - publication of the frequency sample (CLOCK_MONOTONIC, one host).
The peer, measured in the same run: the same graph with the MPC node's policy `mppt` (no QP:
topics, node and executor only), so the ratio is what the QP step adds to the transport.
The first sample of each run (connection set-up, about 0.1 s with either policy) is printed
apart; the statistics are over the other samples. Each row: `--seeds` runs of the paper's 10 s case (seeds 1..N, fresh models and nodes per run).
The MPC node runs with its default thread_priority (SCHED_FIFO 50) unless --thread-priority
says otherwise; the table's header line says what its process actually ran under.
Goal (issue 6): p99 < 20 ms with 150 turbines.
With --view, the MPC policy three ways instead, in the same run: without the view node (the
peer), with it and no client, and with a Foxglove WebSocket client subscribed to every channel
it serves, in its own process as the Foxglove app is (the live view, issue 35: within noise of
the peer).
"""
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from wfc_ros.tools.scenarios import load_scenario  # noqa: E402
from wfc_ros.tools.scenarios import mpc_scenario  # noqa: E402
from wfc_ros.tools.graph import NODE_MODULES, Children, node_command  # noqa: E402
from wfc_ros.tools.history import history_models, save_models  # noqa: E402
from wfc_ros.ros.params_file import write_params_file  # noqa: E402

SCENARIO = ROOT / "config" / "paper_case.yaml"
FIRST: list = []  # latency of each run's first sample [s]
SCHEDULING: set = set()  # how the MPC node's process was scheduled, over the runs
FRAMES: list = []  # frames the view's client received, per run


def scheduling(pid: int) -> str:
    policy = os.sched_getscheduler(pid) & ~os.SCHED_RESET_ON_FORK
    if policy == os.SCHED_FIFO:
        return f"SCHED_FIFO {os.sched_getparam(pid).sched_priority}"
    return "SCHED_OTHER" if policy == os.SCHED_OTHER else f"policy {policy}"


def models(per_turbine: bool, seed: int, out: Path):
    """The group models the identification node starts from (10 min of pre-run history)."""
    sc = mpc_scenario(load_scenario(SCENARIO, {"per_turbine": per_turbine, "seed": seed}), 0.2)
    paths = save_models(history_models(sc, per_unit=False), out / "models")
    gids = [g["group_id"] for g in sc.groups]
    return [paths[g][0] for g in gids], gids


class ViewClient:
    """A Foxglove WebSocket client in its own process (as the Foxglove app is), subscribed to
    every channel the view advertises; close() returns the frames it received."""

    def __init__(self, port: int):
        import subprocess
        self.proc = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.view_client", str(port)],
                                     stdout=subprocess.PIPE, text=True, cwd=ROOT)

    def close(self) -> int:
        self.proc.terminate()
        out, _ = self.proc.communicate(timeout=10)
        return int(out.strip() or 0)


def free_port() -> int:
    import socket
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return sk.getsockname()[1]


def measure(per_turbine: bool, steps: int, seed: int, model_files, gids, policy: str, work: Path,
            mpc_extra: dict, view: str = ""):
    """view: '' (no view node), 'idle' (the view node, no client) or 'client' (one subscribed
    to everything)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from msg_schemas.msg import MpcStatus, PowerCommand
    from wfc_ros.ros.node_util import QOS_COMMAND, QOS_DATA

    tag = f"{policy}{'_view_' + view if view else ''}"
    pf = work / f"params_{tag}.yaml"
    port = free_port()
    write_params_file(pf, {"identification": {"group_ids": gids, "initial_model_files": model_files},
                           "mpc": {"group_ids": gids, "autostart": True, "policy": policy, **mpc_extra},
                           "view": {"group_ids": gids, "port": port}})
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("e2e_receiver", context=ctx)
    got: dict = {}

    def on_cmd(g, m):
        k = round((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) / 1e8)
        got.setdefault(k, {})[g] = time.monotonic_ns()
    for g in gids:
        node.create_subscription(PowerCommand, f"/farm/group_{g}/p_ref", lambda m, g=g: on_cmd(g, m), QOS_COMMAND)
    status = []
    node.create_subscription(MpcStatus, "/mpc/status", lambda m: status.append(
        (m.solve_time_s, m.step_time_s, m.iterations, m.fallback, m.step)), QOS_DATA)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    sent_file = work / f"sent_{tag}.json"
    client = None
    try:
        with Children(work / f"logs_{tag}") as ch:
            ch.start("identification", node_command(NODE_MODULES["identification"], str(pf), "identification"))
            mpc = ch.start("mpc", node_command(NODE_MODULES["mpc"], str(pf), "mpc"))
            if view:
                ch.start("view", node_command(NODE_MODULES["view"], str(pf), "view"))
                from wfc_ros.tools.view_client import wait_for_port
                wait_for_port(port, 30.0, idle=lambda: ex.spin_once(timeout_sec=0.05))   # its server is up
                if view == "client":
                    client = ViewClient(port)
                    end = time.monotonic() + 30          # the view reads /grid/state for it
                    while node.count_subscribers("/grid/state") < 2 and time.monotonic() < end:
                        ex.spin_once(timeout_sec=0.05)
            end = time.monotonic() + 60
            while node.count_publishers(f"/farm/group_{gids[0]}/p_ref") < 1 and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            src = ch.start("source", [sys.executable, str(ROOT / "bench" / "e2e_source.py"), str(sent_file),
                                      "--steps", str(steps), "--seed", str(seed)]
                             + (["--per-turbine"] if per_turbine else []))
            while src.poll() is None:
                ex.spin_once(timeout_sec=0.01)
            SCHEDULING.add(scheduling(mpc.pid))  # as it ran (main() applies it after the node is up)
            t_end = time.monotonic() + 0.5
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.01)
            if src.returncode != 0:
                raise RuntimeError((work / f"logs_{tag}" / "source.log").read_text()[-2000:])
            if client is not None:
                FRAMES.append(client.close())
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    src_out = json.loads(sent_file.read_text())
    sent = {int(k): v for k, v in src_out["sent"].items()}
    # the first sample of a run opens the connections (about 0.1 s in every policy): reported
    # apart, the statistics are over samples 1..N
    lat = [(max(got[k].values()) - sent[k]) * 1e-9 for k in sorted(sent) if k > 0 and k in got and len(got[k]) == len(gids)]
    first = (max(got[0].values()) - sent[0]) * 1e-9 if 0 in got and len(got[0]) == len(gids) else float("nan")
    missing = sum(1 for k in sent if k not in got or len(got[k]) < len(gids))
    FIRST.append(first)
    return np.array(lat), missing, np.array(status, float).reshape(-1, 5), src_out["late"]


def name_key(name: str) -> str:
    return name.split()[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100, help="frequency samples per run (10 Hz; 100 = the paper's 10 s)")
    ap.add_argument("--seeds", type=int, default=3, help="runs per row, seeds 1..N")
    ap.add_argument("--farms", nargs="+", default=["3", "150"], help="which farms: 3 (groups) and/or 150 (turbines)")
    ap.add_argument("--thread-priority", type=int, default=None,
                    help="the MPC node's thread_priority (default: the node's, SCHED_FIFO 50; 0 = SCHED_OTHER)")
    ap.add_argument("--view", action="store_true",
                    help="the MPC without the view node, with it idle, and with a client subscribed to everything")
    a = ap.parse_args()
    mpc_extra = {} if a.thread_priority is None else {"thread_priority": a.thread_priority}
    if a.view:
        return main_view(a, mpc_extra)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for per, name in [x for x in ((False, "3 groups"), (True, "150 turbines")) if name_key(x[1]) in a.farms]:
            work = Path(d) / name.replace(" ", "_")
            work.mkdir()
            res = {}
            for seed in range(1, a.seeds + 1):
                print(f"[e2e] {name}, seed {seed}: fitting the initial models ...", file=sys.stderr, flush=True)
                (work / f"seed{seed}").mkdir()
                files, gids = models(per, seed, work / f"seed{seed}")
                for policy in ("mpc", "mppt"):
                    print(f"[e2e] {name}, seed {seed}: policy {policy}, {a.steps} samples at 10 Hz ...",
                          file=sys.stderr, flush=True)
                    lat, lost, st, late = measure(per, a.steps, seed, files, gids, policy, work / f"seed{seed}",
                                                    mpc_extra)
                    if policy in res:
                        p_lat, p_lost, p_st, p_late = res[policy]
                        lat, lost, st, late = (np.concatenate([p_lat, lat]), p_lost + lost,
                                               np.vstack([p_st, st]), p_late + late)
                    res[policy] = (lat, lost, st, late)
            rows.append((name, res))
    ms = lambda x: f"{x * 1e3:.2f}"  # noqa: E731
    print(f"MPC node process: {', '.join(sorted(SCHEDULING))} (thread_priority "
          f"{'default' if a.thread_priority is None else a.thread_priority}); the other processes SCHED_OTHER")
    print("first sample of each run (ms): " + ", ".join(f"{x * 1e3:.1f}" for x in FIRST) + "\n")
    print("| farm | MPC policy | samples | lost | median (ms) | p99 (ms) | max (ms) | p99 ratio vs mppt peer | "
          "node step median / p99 (ms) | QP solve median (ms) | OSQP iterations median | fallbacks | "
          "plant steps without P_ref in 90 ms | goal p99 (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, res in rows:
        peer99 = np.percentile(res["mppt"][0], 99)
        for policy in ("mpc", "mppt"):
            lat, lost, st, late = res[policy]
            goal = "20" if name == "150 turbines" and policy == "mpc" else "-"
            print(f"| {name} | {policy} | {len(lat)} | {lost} | {ms(np.median(lat))} | {ms(np.percentile(lat, 99))} | "
                  f"{ms(lat.max())} | {np.percentile(lat, 99) / peer99:.2f} | "
                  f"{ms(np.median(st[:, 1]))} / {ms(np.percentile(st[:, 1], 99))} | {ms(np.median(st[:, 0]))} | "
                  f"{np.median(st[:, 2]):.0f} | {int(st[:, 3].sum())} | {late} | {goal} |")
    for name, res in rows:
        st = res["mpc"][2]
        fb = st[st[:, 3] > 0]
        if len(fb):
            print(f"\n{name}, policy mpc: fallbacks at steps {fb[:, 4].astype(int).tolist()} "
                  f"(OSQP iterations {fb[:, 2].astype(int).tolist()})")


VIEWS = (("", "no view (the peer)"), ("idle", "view node, no client"), ("client", "view node, a client on every channel"))


def main_view(a, mpc_extra) -> None:
    """The MPC policy's end-to-end latency without the view, with it idle, with a client."""
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for per, name in [x for x in ((False, "3 groups"), (True, "150 turbines")) if name_key(x[1]) in a.farms]:
            res = {v: [] for v, _ in VIEWS}
            for seed in range(1, a.seeds + 1):
                work = Path(d) / f"{name.replace(' ', '_')}_seed{seed}"
                work.mkdir()
                files, gids = models(per, seed, work)
                for r, (v, label) in enumerate(VIEWS if seed % 2 else VIEWS[::-1]):   # alternate the order
                    print(f"[e2e] {name}, seed {seed}: {label} ...", file=sys.stderr, flush=True)
                    lat, lost, st, late = measure(per, a.steps, seed, files, gids, "mpc", work, mpc_extra, v)
                    res[v].append((lat, lost, int(st[:, 3].sum()) if len(st) else 0))
            rows.append((name, res))
    ms = lambda x: f"{x * 1e3:.2f}"  # noqa: E731
    print(f"\n{a.seeds} runs per row of {a.steps} samples; the client received {sum(FRAMES)} frames in all\n")
    print("The spread of one configuration from run to run (its runs' medians and p99s, lowest to "
          "highest) is the noise a difference between rows is judged against.\n")
    print("| farm | view | samples | lost | median (ms) | runs' medians (ms) | p99 (ms) | runs' p99s (ms) | "
          "p99 ratio vs no view | MPC fallbacks |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, res in rows:
        cat = {v: np.concatenate([x[0] for x in runs]) for v, runs in res.items()}
        peer99 = np.percentile(cat[""], 99)
        for v, label in VIEWS:
            lat = cat[v]
            meds = [np.median(x[0]) for x in res[v]]
            p99s = [np.percentile(x[0], 99) for x in res[v]]
            print(f"| {name} | {label} | {len(lat)} | {sum(x[1] for x in res[v])} | {ms(np.median(lat))} | "
                  f"{ms(min(meds))}-{ms(max(meds))} | {ms(np.percentile(lat, 99))} | {ms(min(p99s))}-{ms(max(p99s))} | "
                  f"{np.percentile(lat, 99) / peer99:.2f} | {sum(x[2] for x in res[v])} |")


if __name__ == "__main__":
    main()
