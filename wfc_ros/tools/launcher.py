"""`wfc up SCENARIO.yaml`: the whole graph as separate processes, watched and stopped cleanly.

One params file is written into the output folder: the scenario's sections (grid,
turbine_group_<id>, and optionally identification, mpc, recorder), every one validated
before anything starts, plus what `up` decides (subscriber counts, the bag path, the MPC's
autostart, the initial models). Each node gets it with `--ros-args --params-file`. The
launcher starts the groups, the identification, MPC and recorder nodes, then the grid;
prints live progress (sim time, frequency, policy, MPC step time, the worst diagnostic of
every node) once a second; and on Ctrl-C (or when the grid finishes its duration) stops the
grid first and the recorder last, so that the bag holds every message. A child that dies
is reported with the end of its log, the others are stopped, and the exit code is 1.
"""
from __future__ import annotations

import json
import signal
from collections import deque
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from sim_nodes.scenario import group_node_name, scenario_from_sections, scenario_sections
from wfc_ros.core.params import ParamError, section_values
from wfc_ros.ros.params_file import read_params_file, write_params_file

CONTROLLER_NODES = ("identification", "mpc", "recorder")
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
DRAIN_S = 0.5  # after the grid stops, the monitor still takes what is in flight (its counts = the bag's)


def node_schemas() -> dict:
    """Every node's parameter schema, by params-file section (the groups share one)."""
    from sim_nodes.scenario import GRID_NODE_PARAMS, GROUP_NODE_PARAMS
    from wfc_ros.ros.identification_node import IDENT_NODE_PARAMS
    from wfc_ros.ros.mpc_node import MPC_NODE_PARAMS
    from wfc_ros.ros.recorder_node import RECORDER_PARAMS
    return {"grid": GRID_NODE_PARAMS, "turbine_group_<id>": GROUP_NODE_PARAMS, "identification": IDENT_NODE_PARAMS,
            "mpc": MPC_NODE_PARAMS, "recorder": RECORDER_PARAMS}


@dataclass
class Plan:
    """What `wfc up` starts: node name -> module, and the params file they all read."""
    out: Path
    params_file: Path
    nodes: dict = field(default_factory=dict)      # name -> module, in start order (grid last)
    policy: str = "mpc"
    duration_s: float = 0.0
    bag_dir: Path | None = None
    record_first: list = field(default_factory=list)  # the recorder reads these before the grid starts


