"""`wfc chaos SCENARIO --out DIR [--quick]`: a fault-injection campaign on the graph (issue 16).

The scenario runs under `wfc up` in real time, once without a fault and once per fault, each
at a seeded random time. A run is scored from its bag, its `up_summary.json` and the
publishers' own counts (every node logs "published: {...}" at exit):

- ``survived``: `wfc up` exited 0 and the grid reached the end of ``duration_s``;
- ``p_ref_outside_envelope``: steps at which a unit's applied power order (``p_ref_pu`` of the
  group's state) was outside [p_min, p_max] or moved more than ``p_rate_pu_per_s`` per second;
- ``local_fallback_steps``: steps after the MPC first commanded every unit at which a unit ran
  its local mode;
- ``recovery_s``: from the fault to the step after which every unit stays commanded;
- ``nadir_change_hz``: the nadir minus the fault-free run's;
- ``bag_messages_lost``: messages the publishers counted minus those in the bag, on the topics
  whose publishers all counted (a killed process's count dies with it: ``uncounted_topics``).

Only controller-side nodes are killed (MPC, identification, recorder): the grid and the groups
are the plant, and `wfc up` ends a run whose plant dies.
"""
from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

# name, kind, argument (kill: node; stall: seconds; inject: fault_node's fault)
FAULTS = (
    ("kill_mpc", "kill", "mpc"),
    ("kill_identification", "kill", "identification"),
    ("stall_mpc_0.5s", "stall", 0.5),
    ("stall_mpc_3s", "stall", 3.0),
    ("state_nan_burst", "inject", "state_nan"),
    ("p_ref_writer_jumping", "inject", "p_ref_jump"),
    ("p_ref_writer_wrong_group", "inject", "p_ref_wrong_group"),
    ("frequency_gateway_garbage", "inject", "frequency_garbage"),
    ("bad_model", "inject", "bad_model"),
    ("kill_recorder", "kill", "recorder"),
)
QUICK = ("kill_mpc", "p_ref_writer_jumping", "kill_recorder")
INJECT_STEPS = 20          # an injected fault lasts 2 s of sim time
# what each node publishes (its count is lost when it is killed)
NODE_TOPICS = {"mpc": ("/farm/group_{g}/p_ref", "/mpc/status", "/diagnostics"),
               "identification": ("/farm/group_{g}/model", "/identification/progress", "/diagnostics"),
               "recorder": ("/diagnostics",)}
GOALS = {"p_ref_outside_envelope": 0, "recovery_s": 2.0, "bag_messages_lost": 0,
         "killed_recorder_lost_s": 1.0, "nadir_change_hz_short_fault": 0.010}
SHORT_FAULT_S = 1.0
PLANT_STALL_S = 0.5        # a longer wall time between two plant steps: the run did not keep real time


class ChaosError(ValueError):
    pass


@dataclass
class Run:
    name: str
    out: Path
    at_s: float | None
    exit_code: int
    wall_s: float
    fault_log: Path | None = None
    killed: str | None = None


def _scenario(path: Path) -> dict:
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ChaosError(f"{path}: {exc}") from None
    if not isinstance(doc, dict) or "grid" not in doc:
        raise ChaosError(f"{path}: not a scenario params file (no grid section)")
    return doc


def _params(doc: dict, section: str) -> dict:
    return (doc.get(section) or {}).get("ros__parameters") or {}


def fault_times(names, duration_s: float, dt_s: float, seed: int) -> dict:
    """A seeded random start per fault, on a step, from 1 s to 4 s before the end (the same
    times whatever subset is run)."""
    rng = np.random.default_rng(seed)
    hi = max(1.0, duration_s - 4.0)
    draws = {n: float(rng.uniform(1.0, hi)) for n, _, _ in FAULTS}
    return {n: round(draws[n] / dt_s) * dt_s for n in names}


def _rate_pu_per_s(doc: dict, gid: int) -> float:
    """Group gid's P_ref rate limit: its make's, unless the scenario sets it."""
    from sim_nodes.dfig import DfigParams
    p = {**_params(doc, "/**"), **_params(doc, f"turbine_group_{gid}")}
    extra = {"p_rate_pu_per_s": float(p["p_rate_pu_per_s"])} if "p_rate_pu_per_s" in p else {}
    return DfigParams.for_make(p.get("turbine_model", "ge_1.5mw"), **extra).p_rate_pu_per_s


