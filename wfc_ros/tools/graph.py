"""Run a scenario through the ROS graph: every node its own process, the run's data
collected by a node in this process into the same RunLog the in-process path produces."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from wfc_ros.core.runlog import GROUP_FIELDS, RunLog
from sim_nodes.scenario import Scenario, group_node_name, scenario_sections
from wfc_ros.ros.params_file import write_params_file

NODE_MODULES = {
    "grid": "sim_nodes.grid_node",
    "turbine_group": "sim_nodes.turbine_group_node",
    "identification": "wfc_ros.ros.identification_node",
    "mpc": "wfc_ros.ros.mpc_node",
    "recorder": "wfc_ros.ros.recorder_node",
}


def node_command(module: str, params_file: str, name: str | None = None, extra=()) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    if name:
        cmd += ["-r", f"__node:={name}"]
    return cmd + list(extra)


class Children:
    """Child processes that are always stopped: SIGINT, then SIGTERM, then SIGKILL."""

    def __init__(self, log_dir: Path):
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.log_dir = log_dir
        log_dir.mkdir(parents=True, exist_ok=True)

    def start(self, name: str, cmd: list[str], env=None) -> subprocess.Popen:
        out = open(self.log_dir / f"{name}.log", "w")
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        self.procs.append((name, p))
        return p

    def dead(self) -> list[tuple[str, int]]:
        return [(n, p.returncode) for n, p in self.procs if p.poll() is not None]

    def stop(self, timeout_s: float = 5.0, names=None) -> list[str]:
        """Stop the children (or those named); returns the names that ignored SIGINT."""
        unclean = []
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [(n, p) for n, p in self.procs if p.poll() is None and (names is None or n in names)]
            if not alive:
                break
            if sig != signal.SIGINT:
                unclean += [n for n, _ in alive if n not in unclean]
            for _, p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            t0 = time.monotonic()
            while time.monotonic() - t0 < timeout_s and any(p.poll() is None for _, p in alive):
                time.sleep(0.02)
        for n, p in self.procs:
            if names is None or n in names:
                p.wait()
        return unclean

    def stop_in_order(self, groups, timeout_s: float = 5.0) -> list[str]:
        """Stop the named groups one after the other (e.g. the grid, ..., the recorder last)."""
        unclean = []
        for names in groups:
            unclean += self.stop(timeout_s, set(names))
        return unclean + self.stop(timeout_s)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


RECORDER_WAIT_S = 60.0  # for the recorder to read the given topics before the grid starts
SETTLE_S = 0.3  # then for the publishers to match it (DDS matching is not symmetric)
STATUS_GRACE_S = 5.0  # after the grid's last step, for the MPC's last status


def mpc_topics(gids) -> list[str]:
    """The MPC's volatile outputs, published from the first step."""
    return [f"/farm/group_{g}/p_ref" for g in gids] + ["/mpc/status"]


def _spin_until(ex, ch: Children, done, timeout_s: float, stop=lambda: False) -> bool:
    """Spin ``ex`` until ``done()``, a child dies, ``stop()`` or timeout_s; True if done()."""
    end = time.monotonic() + timeout_s
    ok = done()
    while not ok and time.monotonic() < end and not stop() and not [d for d in ch.dead() if d[1] != 0]:
        ex.spin_once(timeout_sec=0.05)
        ok = done()
    return ok


def _settle(ex) -> None:
    """SETTLE_S more of spinning: our side matched, theirs may not have yet."""
    settle = time.monotonic() + SETTLE_S
    while time.monotonic() < settle:
        ex.spin_once(timeout_sec=0.02)