def plan_graph(scenario_path: Path, out: Path, policy: str | None = None, bag: bool = True,
               history: bool = True, log=print) -> Plan:
    """Validate every section of the scenario and write OUT/params.yaml (ParamError if bad)."""
    from wfc_ros.tools.scenarios import mpc_scenario
    from wfc_ros.tools.graph import NODE_MODULES, mpc_topics

    sections = read_params_file(scenario_path)
    sc = scenario_from_sections(sections, str(scenario_path))
    gids = [g["group_id"] for g in sc.groups]
    known = {"**", "grid", *CONTROLLER_NODES, *(group_node_name(g) for g in gids)}
    for name in sections:
        if name not in known:
            raise ParamError(f"{scenario_path}: section '{name}' is not a node of this graph "
                             f"(nodes: grid, {', '.join(group_node_name(g) for g in gids)}, "
                             f"{', '.join(CONTROLLER_NODES)})")
    ctrl = {}
    schemas = node_schemas()
    for name in CONTROLLER_NODES:
        schema = schemas[name]
        shared = {"group_ids": gids, "dt_s": sc.dt_s} if name in ("identification", "mpc") else None
        ctrl[name] = section_values(sections, name, schema, str(scenario_path), shared)
        if name in ("identification", "mpc") and (ctrl[name]["group_ids"] != gids or ctrl[name]["dt_s"] != sc.dt_s):
            raise ParamError(f"{scenario_path}: {name}: group_ids and dt_s must be the grid's ({gids}, {sc.dt_s} s)")
    mpc = ctrl["mpc"]
    if policy is not None:
        mpc["policy"] = policy
    if "autostart" not in sections.get("mpc", {}):
        mpc["autostart"] = True  # `up` is the lifecycle manager: configure and activate at start
    # the groups follow the central P_ref step by step and fall back to local droop without it
    sc = mpc_scenario(sc, mpc["kdf_pu_per_hz"])
    out.mkdir(parents=True, exist_ok=True)
    ident = ctrl["identification"]
    if history and not [f for f in ident["initial_model_files"] if f]:
        from wfc_ros.tools.history import history_models, save_models
        log("fitting the initial SDMD models on 10 min of pre-run history per group ...")
        paths = save_models(history_models(sc, per_unit=False), out / "models")
        ident["initial_model_files"] = [paths[g][0] for g in gids]
    bag_dir = None
    nodes = {group_node_name(g): NODE_MODULES["turbine_group"] for g in gids}
    nodes.update(identification=NODE_MODULES["identification"], mpc=NODE_MODULES["mpc"])
    out_sections = scenario_sections(sc)
    monitor = 1
    readers = 2  # identification, MPC
    if bag:
        bag_dir = out / "bag"
        if bag_dir.exists():
            raise ParamError(f"{bag_dir} exists: choose another --out, or remove it")
        ctrl["recorder"]["bag_path"] = str(bag_dir)
        nodes["recorder"] = NODE_MODULES["recorder"]
        readers += 1
    nodes["grid"] = NODE_MODULES["grid"]
    out_sections["grid"]["min_subscribers"] = len(gids) + 1 + (1 if bag else 0) + monitor  # groups, MPC, recorder, us
    for g in gids:
        out_sections[group_node_name(g)]["min_subscribers"] = 1 + readers  # grid + readers
    for name in CONTROLLER_NODES:
        if name in nodes:
            out_sections[name] = ctrl[name]
    pf = out / "params.yaml"
    write_params_file(pf, out_sections)
    record_first = mpc_topics(gids) if bag and mpc["autostart"] else []
    return Plan(out, pf, nodes, mpc["policy"], sc.grid["duration_s"], bag_dir, record_first)


class Monitor:
    """A node in the launcher's process: /grid/state, /mpc/status and /diagnostics, for the
    progress line and the summary."""

    def __init__(self, ctx):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node

        from msg_schemas.msg import GridState, MpcStatus
        from wfc_ros.ros.node_util import QOS_DATA, QOS_DIAGNOSTICS
        self.node = Node("wfc_up_monitor", context=ctx)
        self.grid = None
        self.grid_count = 0
        self.status = None
        self.steps = 0
        self.step_ms = deque(maxlen=100)   # the last 100 steps, for the progress line
        self.fallbacks = 0
        self.health: dict = {}   # node -> worst level name of its last DiagnosticArray
        self.node.create_subscription(GridState, "/grid/state", self.on_grid, QOS_DATA)
        self.node.create_subscription(MpcStatus, "/mpc/status", self.on_status, QOS_DATA)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diag, QOS_DIAGNOSTICS)

    def on_grid(self, m):
        self.grid = m
        self.grid_count += 1

    def on_status(self, m):
        self.status = m
        self.steps += 1
        self.step_ms.append(m.step_time_s * 1e3)
        self.fallbacks += bool(m.fallback)

    def on_diag(self, arr):
        worst: dict = {}
        for s in arr.status:
            node = s.name.split(":")[0]
            lvl = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            worst[node] = max(worst.get(node, 0), lvl)
        for node, lvl in worst.items():
            self.health[node] = LEVELS.get(lvl, str(lvl))

    def line(self) -> str:
        import numpy as np
        if self.grid is None:
            return "waiting for the grid's first sample ..."
        g = self.grid
        t = (g.header.stamp.sec + g.header.stamp.nanosec * 1e-9)
        s = f"t {t:7.1f} s  f {g.frequency_hz:7.3f} Hz"
        if self.status is not None:
            recent = np.array(self.step_ms)
            s += (f"  policy {self.status.policy}  MPC step {np.median(recent):.1f} ms"
                  f" (p99 {np.percentile(recent, 99):.1f})  fallbacks {self.fallbacks}")
        if self.health:
            s += "  | " + " ".join(f"{n}:{lvl}" for n, lvl in sorted(self.health.items()))
        return s