def _pid(out: Path, node: str) -> int | None:
    r = subprocess.run(["pgrep", "-f", f"{out / 'params.yaml'}.*__node:={node}( |$)"], capture_output=True, text=True)
    pids = [int(x) for x in r.stdout.split()]
    return pids[0] if pids else None


def _wait_start(out: Path, proc, timeout_s: float) -> float | None:
    """Wall time of the grid's first sample (its log says "start:"), or None."""
    log = out / "logs" / "grid.log"
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and proc.poll() is None:
        if log.exists() and "start:" in log.read_text(errors="replace"):
            return time.monotonic()
        time.sleep(0.02)
    return None


def run_one(name: str, doc: dict, runs: Path, kind: str | None, arg, at_s: float | None, dt_s: float,
            duration_s: float, log) -> Run:
    out = runs / name
    sc = runs / f"{name}.yaml"
    sc.write_text(yaml.safe_dump(doc, sort_keys=False))
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "wfc_ros.tools.cli", "up", str(sc), "--out", str(out), "--max-restarts", "3"]
    t0 = time.monotonic()
    errf = open(runs / f"{name}.log", "w")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=errf, env=env, start_new_session=True)
    inj, fault_log, killed = None, None, None
    try:
        if kind is not None:   # after the start: an extra subscriber must not count for the grid's start
            t_start = _wait_start(out, proc, 180.0)
        if kind == "inject":
            fault_log = runs / f"{name}.fault.log"
            gid = _params(doc, "grid").get("group_ids", [1])[0]
            inj = subprocess.Popen([sys.executable, "-m", "wfc_ros.ros.fault_node", "--ros-args",
                                    "-p", f"fault:={arg}", "-p", f"group_id:={gid}",
                                    "-p", f"at_step:={round(at_s / dt_s)}", "-p", f"steps:={INJECT_STEPS}",
                                    "-p", f"dt_s:={dt_s}"],
                                   stdout=subprocess.DEVNULL, stderr=open(fault_log, "w"), env=env,
                                   start_new_session=True)
        if kind in ("kill", "stall"):
            if t_start is not None:
                time.sleep(max(0.0, t_start + at_s - time.monotonic()))
                node = arg if kind == "kill" else "mpc"
                pid = _pid(out, node)
                if pid is None:
                    log(f"  {name}: no '{node}' process to act on")
                elif kind == "kill":
                    os.kill(pid, signal.SIGKILL)
                    killed = node
                else:
                    os.kill(pid, signal.SIGSTOP)
                    time.sleep(float(arg))
                    os.kill(pid, signal.SIGCONT)
        proc.wait(timeout=duration_s * 4 + 180)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        if inj is not None:
            if inj.poll() is None:
                inj.send_signal(signal.SIGINT)
            try:
                inj.wait(timeout=10)
            except subprocess.TimeoutExpired:
                inj.kill()
        errf.close()
    from wfc_ros.tools.graph import up_exit_code
    return Run(name, out, at_s, up_exit_code(proc.returncode, out), time.monotonic() - t0, fault_log, killed)


def published_counts(logs) -> dict:
    """Per topic, the sum of every "published: {...}" line in these logs."""
    from wfc_ros.tools.graph import PUBLISHED_LINE
    total: dict[str, int] = {}
    for f in logs:
        try:
            text = Path(f).read_text(errors="replace")
        except OSError:
            continue
        for m in PUBLISHED_LINE.finditer(text):
            for topic, n in json.loads(m.group(1)).items():
                total[topic] = total.get(topic, 0) + int(n)
    return total


def sent_garbage(fault_log: Path | None) -> set:
    """(step, frequency_hz, delta_f_hz) of the /grid/state samples the fault node sent that
    differ from the plant's (its exact duplicates are the plant's sample twice)."""
    if fault_log is None or not fault_log.exists():
        return set()
    out = set()
    for m in re.finditer(r"sent /grid/state step (-?\d+) frequency_hz (\S+) delta_f_hz (\S+)",
                         fault_log.read_text(errors="replace")):
        out.add((int(m.group(1)), m.group(2), m.group(3)))
    return out