def wait_for_recorder(node, ex, ch: Children, topics, stop=lambda: False, log=print,
                      timeout_s: float = RECORDER_WAIT_S) -> None:
    """Before the grid starts: spin ``ex`` until the node 'recorder' subscribes to every topic
    (graph view: it finds topics by discovery, and the MPC's exist once it is configured), a
    child dies, or ``stop()``; then SETTLE_S."""
    end = time.monotonic() + timeout_s

    def missing():
        return [t for t in topics if not any(i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(t))]
    if not _spin_until(ex, ch, lambda: not missing(), timeout_s, stop) and time.monotonic() >= end:
        log(f"the recorder does not read {missing()} after {timeout_s:g} s: starting anyway, "
            "their first messages may be missing from the bag")
    _settle(ex)


def wait_for_status_reader(sub, ex, ch: Children, timeout_s: float) -> None:
    """Spin ``ex`` until ``sub`` has matched a publisher (the MPC's /mpc/status), a child
    dies, or timeout_s; then SETTLE_S. Volatile QoS: a status sent before the match is lost."""
    _spin_until(ex, ch, lambda: sub.get_publisher_count() >= 1, timeout_s)
    _settle(ex)


def collect_run(scenario: Scenario, out_dir: Path, extra_nodes=(), timeout_s: float = 600.0,
                progress=None, state_subscribers: int = 0, grid_subscribers: int = 0,
                bag_dir: Path | None = None) -> RunLog:
    """Start grid + group nodes (+ extra (name, cmd) pairs), collect until the grid's last step.

    ``state_subscribers`` / ``grid_subscribers``: other nodes (extra or started elsewhere)
    that subscribe every group's state / /grid/state; the run starts only once they are
    connected, so they see every sample. With an extra node 'mpc', the grid starts once this
    collector reads its /mpc/status, which is collected into ``log.mpc_status`` (one dict per
    step); a run without any status is an error. ``bag_dir``: record every topic there (recorder
    node, rosbag2 MCAP), from the first sample to the last."""
    if bag_dir is not None:
        rec_params = Path(out_dir) / "recorder_params.yaml"
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        write_params_file(rec_params, {"recorder": {"bag_path": str(bag_dir)}})
        extra_nodes = [("recorder", node_command(NODE_MODULES["recorder"], str(rec_params), "recorder")),
                       *extra_nodes]
        state_subscribers += 1
        grid_subscribers += 1
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from msg_schemas.msg import GridState, MpcStatus, TurbineGroupState
    from wfc_ros.ros.node_util import QOS_DATA, from_time_msg

    out_dir.mkdir(parents=True, exist_ok=True)
    sections = scenario_sections(scenario)
    gids = [g["group_id"] for g in scenario.groups]
    n_extra_subs = 1  # this collector
    sections["grid"]["min_subscribers"] = (len(gids) + n_extra_subs + grid_subscribers
                                           + sections["grid"].get("min_subscribers", 0))
    for g in scenario.groups:
        sections[group_node_name(g["group_id"])]["min_subscribers"] = 1 + n_extra_subs + state_subscribers
    params_file = out_dir / "params.yaml"
    write_params_file(params_file, sections)
    dt_ns = int(round(scenario.dt_s * 1e9))
    k_end = int(round(scenario.grid["duration_s"] / scenario.dt_s))

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("wfc_run_collector", context=ctx)
    grid_msgs: dict[int, GridState] = {}
    arrival: dict[int, float] = {}  # wall time each grid step arrived (for benchmarks)

    def on_grid(m):
        grid_msgs[int(m.step)] = m
        arrival[int(m.step)] = time.perf_counter()
    group_msgs: dict[int, dict[int, TurbineGroupState]] = {g: {} for g in gids}
    node.create_subscription(GridState, "/grid/state", on_grid, QOS_DATA)
    for g in gids:
        node.create_subscription(TurbineGroupState, f"/farm/group_{g}/state",
                                 lambda m, g=g: group_msgs[g].__setitem__(from_time_msg(m.header.stamp) // dt_ns, m),
                                 QOS_DATA)
    mpc_status: dict[int, dict] = {}
    status_sub = node.create_subscription(MpcStatus, "/mpc/status",
                                          lambda m: mpc_status.__setitem__(int(m.step), status_dict(m)), QOS_DATA)
    with_mpc = any(name == "mpc" for name, _ in extra_nodes)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        with Children(out_dir / "logs") as ch:
            for g in gids:
                name = group_node_name(g)
                ch.start(name, node_command(NODE_MODULES["turbine_group"], params_file, name))
            for name, cmd in extra_nodes:
                ch.start(name, cmd)
            if with_mpc:  # this collector, and the recorder if any, read the MPC's status from step 0
                wait_for_status_reader(status_sub, ex, ch, timeout_s=RECORDER_WAIT_S)
                if bag_dir is not None:
                    wait_for_recorder(node, ex, ch, mpc_topics(gids))
            ch.start("grid", node_command(NODE_MODULES["grid"], params_file, "grid"))
            t0 = time.monotonic()
            t_done = None  # when the grid's last step and every group's arrived
            last_report = 0.0
            while True:
                ex.spin_once(timeout_sec=0.05)
                if k_end in grid_msgs and all(k_end in group_msgs[g] for g in gids):
                    t_done = t_done or time.monotonic()
                    if (not with_mpc or k_end - 1 in mpc_status
                            or time.monotonic() - t_done > STATUS_GRACE_S):
                        if extra_nodes:  # let the other nodes (a recorder) take the last samples
                            t_end = time.monotonic() + 0.5
                            while time.monotonic() < t_end:
                                ex.spin_once(timeout_sec=0.05)
                        break
                dead = [(n, rc) for n, rc in ch.dead() if rc != 0]
                if dead:
                    raise RuntimeError(f"node(s) exited early: {dead}; see {out_dir / 'logs'}")
                if time.monotonic() - t0 > timeout_s:
                    raise TimeoutError(f"run did not finish in {timeout_s} s; see {out_dir / 'logs'}")
                if progress and grid_msgs and time.monotonic() - last_report > 1.0:
                    k = max(grid_msgs)
                    progress(k * scenario.dt_s, grid_msgs[k].frequency_hz)
                    last_report = time.monotonic()
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    if with_mpc and not mpc_status:
        raise RuntimeError(f"the MPC node published no /mpc/status during the run; see {out_dir / 'logs' / 'mpc.log'}")
    log = log_from_messages(scenario, grid_msgs, group_msgs, k_end)
    log.step_wall_s = np.diff([arrival[k] for k in range(k_end + 1)])
    log.mpc_status = [mpc_status[k] for k in sorted(mpc_status)]
    return log


STATUS_FIELDS = ("step", "policy", "kdf_pu_per_hz", "delta_f_hz", "solver_status", "iterations",
                 "solve_time_s", "step_time_s", "objective", "droop_tracking_error_pu", "fallback",
                 "fallback_reason", "saturated", "units")


def status_dict(m) -> dict:
    return {f: getattr(m, f) for f in STATUS_FIELDS}


def log_from_messages(scenario: Scenario, grid_msgs: dict, group_msgs: dict, k_end: int) -> RunLog:
    log = RunLog(scenario.dt_s)
    missing = [k for k in range(k_end + 1) if k not in grid_msgs]
    if missing:
        raise RuntimeError(f"lost grid samples at steps {missing[:10]}")
    for k in range(k_end + 1):
        m = grid_msgs[k]
        log.add_grid(k * scenario.dt_s, m.frequency_hz, m.p_wind_mw)
    for gid, msgs in group_msgs.items():
        lost = [k for k in range(k_end + 1) if k not in msgs]
        if lost:
            raise RuntimeError(f"lost group {gid} samples at steps {lost[:10]}")
        first = msgs[0]
        log.unit_rating_mw[gid] = first.rated_power_mw
        log.turbines_per_unit[gid] = first.turbines_per_unit
        for k in range(k_end + 1):
            m = msgs[k]
            log.add_group(gid, {f: np.asarray(getattr(m, f), float) for f in GROUP_FIELDS})
    return log
