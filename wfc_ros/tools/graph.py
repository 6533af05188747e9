"""The graph as separate processes, started, watched and stopped from here.

`wfc run` (collect_run): the plant nodes (+ identification and MPC), the run's data collected
by a node in this process into the same RunLog the in-process path produces.

`wfc up SCENARIO.yaml` (plan_graph, up): one params file is written into the output folder,
the scenario's sections (grid, turbine_group_<id>, and optionally identification, mpc,
recorder), every one validated before anything starts, plus what `up` decides (start-up
counts, the bag path, the MPC's autostart, the initial models). The groups, the
identification, MPC and recorder nodes start, then the grid; a monitor prints live progress
(sim time, frequency, policy, MPC step time, the worst diagnostic of every node) once a
second; on Ctrl-C (or when the grid finishes its duration) the grid stops first and the
recorder last, so that the bag holds every message. A child that dies is reported with the
end of its log, the others are stopped, and the exit code is 1.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wfc_ros.core.runlog import RunLog
from sim_nodes.farm import run_context
from sim_nodes.scenario import Scenario, group_node_name, scenario_from_sections, scenario_sections
from wfc_ros.core.params import ParamError, section_values
from wfc_ros.ros.params_file import read_params_file, write_params_file

NODE_MODULES = {
    "grid": "sim_nodes.grid_node",
    "turbine_group": "sim_nodes.turbine_group_node",
    "identification": "wfc_ros.ros.identification_node",
    "mpc": "wfc_ros.ros.mpc_node",
    "recorder": "wfc_ros.ros.recorder_node",
    "view": "wfc_ros.ros.view_node",
}


def node_command(module: str, params_file: str, name: str | None = None, extra=()) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)]
    if name:
        cmd += ["-r", f"__node:={name}"]
    return cmd + list(extra)


PUBLISHED_LINE = re.compile(r"\]: published: (\{.*\})")   # node_util.run_node's count at exit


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

    def restart(self, name: str, cmd: list[str]) -> subprocess.Popen:
        """Start ``name`` again in place of its dead process; its log continues."""
        out = open(self.log_dir / f"{name}.log", "a")
        out.write(f"\n--- restarted by the supervisor at {time.strftime('%H:%M:%S')} ---\n")
        out.flush()
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs = [(n, q) if n != name else (n, p) for n, q in self.procs]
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


def teardown_bounded(rc: int, log_text: str) -> bool:
    """A node ended by its own DDS-teardown bound (``node_util.run_node``: SIGALRM) after its
    work was delivered and its publications logged (PUBLISHED_LINE): not a failure of the run."""
    return rc == -signal.SIGALRM and PUBLISHED_LINE.search(log_text) is not None


RECORDER_WAIT_S = 60.0  # for the recorder to read the given topics before the grid starts
SETTLE_S = 0.3  # then for the publishers to match it (DDS matching is not symmetric)
STATUS_GRACE_S = 5.0  # after the grid's last step, for the MPC's last status
DRAIN_S = 0.5  # after the grid stops, our node still takes what is in flight (its counts = the bag's)


def startup_counts(n_groups: int, nodes, grid_observers: int = 0, state_observers: int = 0) -> tuple[int, int]:
    """(the grid's min_subscribers, each group's min_subscribers) for a graph with the
    controller-side ``nodes`` (of identification, mpc, recorder): the grid takes its first step
    once every group, the MPC and the recorder (+ ``grid_observers`` in the launching process)
    read /grid/state; a group announces itself once the grid, the identification node, the MPC
    and the recorder (+ ``state_observers``) read its state. `wfc up`, `wfc run` and the launch
    file all take their counts from here."""
    nodes = set(nodes)
    grid = n_groups + len(nodes & {"mpc", "recorder"}) + grid_observers
    group = 1 + len(nodes & {"identification", "mpc", "recorder"}) + state_observers
    return grid, group


class Session:
    """The launching process's side of a graph run: an rclpy context with one node of its own
    (a collector or a monitor), its executor, and the child processes; closed in order."""

    def __init__(self, node_name: str, log_dir: Path, own_signals: bool = False):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        self.ctx = Context()
        opts = {"signal_handler_options": SignalHandlerOptions.NO} if own_signals else {}
        rclpy.init(context=self.ctx, **opts)
        self.node = Node(node_name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ch = Children(log_dir)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def failed(self) -> list[tuple[str, int]]:
        return [(n, rc) for n, rc in self.ch.dead() if rc != 0]

    def stop(self, names) -> list[str]:
        """Stop the grid, take what it sent (DRAIN_S), then the other nodes, the recorder last;
        returns the names that ignored SIGINT."""
        unclean = self.ch.stop(5.0, {"grid"})
        self.spin(DRAIN_S)
        middle = [n for n in names if n not in ("grid", "recorder")]
        return unclean + self.ch.stop_in_order([middle, ["recorder"]])

    def close(self) -> None:
        import rclpy
        self.ch.stop()
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)

    def close_bounded(self) -> None:
        """close() with the nodes' teardown bound (node_util.run_node): a DDS teardown that hangs
        (seen in this process too, once every children had ended) ends the process by SIGALRM's
        default action after TEARDOWN_TIMEOUT_S. Call it last, once the run's files are written:
        up_exit_code reads the verdict from them."""
        from wfc_ros.ros.node_util import TEARDOWN_TIMEOUT_S
        self.ch.stop()
        old = signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.alarm(TEARDOWN_TIMEOUT_S)
        self.close()
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def up_exit_code(returncode: int, out: Path) -> int:
    """The exit code of a `wfc up` run: its own, or, if its DDS teardown hung after it wrote
    OUT/up_summary.json (Session.close_bounded: SIGALRM), the one that summary records."""
    if returncode == -signal.SIGALRM:
        try:
            return int(json.loads((Path(out) / "up_summary.json").read_text())["exit_code"])
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return returncode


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
                progress=None, bag_dir: Path | None = None, also_running=()) -> RunLog:
    """Start grid + group nodes (+ extra (name, cmd) pairs of identification / mpc), collect
    until the grid's last step. ``also_running``: names of such nodes started elsewhere.

    The run starts only once every other node is connected (startup_counts), so they see
    every sample. With an extra node 'mpc', the grid starts once this collector reads its
    /mpc/status, which is collected into ``log.mpc_status`` (one dict per step); a run without
    any status is an error. ``bag_dir``: record every topic there (recorder node, rosbag2
    MCAP), from the first sample to the last."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if bag_dir is not None:
        rec_params = Path(out_dir) / "recorder_params.yaml"
        write_params_file(rec_params, {"recorder": {"bag_path": str(bag_dir)}})
        extra_nodes = [("recorder", node_command(NODE_MODULES["recorder"], str(rec_params), "recorder")),
                       *extra_nodes]
    from msg_schemas.msg import GridState, MpcStatus, TurbineGroupState
    from wfc_ros.ros.convert import from_time_msg, log_from_messages, status_dict
    from wfc_ros.ros.node_util import QOS_DATA

    sections = scenario_sections(scenario)
    gids = [g["group_id"] for g in scenario.groups]
    names = [name for name, _ in extra_nodes]
    grid_min, group_min = startup_counts(len(gids), [*names, *also_running], grid_observers=1, state_observers=1)  # + this collector
    sections["grid"]["min_subscribers"] = grid_min + sections["grid"].get("min_subscribers", 0)
    for g in scenario.groups:
        sections[group_node_name(g["group_id"])]["min_subscribers"] = group_min
    params_file = out_dir / "params.yaml"
    write_params_file(params_file, sections)
    dt_ns = int(round(scenario.dt_s * 1e9))
    k_end = int(round(scenario.grid["duration_s"] / scenario.dt_s))

    ses = Session("wfc_run_collector", out_dir / "logs")
    node, ex, ch = ses.node, ses.ex, ses.ch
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
    with_mpc = "mpc" in names
    try:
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
                if not with_mpc or k_end - 1 in mpc_status or time.monotonic() - t_done > STATUS_GRACE_S:
                    break
            dead = ses.failed()
            if dead:
                raise RuntimeError(f"node(s) exited early: {dead}; see {out_dir / 'logs'}")
            if time.monotonic() - t0 > timeout_s:
                raise TimeoutError(f"run did not finish in {timeout_s} s; see {out_dir / 'logs'}")
            if progress and grid_msgs and time.monotonic() - last_report > 1.0:
                k = max(grid_msgs)
                progress(k * scenario.dt_s, grid_msgs[k].frequency_hz)
                last_report = time.monotonic()
        ses.stop([name for name, _ in ch.procs])  # the recorder last: it takes the last samples
    finally:
        ses.close()
    if with_mpc and not mpc_status:
        raise RuntimeError(f"the MPC node published no /mpc/status during the run; see {out_dir / 'logs' / 'mpc.log'}")
    log = log_from_messages(scenario.dt_s, grid_msgs, group_msgs, k_end)
    log.event_time_s, log.kdf_pu_per_hz = run_context(scenario).values()
    log.step_wall_s = np.diff([arrival[k] for k in range(k_end + 1)])
    log.mpc_status = [mpc_status[k] for k in sorted(mpc_status)]
    return log