def score(run: Run, doc: dict, dt_s: float, duration_s: float, baseline_nadir: float | None) -> dict:
    """One run's entry (keys as the module doc says)."""
    from msg_schemas.msg import GridState, TurbineGroupState
    from wfc_ros.core.metrics import run_metrics
    from wfc_ros.ros.bag import BagError, deserialize, read_bag
    from wfc_ros.tools import bag_tools

    entry = {"fault": run.name, "at_s": run.at_s, "survived": False, "p_ref_outside_envelope": None,
             "local_fallback_steps": None, "recovery_s": None, "nadir_change_hz": None,
             "bag_messages_lost": None}
    summary_f = run.out / "up_summary.json"
    summary = json.loads(summary_f.read_text()) if summary_f.exists() else {}
    grid_log = run.out / "logs" / "grid.log"
    reached = grid_log.exists() and "of simulated time" in grid_log.read_text(errors="replace")
    entry["survived"] = run.exit_code == 0 and reached   # the grid says it reached duration_s
    entry["restarts"] = summary.get("restarts", {})
    entry["teardown_bounded"] = summary.get("teardown_bounded", [])   # not failures (docs/operations.md)
    try:
        bag = read_bag(run.out / "bag")
    except BagError as exc:
        entry["problems"] = [str(exc)]
        return entry
    garbage = sent_garbage(run.fault_log)

    def plant(msg) -> bool:
        if isinstance(msg, GridState):
            return (int(msg.step), repr(float(msg.frequency_hz)), repr(float(msg.delta_f_hz))) not in garbage
        if isinstance(msg, TurbineGroupState):   # an injected copy carries NaN; the plant never does
            return bool(np.all(np.isfinite(msg.omega_r_pu)) and np.all(np.isfinite(msg.p_ref_pu)))
        return True

    states = {}
    for m in bag.messages:
        if m.type == "msg_schemas/msg/TurbineGroupState":
            s = deserialize(m)
            if plant(s):
                k = round((s.header.stamp.sec + s.header.stamp.nanosec * 1e-9) / dt_s)
                states.setdefault(int(s.group_id), {}).setdefault(k, s)
    gids = sorted(states)
    rate = {g: _rate_pu_per_s(doc, g) for g in gids}
    steps = sorted(set.intersection(*(set(states[g]) for g in gids))) if gids else []
    outside, fallback, first_central, last_fallback = 0, 0, None, None
    for i, k in enumerate(steps):
        bad, local = False, False
        for g in gids:
            s = states[g][k]
            p = np.asarray(s.p_ref_pu)
            bad |= bool(np.any(p < s.p_min_pu - 1e-9) or np.any(p > s.p_max_pu + 1e-9))
            if i and steps[i - 1] == k - 1:
                prev = np.asarray(states[g][k - 1].p_ref_pu)
                bad |= bool(np.any(np.abs(p - prev) > rate[g] * dt_s * (1 + 1e-9) + 1e-9))
            local |= bool(np.any(np.asarray(s.mode) != TurbineGroupState.MODE_CENTRAL))
        outside += bad
        if first_central is None and not local:
            first_central = k
        if first_central is not None and local:
            fallback += 1
            last_fallback = k
    entry["p_ref_outside_envelope"] = outside
    entry["local_fallback_steps"] = fallback
    if run.at_s is not None:
        entry["recovery_s"] = 0.0 if last_fallback is None else round(max(0.0, (last_fallback + 1) * dt_s - run.at_s), 3)
    try:
        m = run_metrics(bag_tools.run_log(bag, keep=plant))
        entry["nadir_hz"] = m["nadir_hz"]
        if baseline_nadir is not None:
            entry["nadir_change_hz"] = m["nadir_hz"] - baseline_nadir
    except (ValueError, KeyError, IndexError, RuntimeError) as exc:
        entry.setdefault("problems", []).append(f"no metrics: {exc}")
    entry["diagnostics"] = _diagnostics_from(bag, run.at_s, dt_s, plant)
    # the plant must keep real time for the numbers to mean what they say: the longest wall
    # time between two of its steps (as the recorder received /grid/state)
    # (not known when the recorder itself was down: what it missed came later, from history)
    t_grid = sorted(m.log_time_ns for m in bag.messages if m.type == "msg_schemas/msg/GridState"
                    and plant(deserialize(m)))
    entry["plant_max_step_wall_s"] = (round(float(max(np.diff(t_grid))) * 1e-9, 3)
                                      if len(t_grid) > 1 and run.killed != "recorder" else None)
    entry["plant_kept_real_time"] = (None if entry["plant_max_step_wall_s"] is None
                                     else entry["plant_max_step_wall_s"] <= PLANT_STALL_S)
    logs = list((run.out / "logs").glob("*.log")) + ([run.fault_log] if run.fault_log else [])
    sent = published_counts(logs)
    uncounted = set()
    if run.killed:
        for t in NODE_TOPICS[run.killed]:
            uncounted |= {t.format(g=g) for g in gids} if "{g}" in t else {t}
    in_bag: dict[str, int] = {}
    for msg in bag.messages:
        in_bag[msg.topic] = in_bag.get(msg.topic, 0) + 1
    lost = {t: n - in_bag.get(t, 0) for t, n in sent.items() if t not in uncounted and n > in_bag.get(t, 0)}
    entry["bag_messages_lost"] = sum(lost.values())
    entry["lost_by_topic"] = lost
    entry["uncounted_topics"] = sorted(uncounted)
    entry["messages_published"] = sum(n for t, n in sent.items() if t not in uncounted)
    if run.name == "bad_model":
        mpc_log = (run.out / "logs" / "mpc.log").read_text(errors="replace") if (run.out / "logs" / "mpc.log").exists() else ""
        reasons = re.findall(r"rejected model: (.*)", mpc_log)
        entry["model_rejected"] = reasons[0] if reasons else None
    entry["wall_s"] = round(run.wall_s, 1)
    return entry


LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
SEVERITY = {"OK": 0, "STALE": 1, "WARN": 2, "ERROR": 3}


def _diagnostics_from(bag, at_s: float | None, dt_s: float, plant) -> dict:
    """The worst /diagnostics level of each status from the fault on (the whole run without
    one) to the plant's last step, with its first (up to three) messages at that level,
    joined by " | "; OK statuses are left out."""
    from wfc_ros.ros.bag import deserialize
    t0, t1 = None, None   # from the fault to the plant's last step (a controller sees its input stop after it)
    k0 = round(at_s / dt_s) if at_s is not None else 0
    for m in bag.messages:
        if m.type == "msg_schemas/msg/GridState":
            g = deserialize(m)
            if plant(g):
                t1 = m.log_time_ns if t1 is None else max(t1, m.log_time_ns)
                if at_s is not None and int(g.step) >= k0:
                    t0 = m.log_time_ns if t0 is None else min(t0, m.log_time_ns)
    worst: dict[str, list] = {}
    for m in bag.messages:
        if m.type != "diagnostic_msgs/msg/DiagnosticArray" or (t0 is not None and m.log_time_ns < t0) \
                or (t1 is not None and m.log_time_ns > t1):
            continue
        for st in deserialize(m).status:
            level = LEVELS.get(st.level[0] if isinstance(st.level, bytes) else int(st.level), "?")
            if level == "OK":
                continue
            held = worst.get(st.name)
            if held is None or SEVERITY.get(level, 9) > SEVERITY.get(held[0], 0):
                worst[st.name] = [level, st.message]
            elif level == held[0] and st.message not in held[1].split(" | ") and held[1].count(" | ") < 2:
                held[1] += " | " + st.message      # up to three distinct messages at that level
    return dict(sorted(worst.items()))