def up(plan: Plan, log=None) -> int:
    """Start the plan's nodes, show progress, stop them all. Returns the exit code."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from wfc_ros.tools.graph import Children, node_command, wait_for_recorder

    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    tty = sys.stderr.isatty()

    def say(text):  # below the progress line, which a terminal redraws in place
        log(("\n" if tty else "") + text)
    interrupted = []
    old = {s: signal.signal(s, lambda *a: interrupted.append(a[0])) for s in (signal.SIGINT, signal.SIGTERM)}
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    mon = Monitor(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(mon.node)
    code = 0
    reported: list = []
    ch = Children(plan.out / "logs")
    try:
        for name, module in plan.nodes.items():
            if name == "grid" and plan.record_first:
                wait_for_recorder(mon.node, ex, ch, plan.record_first, lambda: bool(interrupted), log)
            ch.start(name, node_command(module, plan.params_file, name))
        log(f"started {', '.join(plan.nodes)} (logs in {plan.out / 'logs'}); Ctrl-C stops the graph")
        last = time.monotonic()
        while True:
            ex.spin_once(timeout_sec=0.05)
            if interrupted:
                say("interrupted: stopping the graph")
                break
            dead = ch.dead()
            reported = [(n, rc) for n, rc in dead if rc != 0]
            if reported:
                for n, rc in reported:
                    say(f"node '{n}' exited with code {rc}; end of its log:\n" + tail(plan.out / "logs" / f"{n}.log"))
                log("stopping the other nodes")
                code = 1
                break
            if ("grid", 0) in dead:
                say("the grid finished its duration: stopping the graph")
                break
            if time.monotonic() - last >= 1.0:
                last = time.monotonic()
                line = mon.line()
                if tty:
                    sys.stderr.write("\r" + line[:200] + "\x1b[K")
                    sys.stderr.flush()
                else:
                    log(line)
    finally:
        middle = [n for n in plan.nodes if n not in ("grid", "recorder")]
        unclean = ch.stop(5.0, {"grid"})
        drain_until = time.monotonic() + DRAIN_S  # count what the grid sent before it stopped
        while time.monotonic() < drain_until:
            ex.spin_once(timeout_sec=0.02)
        unclean += ch.stop_in_order([middle, ["recorder"]])
        ex.shutdown()
        mon.node.destroy_node()
        rclpy.shutdown(context=ctx)
        for s, h in old.items():
            signal.signal(s, h)
    for n, rc in ch.dead():
        if rc != 0 and (n, rc) not in reported and n not in unclean:
            log(f"node '{n}' exited with code {rc} while stopping; see {plan.out / 'logs' / (n + '.log')}")
            code = 1
    if unclean:
        log(f"node(s) {unclean} did not stop on SIGINT and were terminated")
        code = code or 1
    summary = {"exit_code": code, "grid_samples_seen": mon.grid_count, "mpc_steps_seen": mon.steps,
               "mpc_fallbacks_seen": mon.fallbacks, "health": mon.health,
               "bag": str(plan.bag_dir) if plan.bag_dir else None}
    if plan.bag_dir is not None and (plan.bag_dir / "metadata.yaml").exists():
        summary.update(bag_summary(plan.bag_dir))
    (plan.out / "up_summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    log(f"done (exit code {code}): {mon.grid_count} grid samples, {mon.steps} MPC steps"
        + (f"; bag {plan.bag_dir} ({summary.get('bag_messages', 0)} messages)" if plan.bag_dir else ""))
    return code


def bag_summary(bag_dir: Path) -> dict:
    from wfc_ros.tools import bag_tools
    from wfc_ros.ros.bag import BagError, read_bag
    try:
        b = read_bag(bag_dir)
    except BagError as exc:
        return {"bag_problems": [str(exc)]}
    out = {"bag_messages": len(b.messages),
           "bag_topics": bag_tools.info(b)["topics"],
           "bag_problems": b.problems}
    try:
        m = bag_tools.metrics(b)
        out.update(nadir_hz=m["nadir_hz"], rotor_speed_distortion_pu_per_s=m["rotor_speed_distortion_pu_per_s"])
    except (ValueError, KeyError, RuntimeError, IndexError):
        pass  # a run stopped before its first full step has no metrics
    return out


def tail(path: Path, n: int = 12) -> str:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return "    (no log)"
    return "\n".join("    " + ln for ln in lines[-n:])