# -- wfc up: the whole graph from one scenario file ------------------------------------
CONTROLLER_NODES = ("identification", "mpc", "recorder")
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def node_schemas() -> dict:
    """Every node's parameter schema, by params-file section (the groups share one)."""
    from sim_nodes.scenario import GRID_NODE_PARAMS, GROUP_NODE_PARAMS
    from wfc_ros.core.identification import IDENT_NODE_PARAMS
    from wfc_ros.core.controller import MPC_NODE_PARAMS
    from wfc_ros.ros.recorder_node import RECORDER_PARAMS
    from wfc_ros.ros.fault_node import FAULT_NODE_PARAMS
    from wfc_ros.ros.view_node import VIEW_PARAMS
    return {"grid": GRID_NODE_PARAMS, "turbine_group_<id>": GROUP_NODE_PARAMS, "identification": IDENT_NODE_PARAMS,
            "mpc": MPC_NODE_PARAMS, "recorder": RECORDER_PARAMS, "fault": FAULT_NODE_PARAMS, "view": VIEW_PARAMS}


def start_view(bag_path, port: int, log=print, timeout_s: float = 30.0) -> "Children":
    """The view node as a child process, for the groups of the bag's topics, serving on
    ``port`` (it accepts connections when this returns); stop() the returned Children."""
    import tempfile
    from wfc_ros.ros.bag import read_bag
    from wfc_ros.tools.view_client import wait_for_port
    from wfc_ros.ros.params_file import write_params_file
    if not 0 <= int(port) <= 65535:
        raise ValueError(f"--view {port}: a port is 0-65535")
    gids = sorted({int(m.group(1)) for t in read_bag(bag_path).topics()
                   if (m := re.fullmatch(r"/farm/group_(\d+)/state", t))})
    d = Path(tempfile.mkdtemp(prefix="wfc_view_"))
    write_params_file(d / "view.yaml", {"view": {"port": int(port), "group_ids": gids or [1]}})
    ch = Children(d / "logs")
    ch.start("view", node_command(NODE_MODULES["view"], str(d / "view.yaml"), "view"))
    if not wait_for_port(port, timeout_s, alive=lambda: not ch.dead()):
        ch.stop()
        raise ValueError(f"the view did not serve on port {port} (its log: {d / 'logs'})")
    log(f"wfc replay: the view on ws://127.0.0.1:{port} (groups {gids}); layout docs/foxglove/wfc_layout.json")
    return ch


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
    kdf_pu_per_hz: float = 0.2                          # the requirement of the bag's derived view channels