def chaos(scenario: Path, out: Path, quick: bool = False, seed: int = 0, log=print, only=None) -> dict:
    doc = _scenario(scenario)
    grid = doc["grid"].setdefault("ros__parameters", {})
    grid["real_time"] = True
    shared = _params(doc, "/**")
    dt_s = float(shared.get("dt_s", grid.get("dt_s", 0.1)))
    duration_s = float(grid.get("duration_s", 10.0))
    if not duration_s > 0:
        raise ChaosError("the scenario needs a finite duration_s (grid section)")
    known = [n for n, _, _ in FAULTS]
    if only:
        bad = [n for n in only if n not in known]
        if bad:
            raise ChaosError(f"unknown fault(s) {bad}; the faults are {known}")
    names = list(only) if only else list(QUICK if quick else known)
    times = fault_times(names, duration_s, dt_s, seed)
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    kinds = {n: (k, a) for n, k, a in FAULTS}
    t0 = time.monotonic()
    log(f"wfc chaos: {scenario}: a fault-free run, then {len(names)} faults, {duration_s:g} s each in real time")
    base_run = run_one("no_fault", doc, runs, None, None, None, dt_s, duration_s, log)
    base = score(base_run, doc, dt_s, duration_s, None)
    if not base["survived"]:
        raise ChaosError(f"the fault-free run did not finish (see {runs / 'no_fault.log'})")
    models = sorted(str(p) for p in (base_run.out / "models").glob("*.json"))
    if models:  # the same pre-run models for every fault (and no refit)
        ident = doc.setdefault("identification", {}).setdefault("ros__parameters", {})
        ident["initial_model_files"] = models
    log(f"  no_fault: nadir {base.get('nadir_hz', float('nan')):.3f} Hz, lost {base['bag_messages_lost']} "
        f"({time.monotonic() - t0:.0f} s)")
    faults = []
    for i, name in enumerate(names, 1):
        kind, arg = kinds[name]
        r = run_one(name, doc, runs, kind, arg, times[name], dt_s, duration_s, log)
        e = score(r, doc, dt_s, duration_s, base.get("nadir_hz"))
        faults.append(e)
        log(f"  [{i}/{len(names)}] {name} at {e['at_s']:.1f} s: survived {e['survived']}, outside envelope "
            f"{e['p_ref_outside_envelope']}, fallback steps {e['local_fallback_steps']}, recovery {e['recovery_s']} s, "
            f"nadir change {_mhz(e['nadir_change_hz'])}, lost {e['bag_messages_lost']} ({time.monotonic() - t0:.0f} s)")
    res = {"scenario": str(scenario), "seed": seed, "quick": quick, "duration_s": duration_s, "dt_s": dt_s,
           "baseline": base, "faults": faults, "total": totals(faults, duration_s), "goals": GOALS}
    out.mkdir(parents=True, exist_ok=True)
    (out / "chaos.json").write_text(json.dumps(res, indent=1, default=_json) + "\n")
    (out / "chaos.md").write_text(markdown(res))
    return res


def _json(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x))


def _mhz(x) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x * 1e3:+.1f} mHz"


def totals(faults: list, duration_s: float) -> dict:
    def vals(k):
        return [f[k] for f in faults if f.get(k) is not None]
    short = [abs(f["nadir_change_hz"]) for f in faults if f.get("nadir_change_hz") is not None
             and (f["fault"].startswith("stall_mpc_0.5") or f["fault"] in ("kill_identification", "bad_model",
                                                                          "p_ref_writer_wrong_group"))]
    rec = [f for f in faults if f["fault"] == "kill_recorder"]
    others_lost = sum(f["bag_messages_lost"] or 0 for f in faults if f["fault"] != "kill_recorder")
    rec_lost = sum(f["bag_messages_lost"] or 0 for f in rec)
    # the killed recorder's loss in seconds of the graph's messages
    rec_rate = rec[0]["messages_published"] / duration_s if rec and rec[0].get("messages_published") else None
    kills = [f["recovery_s"] for f in faults if f["fault"] == "kill_mpc" and f["recovery_s"] is not None]
    t = {"faults": len(faults), "survived": sum(bool(f["survived"]) for f in faults),
         "plant_stalled_in": [f["fault"] for f in faults if f.get("plant_kept_real_time") is False],
         "p_ref_outside_envelope": sum(vals("p_ref_outside_envelope")),
         "local_fallback_steps": sum(vals("local_fallback_steps")),
         "max_recovery_s": max(vals("recovery_s"), default=0.0),
         "mpc_kill_recovery_s": max(kills) if kills else None,
         "max_abs_nadir_change_hz": max((abs(x) for x in vals("nadir_change_hz")), default=0.0),
         "max_abs_nadir_change_hz_short_faults": max(short, default=None),
         "bag_messages_lost": others_lost + rec_lost,
         "bag_messages_lost_except_killed_recorder": others_lost,
         "killed_recorder_messages_lost": rec_lost if rec else None,
         "killed_recorder_lost_s": round(rec_lost / rec_rate, 3) if rec_rate else None}
    t["goals_met"] = {
        "every_fault_survived": t["survived"] == t["faults"],
        "p_ref_outside_envelope_0": t["p_ref_outside_envelope"] == 0,
        "mpc_back_within_2s": None if t["mpc_kill_recovery_s"] is None else t["mpc_kill_recovery_s"] <= GOALS["recovery_s"],
        "bag_messages_lost_0": others_lost == 0,
        "killed_recorder_within_1s": None if t["killed_recorder_lost_s"] is None
        else t["killed_recorder_lost_s"] <= GOALS["killed_recorder_lost_s"],
        "nadir_change_within_10mhz_short_faults": None if t["max_abs_nadir_change_hz_short_faults"] is None
        else t["max_abs_nadir_change_hz_short_faults"] <= GOALS["nadir_change_hz_short_fault"],
    }
    return t