def plan_graph(scenario_path: Path, out: Path, policy: str | None = None, bag: bool = True,
               history: bool = True, log=print, view_port: int | None = None) -> Plan:
    """Validate every section of the scenario and write OUT/params.yaml (ParamError if bad).
    view_port: also start the view node (the Foxglove WebSocket server) on this port."""
    from wfc_ros.tools.scenarios import mpc_scenario, waits_for_identification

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
        from wfc_ros.tools.history import cached_history_models, save_models
        log("fitting the initial SDMD models on 10 min of pre-run history per group ...")
        paths = save_models(cached_history_models(sc, per_unit=False), out / "models")
        ident["initial_model_files"] = [paths[g][0] for g in gids]
    if not [f for f in mpc["initial_model_files"] if f]:
        mpc["initial_model_files"] = list(ident["initial_model_files"])  # a restarted MPC needs no wait
    if "wait_for_identification" not in sections.get("mpc", {}):
        mpc["wait_for_identification"] = waits_for_identification(sc)
    if not [f for f in mpc["initial_model_files"] if f] and "model_wait_s" not in sections.get("mpc", {}):
        mpc["model_wait_s"] = 0.0   # online only: no model is on its way, join the tick at once
    bag_dir = None
    nodes = {group_node_name(g): NODE_MODULES["turbine_group"] for g in gids}
    nodes.update(identification=NODE_MODULES["identification"], mpc=NODE_MODULES["mpc"])
    out_sections = scenario_sections(sc)
    if bag:
        bag_dir = out / "bag"
        if bag_dir.exists():
            raise ParamError(f"{bag_dir} exists: choose another --out, or remove it")
        ctrl["recorder"]["bag_path"] = str(bag_dir)
        nodes["recorder"] = NODE_MODULES["recorder"]
    if view_port is not None:
        nodes["view"] = NODE_MODULES["view"]
    nodes["grid"] = NODE_MODULES["grid"]
    grid_min, group_min = startup_counts(len(gids), nodes, grid_observers=1)  # + the monitor
    out_sections["grid"]["min_subscribers"] = grid_min
    for g in gids:
        out_sections[group_node_name(g)]["min_subscribers"] = group_min
        # in real time the plant does not stop for its controller: a group waits at most one
        # step for its P_ref, then runs its local mode (unless the scenario says otherwise)
        if sc.grid.get("real_time") and not any("command_wait_s" in sections.get(n, {})
                                                for n in ("**", group_node_name(g))):
            out_sections[group_node_name(g)]["command_wait_s"] = sc.dt_s
    for name in CONTROLLER_NODES:
        if name in nodes:
            out_sections[name] = ctrl[name]
    if view_port is not None:
        out_sections["view"] = {"port": int(view_port), "group_ids": gids, "kdf_pu_per_hz": mpc["kdf_pu_per_hz"]}
    pf = out / "params.yaml"
    write_params_file(pf, out_sections)
    record_first = mpc_topics(gids) if bag and mpc["autostart"] else []
    return Plan(out, pf, nodes, mpc["policy"], sc.grid["duration_s"], bag_dir, record_first, mpc["kdf_pu_per_hz"])


class Monitor:
    """A node in the launcher's process: /grid/state, /mpc/status and /diagnostics, for the
    progress line and the summary."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray

        from msg_schemas.msg import GridState, MpcStatus
        from wfc_ros.ros.node_util import QOS_DATA, QOS_DIAGNOSTICS
        self.node = node
        self.grid = None
        self.grid_count = 0
        self.status = None
        self.last_status_t = -1.0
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
        self.last_status_t = time.monotonic()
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


RESTARTABLE = CONTROLLER_NODES   # the plant nodes (grid, groups) are the simulation: not restarted
MAX_RESTARTS = 3                 # per node, per run
RESTART_BACKOFF_S = 0.25         # first delay (the MPC back within 2 s of a kill); doubled after each restart ...
RESTART_BACKOFF_MAX_S = 8.0      # ... up to this


@dataclass
class Supervisor:
    """Restarts controller-side nodes that die (up to max_restarts each, with a doubling
    back-off), as launch_ros's respawn does; a plant node's death ends the run."""
    max_restarts: int = MAX_RESTARTS
    backoff_s: float = RESTART_BACKOFF_S
    restarts: dict = field(default_factory=dict)      # node -> restarts done
    due: dict = field(default_factory=dict)           # node -> monotonic time of its pending restart
    started_at: dict = field(default_factory=dict)    # node -> monotonic time of its last restart

    def died(self, name: str, now: float) -> float | None:
        """A child died: the delay before its restart, or None if it is not restarted."""
        n = self.restarts.get(name, 0)
        if name not in RESTARTABLE or n >= self.max_restarts:
            return None
        delay = min(self.backoff_s * 2 ** n, RESTART_BACKOFF_MAX_S)
        self.due[name] = now + delay
        return delay

    def take_due(self, now: float) -> list[str]:
        names = [n for n, t in self.due.items() if t <= now]
        for n in names:
            del self.due[n]
            self.restarts[n] = self.restarts.get(n, 0) + 1
            self.started_at[n] = now
        return names


def up(plan: Plan, log=None, max_restarts: int = MAX_RESTARTS, restart_backoff_s: float = RESTART_BACKOFF_S) -> int:
    """Start the plan's nodes, show progress, restart controller-side nodes that die
    (Supervisor), stop them all. Returns the exit code."""
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    tty = sys.stderr.isatty()

    def say(text):  # below the progress line, which a terminal redraws in place
        log(("\n" if tty else "") + text)
    interrupted = []
    old = {s: signal.signal(s, lambda *a: interrupted.append(a[0])) for s in (signal.SIGINT, signal.SIGTERM)}
    ses = Session("wfc_up_monitor", plan.out / "logs", own_signals=True)
    mon = Monitor(ses.node)
    ex, ch = ses.ex, ses.ch
    code = 0
    reported: list = []
    unclean: list = []
    sup = Supervisor(max_restarts, restart_backoff_s)
    first_status_after: dict = {}   # "mpc" -> [seconds from each restart to its next /mpc/status]
    waited: set = set()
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
            if ("grid", 0) in ch.dead():
                say("the grid finished its duration: stopping the graph")
                break
            now = time.monotonic()
            fatal = []
            for n, rc in ch.dead():
                if n in sup.due or (rc == 0 and n not in RESTARTABLE):
                    continue
                delay = sup.died(n, now)
                if delay is None:
                    fatal.append((n, rc))
                    continue
                say(f"node '{n}' exited with code {rc}; restarting it in {delay:g} s "
                    f"(restart {sup.restarts.get(n, 0) + 1} of at most {sup.max_restarts})")
            for n in sup.take_due(now):
                args = ["-p", "append:=true"] if n == "recorder" else []
                ch.restart(n, node_command(plan.nodes[n], plan.params_file, n, args))
                say(f"node '{n}' restarted (logs continue in {plan.out / 'logs' / (n + '.log')})")
            t_mpc = sup.started_at.get("mpc")
            if t_mpc is not None and t_mpc not in waited and mon.last_status_t > t_mpc:
                waited.add(t_mpc)
                first_status_after.setdefault("mpc", []).append(mon.last_status_t - t_mpc)
                say(f"the restarted MPC commands again after {first_status_after['mpc'][-1]:.2f} s")
            if fatal:
                reported = fatal
                for n, rc in reported:
                    why = " (no restarts left)" if n in RESTARTABLE else ""
                    say(f"node '{n}' exited with code {rc}{why}; end of its log:\n" + tail(plan.out / "logs" / f"{n}.log"))
                log("stopping the other nodes")
                code = 1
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
        unclean = ses.stop(list(plan.nodes))
        for s, h in old.items():
            signal.signal(s, h)
    bounded = []
    for n, rc in ch.dead():
        if rc != 0 and (n, rc) not in reported and n not in unclean:
            node_log = plan.out / "logs" / f"{n}.log"
            if teardown_bounded(rc, node_log.read_text(errors="replace") if node_log.exists() else ""):
                bounded.append(n)
                log(f"node '{n}' delivered and counted its work, but its DDS teardown hung: "
                    "ended by its own bound (SIGALRM)")
                continue
            # a node whose restart was still due when the run ended failed during the run: its
            # reason is in its log, as for a node that ran out of restarts
            when = " and its restart was still due when the graph stopped" if n in sup.due else " while stopping"
            log(f"node '{n}' exited with code {rc}{when}; end of its log ({node_log}):\n" + tail(node_log))
            code = 1
    if unclean:
        log(f"node(s) {unclean} did not stop on SIGINT and were terminated")
        code = code or 1
    summary = {"exit_code": code, "grid_samples_seen": mon.grid_count, "mpc_steps_seen": mon.steps,
               "mpc_fallbacks_seen": mon.fallbacks, "health": mon.health,
               "restarts": {n: sup.restarts.get(n, 0) for n in RESTARTABLE if n in plan.nodes},
               "restart_to_first_command_s": first_status_after, "teardown_bounded": bounded,
               "bag": str(plan.bag_dir) if plan.bag_dir else None}
    if plan.bag_dir is not None and (plan.bag_dir / "metadata.yaml").exists():
        summary.update(bag_summary(plan.bag_dir, plan.kdf_pu_per_hz))
    (plan.out / "up_summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    log(f"done (exit code {code}): {mon.grid_count} grid samples, {mon.steps} MPC steps"
        + (f"; bag {plan.bag_dir} ({summary.get('bag_messages', 0)} messages)" if plan.bag_dir else ""))
    ses.close_bounded()
    return code


def bag_summary(bag_dir: Path, kdf_pu_per_hz: float) -> dict:
    """The recorded bag's counts and metrics, and its derived view channels written beside it
    (view_channels.mcap: the Foxglove layout opens the recording as it opens the live graph)."""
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
        out["view_channels"] = bag_tools.write_view_channels(b, kdf_pu_per_hz)["channels"]
    except (OSError, ValueError) as exc:
        out["bag_problems"] = [*b.problems, f"view channels not written: {exc}"]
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