def markdown(res: dict) -> str:
    b = res["baseline"]
    lines = [f"# wfc chaos: {res['scenario']} (seed {res['seed']}{', quick' if res['quick'] else ''})", "",
             f"Fault-free run: nadir {b.get('nadir_hz', float('nan')):.3f} Hz, {b['messages_published']} messages "
             f"published, {b['bag_messages_lost']} lost from the bag, {b['local_fallback_steps']} local-fallback steps.", "",
             "| fault | at (s) | survived | P_ref outside envelope | local fallback steps | recovery (s) | nadir change | bag messages lost | plant's longest step (s) | note |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for f in res["faults"]:
        note = []
        if f.get("uncounted_topics"):
            note.append(f"uncounted: {', '.join(f['uncounted_topics'])}")
        if f.get("model_rejected") is not None or f["fault"] == "bad_model":
            note.append(f"MPC: {f.get('model_rejected') or 'NOT rejected'}")
        if any(f.get("restarts", {}).values()):
            note.append("restarts " + ", ".join(f"{k} {v}" for k, v in f["restarts"].items() if v))
        if f.get("teardown_bounded"):
            note.append(f"DDS teardown bounded: {', '.join(f['teardown_bounded'])}")
        lines.append(f"| {f['fault']} | {f['at_s']:.1f} | {'yes' if f['survived'] else '**no**'} | "
                     f"{f['p_ref_outside_envelope']} | {f['local_fallback_steps']} | {f['recovery_s']} | "
                     f"{_mhz(f['nadir_change_hz'])} | {f['bag_messages_lost']} | "
                     f"{'-' if f.get('plant_max_step_wall_s') is None else f['plant_max_step_wall_s']} | {'; '.join(note)} |")
    t = res["total"]
    lines += ["", "| total | value | goal | met |", "|---|---|---|---|",
              f"| faults survived | {t['survived']} of {t['faults']} | all | {t['goals_met']['every_fault_survived']} |",
              f"| runs whose plant stalled (> {PLANT_STALL_S:g} s between two steps) | {', '.join(t['plant_stalled_in']) or 'none'} | none: the figures assume real time | {not t['plant_stalled_in']} |",
              f"| P_ref outside envelope | {t['p_ref_outside_envelope']} | 0 | {t['goals_met']['p_ref_outside_envelope_0']} |",
              f"| MPC back after a kill (s) | {t['mpc_kill_recovery_s']} | <= 2 | {t['goals_met']['mpc_back_within_2s']} |",
              f"| bag messages lost (all but the killed recorder) | {t['bag_messages_lost_except_killed_recorder']} | 0 | {t['goals_met']['bag_messages_lost_0']} |",
              f"| killed recorder: messages lost | {t['killed_recorder_messages_lost']} ({t['killed_recorder_lost_s']} s of messages) | <= 1 s of messages | {t['goals_met']['killed_recorder_within_1s']} |",
              f"| nadir change, controller faults under 1 s (Hz) | {t['max_abs_nadir_change_hz_short_faults']} | <= 0.010 | {t['goals_met']['nadir_change_within_10mhz_short_faults']} |",
              "", f"Reproduce: `wfc chaos {res['scenario']} --out DIR{' --quick' if res['quick'] else ''} --seed {res['seed']}`", ""]
    return "\n".join(lines)
