"""`wfc`: the command line of the wind farm frequency control graph."""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from wfc_ros.tools.operator import TRANSITIONS
from wfc_ros.core.params import ParamError
from wfc_ros.tools.scenarios import RUN_POLICIES, default_scenario


def write_timeseries_csv(path: Path, log) -> None:
    arrays = log.arrays()
    cols, data = [], []
    for name, a in arrays.items():
        if a.ndim == 1:
            cols.append(name)
            data.append(a)
        else:  # (samples, units): one column per unit
            for j in range(a.shape[1]):
                cols.append(name if a.shape[1] == 1 else f"{name}[{j}]")
                data.append(a[:, j])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in zip(*data):
            w.writerow([f"{x:.9g}" for x in row])


def mpc_settings(items, policy: str) -> dict:
    """--mpc-set NAME=VALUE ...: the MPC's parameters (the mpc node's), checked here."""
    if not items:
        return {}
    if policy != "mpc":
        raise ParamError("--mpc-set: the MPC's parameters need --policy mpc")
    from wfc_ros.core.controller import CONTROLLER_PARAMS
    from wfc_ros.core.params import validate
    values = name_values(items, "--mpc-set")
    validate(values, CONTROLLER_PARAMS, "--mpc-set")
    return values


def name_values(items, flag: str) -> dict:
    """NAME=VALUE items of a flag, the values read as YAML."""
    import yaml
    values = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        if not eq or not name:
            raise ParamError(f"{flag}: {item!r} is not NAME=VALUE")
        values[name] = yaml.safe_load(text)
    return values


def cmd_run(args) -> int:
    from wfc_ros.tools.scenarios import control_mode_of, load_scenario, with_warmup

    mpc_values = mpc_settings(args.mpc_set, args.policy)
    overrides = {**name_values(args.set, "--set"), "control_mode": control_mode_of(args.policy)}
    for key, val in (("kdf_pu_per_hz", args.kdf), ("seed", args.seed), ("duration_s", args.duration)):
        if val is not None:
            overrides[key] = val
    if args.per_turbine:
        overrides["per_turbine"] = True
    scenario_path = Path(args.scenario) if args.scenario else default_scenario()
    if args.models != "pre-run" and args.policy != "mpc":
        raise ParamError("--models: the MPC's models need --policy mpc")
    try:
        sc = with_warmup(load_scenario(scenario_path, overrides), args.warmup)
    except ValueError as exc:
        raise ParamError(f"--warmup: {exc}") from None
    m = run_policy(sc, scenario_path, args.policy, Path(args.out), args.in_process, args.no_bag, mpc_values,
                   model_source=args.models, warmup_s=args.warmup)
    print(f"{args.policy} ({m['path']}): nadir {m['nadir_hz']:.3f} Hz at {m['nadir_time_s']:.1f} s, "
          f"gamma {m['rotor_speed_distortion_pu_per_s']:.3e} pu/s  -> {Path(args.out) / 'metrics.json'}")
    return 0


def run_policy(sc, scenario_path: Path, policy: str, out: Path, in_process: bool, no_bag: bool = False,
               mpc_values: dict | None = None, models: dict | None = None, model_source: str = "pre-run",
               warmup_s: float = 0.0) -> dict:
    """One run of `wfc run`: DIR/metrics.json, timeseries.csv, the bag (graph) or params.yaml
    (in-process); returns the metrics. models: the MPC's pre-run models when already fitted;
    model_source: pre-run or online (closed_loop.MODEL_SOURCES)."""
    from wfc_ros.core.metrics import run_metrics
    from wfc_ros.tools.scenarios import CENTRAL_BASELINES, central_settings

    mpc_values = mpc_values or {}
    out.mkdir(parents=True, exist_ok=True)
    bag_dir = None if (no_bag or in_process) else out / "bag"
    if bag_dir is not None and bag_dir.exists():
        import shutil
        shutil.rmtree(bag_dir)  # a re-run into the same DIR replaces its bag
    t0 = time.perf_counter()
    mpc_status = None
    kdf = sc.groups[0]["kdf_pu_per_hz"]

    def progress(t, f):
        print(f"  sim t = {t:6.1f} s   f = {f:.3f} Hz", file=sys.stderr, flush=True)
    if policy == "mpc" or policy in CENTRAL_BASELINES:
        mpc_values, model_source = central_settings(policy, mpc_values, model_source)
        from wfc_ros.tools.closed_loop import run_mpc_graph, run_mpc_in_process
        if models is None and model_source == "pre-run":
            print("  fitting SDMD models on 10 min of pre-run history ...", file=sys.stderr, flush=True)
        if in_process:
            log, mpc_status, _ = run_mpc_in_process(sc, kdf, mpc_values, models=models, model_source=model_source)
            path = "in-process"
        else:
            log = run_mpc_graph(sc, out, kdf, progress, mpc_overrides=mpc_values, bag_dir=bag_dir, models=models,
                                model_source=model_source)
            mpc_status = log.mpc_status
            path = "ros-graph"
    elif in_process:
        from sim_nodes.farm import FarmSim
        log = FarmSim(sc).run(sc.grid["duration_s"])
        path = "in-process"
    else:
        from wfc_ros.tools.graph import collect_run
        log = collect_run(sc, out, progress=progress, bag_dir=bag_dir)
        path = "ros-graph"
    wall = time.perf_counter() - t0
    m = run_metrics(log)
    if mpc_status is not None:
        from wfc_ros.core.metrics import mpc_summary
        m["mpc"] = mpc_summary(mpc_status, sc.dt_s)
        m["mpc"]["settings"] = mpc_values      # what --mpc-set changed from the defaults
        m["mpc"]["models"] = model_source
    m.update({"policy": policy, "kdf_pu_per_hz": kdf,
              "seed": sc.grid["seed"], "path": path, "scenario": str(scenario_path),
              "grid_model": sc.grid.get("grid_model", "sfr"),
              "speed_control": sorted({g["speed_control"] for g in sc.groups}),
              "per_turbine": bool(sc.groups[0]["per_turbine"]), "wall_time_s": wall, "warmup_s": warmup_s,
              "ros_domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0")) if path == "ros-graph" else None})
    (out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
    write_timeseries_csv(out / "timeseries.csv", log)
    if in_process:
        from sim_nodes.scenario import scenario_sections
        from wfc_ros.ros.params_file import write_params_file
        write_params_file(out / "params.yaml", scenario_sections(sc))
    return m


PAPER_ROW_KEYS = ("nadir_hz", "nadir_time_s", "nadir_at_end", "rotor_speed_distortion_pu_per_s",
                  "rotor_speed_distortion_pre_event_pu_per_s", "rotor_speed_distortion_detrended_pu_per_s",
                  "delivered_ratio_5s", "delivered_ratio_10s", "delivered_ratio_30s")


def cmd_paper(args) -> int:
    """The paper's case study: MPPT, MPC and local droop at K_df 0.2 and 0.3 (Tables II, III),
    on the paper's Section II plant and on GE's speed controller beside it."""
    from wfc_ros.tools.closed_loop import pre_run_models
    from wfc_ros.tools.report import write_report
    from wfc_ros.tools.scenarios import PLANTS, load_scenario, mpc_scenario

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scenario_path = Path(args.scenario) if args.scenario else default_scenario()
    rows, runs = [], {}
    for plant in dict.fromkeys(args.plant):     # in the order given, once each
        base = out if plant == "paper" else out / plant
        models = None    # fitted once per plant: the pre-run history does not depend on K_df
        for kdf in (0.2, 0.3):
            for policy in ("mppt", "mpc", "droop"):
                if policy == "mppt" and kdf != 0.2:  # MPPT ignores K_df: the same run
                    r = next(x for x in rows if x["policy"] == "mppt" and x["plant"] == plant)
                    rows.append(dict(r, kdf_pu_per_hz=kdf))
                    runs[(plant, policy, kdf)] = runs[(plant, policy, 0.2)]
                    continue
                sub = base / f"{policy}_kdf{kdf}"
                print(f"[paper] {PLANTS[plant]['title']}: {policy} at K_df {kdf} ...", file=sys.stderr, flush=True)
                overrides = {**PLANTS[plant]["set"], "kdf_pu_per_hz": kdf,
                             "control_mode": "droop" if policy == "mpc" else policy}
                if args.seed is not None:
                    overrides["seed"] = args.seed
                sc = load_scenario(scenario_path, overrides)
                if policy == "mpc" and models is None:
                    print("  fitting SDMD models on 10 min of pre-run history ...", file=sys.stderr, flush=True)
                    models = pre_run_models(mpc_scenario(sc, kdf), graph=not args.in_process)
                m = run_policy(sc, scenario_path, policy, sub, args.in_process, models=models)
                print(f"  nadir {m['nadir_hz']:.3f} Hz, gamma {m['rotor_speed_distortion_pu_per_s']:.3e} pu/s",
                      file=sys.stderr, flush=True)
                rows.append({"plant": plant, "policy": policy, "kdf_pu_per_hz": kdf,
                             **{k: m.get(k) for k in PAPER_ROW_KEYS}, "path": m["path"], "mpc": m.get("mpc")})
                runs[(plant, policy, kdf)] = sub
    print(write_report(rows, runs, out))
    return 0


def cmd_table1(args) -> int:
    """Table I: SDMD against EDMD-101 on random scenarios of the plant simulator."""
    from wfc_ros.tools.table1 import run_table1, write_outputs

    def progress(j, n, r):
        print(f"\r[table1] scenario {j}/{n}  v_mean {r['wind_mean_mps']:5.1f} m/s  "
              f"SDMD {r['sdmd']['lift_once']:.4f}  EDMD {r['edmd']['lift_once']:.4f}",
              end="" if j < n else "\n", file=sys.stderr, flush=True)

    if args.scenarios < 1:
        raise ParamError("--scenarios must be at least 1")
    lo, hi = args.turbulence
    if not 0.0 <= lo <= hi <= 0.5:
        raise ParamError("--turbulence LO HI needs 0 <= LO <= HI <= 0.5")
    if args.jobs < 1:
        raise ParamError("--jobs must be at least 1")
    if not 0.0 <= args.dither_pu <= 0.2:
        raise ParamError("--dither-pu must be within 0 and 0.2 pu")
    from wfc_ros.tools.scenarios import PLANTS
    if args.turbine_model != "ge_1.5mw":
        if args.plant:
            raise ParamError(f"--plant: the paper's and GE's speed controllers are the GE 1.5 MW's; "
                             f"{args.turbine_model} runs on its own")
        plants = [None]
    else:
        plants = list(dict.fromkeys(args.plant or ("paper", "ge")))
    out = Path(args.out)
    results = []
    for plant in plants:   # the first plant in DIR/, each further one in DIR/<plant>/ beside it
        if plant:
            print(f"[table1] on {PLANTS[plant]['title']}", file=sys.stderr, flush=True)
        res = run_table1(args.scenarios, args.seed, (lo, hi), progress, args.jobs, args.turbine_model,
                         dither_pu=args.dither_pu,
                         speed_control=PLANTS[plant]["set"]["speed_control"] if plant else None,
                         analyses=not args.table_only and not results)   # a plant beside: its table only
        res["plant"] = plant
        results.append(res)
    main, beside = results[0], results[1:]
    for res in beside:
        write_outputs(res, out / res["plant"])
    write_outputs(main, out, beside)
    print((out / "table1.md").read_text())
    print(f"wrote {args.out}/table1.json, table1.md, fig9_rmse_per_scenario.png"
          + "".join(f"; {args.out}/{r['plant']}/ the same on {PLANTS[r['plant']]['title']}" for r in beside)
          + f" ({sum(r['total_s'] for r in results):.0f} s)")
    return 0


IDENTIFY_COLUMNS = ("t_s", "omega_r_pu", "p_ref_pu", "wind_speed_mps")
IDENTIFY_OPTIONAL = ("pitch_deg",)   # the ARX's pitch regime, where it was recorded


def read_identify_csv(path: Path, group=None, unit: int = 0) -> dict:
    """Columns t_s, omega_r_pu, p_ref_pu, wind_speed_mps (and pitch_deg if there); with group G
    the `wfc run` timeseries.csv layout (g<G>_omega_r_pu[unit] ...)."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ParamError(f"{path}: cannot read: {exc}") from None
    if len(rows) < 2:
        raise ParamError(f"{path}: no samples")
    head = rows[0]
    out = {}
    for name in IDENTIFY_COLUMNS + IDENTIFY_OPTIONAL:
        cands = [name] if group is None or name == "t_s" else [f"g{group}_{name}[{unit}]", f"g{group}_{name}"]
        col = next((head.index(c) for c in cands if c in head), None)
        if col is None and name in IDENTIFY_OPTIONAL:
            continue
        if col is None:
            raise ParamError(f"{path}: missing column {cands[0]!r} (have {', '.join(head[:8])}...)")
        vals = []
        for i, r in enumerate(rows[1:], start=2):
            try:
                vals.append(float(r[col]))
            except (ValueError, IndexError):
                vals.append(float("nan"))  # counted as non-finite by clean_samples
        out[name] = np.array(vals)
    return out


def read_identify_bag(path: Path, group: int) -> dict:
    """t_s, omega_r_pu, p_ref_pu, wind_speed_mps of one group from a recorded bag (unit
    means when the group models every turbine), in recorded order: repeated or
    out-of-order stamps are left for clean_samples to reject and count."""
    from wfc_ros.ros.bag import BagError, deserialize, read_bag
    from wfc_ros.ros.convert import group_fields
    try:
        b = read_bag(path)
    except BagError as exc:
        raise ParamError(str(exc)) from None
    for p in b.problems:
        print(f"wfc identify: warning: {p}", file=sys.stderr)
    topic = f"/farm/group_{group}/state"
    rows = [deserialize(m) for m in b.messages if m.topic == topic]
    if not rows:
        raise ParamError(f"{path}: no messages on {topic}")
    return {"t_s": np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in rows]),
            "omega_r_pu": np.array([np.mean(m.omega_r_pu) for m in rows]),
            "p_ref_pu": np.array([np.mean(m.p_ref_pu) for m in rows]),
            "wind_speed_mps": np.array([np.mean(m.wind_speed_mps) for m in rows]),
            "pitch_deg": np.array([np.mean(group_fields(m)["pitch_deg"]) for m in rows])}   # NaN: not recorded


def cmd_identify(args) -> int:
    """Fit an SDMD model (or an ARX) from recorded history (CSV or bag) and save it as JSON."""
    from wfc_ros.core.models import unfit_for_control
    from wfc_ros.core.sdmd import clean_samples, fit, select_method

    src = Path(args.source)
    if src.is_dir() or src.suffix == ".mcap":
        d = read_identify_bag(src, args.group or 1)
    else:
        d = read_identify_csv(src, args.group, args.unit)
    rep = clean_samples(d["t_s"], d["omega_r_pu"], d["p_ref_pu"], d["wind_speed_mps"], args.dt)
    rejected = {k: getattr(rep, k) for k in ("rejected_nonfinite", "rejected_range", "rejected_wind",
                                               "rejected_stamp", "gaps")}
    if not rep.segments:
        raise ParamError(f"{args.source}: no usable samples ({rejected})")
    a, b = max(rep.segments, key=lambda s: s[1] - s[0])
    w, p, v = (d[k][a:b] for k in ("omega_r_pu", "p_ref_pu", "wind_speed_mps"))
    if args.method == "arx":
        pitch = d["pitch_deg"][a:b] if "pitch_deg" in d and np.isfinite(d["pitch_deg"][a:b]).all() else None
        return _identify_arx(args, w, p, v, len(rep.segments), rejected, pitch)
    scores = None
    try:
        method = args.method
        if method == "auto":  # by validation on the longest segment's own held-back end
            method, scores = select_method(w, p, v, args.observables, args.alpha)
        if args.alpha is None:  # alpha by holdout on the longest segment
            m = fit(w, p, v, args.observables, None, args.dt, method=method)
        else:
            m = fit(d["omega_r_pu"], d["p_ref_pu"], d["wind_speed_mps"], args.observables,
                    args.alpha, args.dt, segments=rep.segments, method=method)
    except ValueError as exc:
        raise ParamError(f"{args.source}: cannot fit: {exc}") from None
    out = Path(args.out)
    m.save(out)
    unfit = unfit_for_control(m)
    if unfit:
        print(f"wfc identify: warning: {out} is unfit for the MPC: {unfit}", file=sys.stderr)
    print(json.dumps({"model": str(out), "observables": m.observables, "alpha": m.alpha,
                      "unfit_for_control": unfit,
                      "method": m.method, **({"method_scores": scores} if scores else {}),
                      "n_samples": m.n_samples, "residual_rms": m.residual_rms,
                      "condition": m.condition, "spectral_radius": m.spectral_radius,
                      "segments": len(rep.segments), **rejected}, indent=1))
    return 0


def _identify_arx(args, w, p, v, segments: int, rejected: dict, pitch=None) -> int:
    """wfc identify --method arx: the ARX on delays of the longest segment (window and delays
    by holdout on its latest 30 s; with a finite recorded pitch, on the rows of its latest
    pitch regime), saved in its own format (wfc_ros.arx/1)."""
    from wfc_ros.core.arx import select_arx
    from wfc_ros.core.models import unfit_for_control
    try:
        m, _ = select_arx(w, p, v, dt_s=args.dt, pitch_deg=pitch)
    except ValueError as exc:
        raise ParamError(f"{args.source}: cannot fit: {exc}") from None
    out = Path(args.out)
    m.save(out)
    unfit = unfit_for_control(m)
    if unfit:
        print(f"wfc identify: warning: {out} is unfit for the MPC: {unfit}", file=sys.stderr)
    print(json.dumps({"model": str(out), "method": "arx", "lags": m.lags, "window_samples": m.window,
                      "pitch_regime": m.regime or "all",
                      "unfit_for_control": unfit, "step_response_10s_pu_per_pu": m.step_response_10s,
                      "n_samples": m.n_samples, "residual_rms": m.residual_rms,
                      "spectral_radius": m.spectral_radius, "segments": segments, **rejected}, indent=1))
    return 0


def cmd_bag(args) -> int:
    """wfc bag info|metrics|plot|export|view-channels BAG."""
    from wfc_ros.tools import bag_tools
    from wfc_ros.ros.bag import BagError, read_bag
    try:
        b = read_bag(args.bag)
    except BagError as exc:
        raise ParamError(str(exc)) from None
    try:
        if args.bag_command == "info":
            print(json.dumps(bag_tools.info(b), indent=1))
        elif args.bag_command == "metrics":
            print(json.dumps(bag_tools.metrics(b), indent=1))
        elif args.bag_command == "export":
            files = bag_tools.export_csv(b, Path(args.out))
            print(f"wrote {len(files)} CSV files into {args.out}")
        elif args.bag_command == "plot":
            files = bag_tools.plot(b, Path(args.out))
            print(f"wrote {', '.join(files)} into {args.out}")
        elif args.bag_command == "view-channels":
            if args.kdf is not None and not args.kdf >= 0.0:
                raise ValueError(f"--kdf {args.kdf}: K_df is at least 0")
            print(json.dumps(bag_tools.write_view_channels(b, args.kdf, args.out), indent=1))
    except ValueError as exc:
        raise ParamError(str(exc)) from None
    finally:
        for p in b.problems:
            print(f"wfc bag: warning: {p}", file=sys.stderr)
    return 0


def cmd_replay(args) -> int:
    """Republish a bag on its original topics with its original timing."""
    from wfc_ros.ros.bag import BagError
    from wfc_ros.ros.replay import replay
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    view = None
    try:
        if args.view is not None:
            from wfc_ros.tools.graph import start_view
            view = start_view(args.bag, args.view, log)
        n = replay(args.bag, args.rate, args.start, set(args.topics) if args.topics else None, args.loop,
                   not args.no_clock, wait_subscribers_s=args.wait_for_subscribers, log=log)
    except (BagError, ValueError) as exc:
        raise ParamError(str(exc)) from None
    except KeyboardInterrupt:
        return 0
    finally:
        if view is not None:
            view.stop()
    print(f"replayed {n} messages from {args.bag}")
    return 0


def cmd_chaos(args) -> int:
    """A fault-injection campaign (issue 16): the graph once without a fault, then once per fault."""
    from wfc_ros.tools.chaos import ChaosError, chaos
    try:
        res = chaos(Path(args.scenario), Path(args.out), args.quick, args.seed,
                    log=lambda s: print(s, file=sys.stderr, flush=True), only=args.faults)
    except ChaosError as exc:
        raise ParamError(str(exc)) from None
    t = res["total"]
    print(f"{t['survived']} of {t['faults']} faults survived; P_ref outside envelope {t['p_ref_outside_envelope']}; "
          f"bag messages lost {t['bag_messages_lost']}; {Path(args.out) / 'chaos.md'}")
    return 0


def cmd_up(args) -> int:
    """The whole graph from one scenario file, as separate processes, until it finishes or Ctrl-C."""
    from wfc_ros.tools.graph import plan_graph, up
    out = Path(args.out) if args.out else Path("runs") / time.strftime("up_%Y%m%d_%H%M%S", time.gmtime())
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if args.view is not None and not 0 <= args.view <= 65535:
        raise ParamError(f"--view {args.view}: a port is 0-65535")
    plan = plan_graph(Path(args.scenario), out, args.policy, bag=not args.no_bag,
                      history=not args.no_history and args.models == "pre-run", log=log, view_port=args.view)
    if args.view is not None:
        log(f"wfc up: the live view on ws://127.0.0.1:{args.view} (Foxglove: Open connection, Foxglove "
            "WebSocket; layout docs/foxglove/wfc_layout.json)")
    log(f"wfc up: {args.scenario} -> {out} (policy {plan.policy}, "
        f"{'until Ctrl-C' if not plan.duration_s else f'{plan.duration_s:g} s of sim time'})")
    if args.max_restarts < 0 or args.restart_backoff <= 0:
        raise ParamError("--max-restarts must be >= 0 and --restart-backoff > 0")
    return up(plan, log=log, max_restarts=args.max_restarts, restart_backoff_s=args.restart_backoff)


def cmd_lifecycle(args) -> int:
    from wfc_ros.tools.operator import OperatorError, Session
    try:
        with Session(args.timeout) as ses:
            if args.transition == "get":
                print(ses.lifecycle_state(args.node))
            else:
                print(ses.lifecycle_transition(args.node, args.transition))
    except OperatorError as exc:
        print(f"wfc lifecycle: error: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_param(args) -> int:
    from wfc_ros.tools.operator import OperatorError, Session
    try:
        if args.action == "set" and args.value is None:
            raise OperatorError("param set needs a VALUE")
        with Session(args.timeout) as ses:
            if args.action == "get":
                print(json.dumps(ses.param_get(args.node, args.name)))
            else:
                ses.param_set(args.node, args.name, args.value)
                print(f"{args.node}: {args.name} = {args.value}")
    except OperatorError as exc:
        print(f"wfc param: error: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_params(args) -> int:
    """Every node's parameters; the research settings (not for operation) apart, each with the
    experiment that uses it."""
    from wfc_ros.tools.graph import node_schemas
    for title, schema in node_schemas().items():
        print(f"## {title}\n\n| parameter | default | unit | meaning | source |\n|---|---|---|---|---|")
        for p in schema.values():
            if not p.research:
                print(f"| `{p.name}` | {p.default} | {p.unit} | {p.doc} | {p.source} |")
        research = [p for p in schema.values() if p.research]
        if research:
            print("\nResearch settings (for the investigations in experiments/, not for operation):\n\n"
                  "| parameter | default | unit | meaning | experiment |\n|---|---|---|---|---|")
            for p in research:
                print(f"| `{p.name}` | {p.default} | {p.unit} | {p.doc} | {p.research} |")
        print()
    return 0


def cmd_wake(args) -> int:
    """Each turbine's mean wind in a layout from the wake model, into a per-turbine scenario."""
    from wfc_ros.ros.params_file import read_params_file
    from wfc_ros.tools.wake import default_make, load_layout, scenario_text, shown_path, wake_winds
    try:
        layout = load_layout(args.layout)
        grid = read_params_file(args.grid_from).get("grid", {})
    except (OSError, ValueError) as exc:
        raise ParamError(str(exc)) from None
    if not (0.0 < args.ti < 0.5) or not (3.0 <= args.speed <= 25.0):
        raise ParamError(f"--speed must be 3-25 m/s and --ti 0-0.5, got {args.speed} and {args.ti}")
    grid = {k: v for k, v in grid.items() if k != "group_ids"}
    grid.update(name_values(args.grid_set, "--grid-set"))
    winds = wake_winds(layout, args.direction, args.speed, args.ti, *default_make())
    title = (args.title or f"{layout['name']}, wind from {args.direction:g} deg at {args.speed:g} m/s "
             f"(ambient turbulence {args.ti:g}), grid of {shown_path(args.grid_from)}")
    Path(args.out).write_text(scenario_text(layout, winds, grid, title))
    u = np.asarray(winds["wind_means_mps"])
    print(f"wfc wake: {u.size} turbines, mean wind {u.mean():.2f} m/s ({u.min():.2f}-{u.max():.2f}) -> {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="wfc", description="Wind farm primary frequency control (data-driven MPC) on ROS 2")
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run the scenario and write DIR/metrics.json")
    r.add_argument("--policy", choices=RUN_POLICIES, required=True,
                   help="farm policy: local MPPT, local droop or an adaptive local droop (droop_underspeed, "
                        "droop_variable, droop_ke), the central MPC, or a central baseline (available_power_order)")
    r.add_argument("--kdf", type=float, help="droop gain K_df [pu/Hz] (default from the scenario: 0.2)")
    r.add_argument("--seed", type=int, help="wind seed (default from the scenario)")
    r.add_argument("--duration", type=float, help="simulated seconds (default from the scenario: 10)")
    r.add_argument("--scenario", help="scenario params file (default: the paper's case study)")
    r.add_argument("--per-turbine", action="store_true", help="model each of the 150 DFIGs")
    r.add_argument("--in-process", action="store_true", help="simulate in this process, without DDS")
    r.add_argument("--no-bag", action="store_true", help="do not record the run into DIR/bag")
    r.add_argument("--mpc-set", nargs="+", metavar="NAME=VALUE",
                   help="MPC parameters (the mpc node's; `wfc params` lists them), e.g. time_budget_s=0.08")
    r.add_argument("--set", nargs="+", metavar="NAME=VALUE",
                   help="plant parameters for every node that has them (`wfc params`), e.g. speed_control=ge")
    r.add_argument("--models", choices=("pre-run", "online"), default="pre-run",
                   help="the MPC's models: fitted on 10 min of pre-run history and refined online (pre-run, "
                        "the default), or online only: the identification node starts from nothing and the "
                        "MPC takes each group's models as they arrive, a group without one on its droop share")
    r.add_argument("--warmup", type=float, default=0.0, metavar="S",
                   help="simulated seconds before the scenario: its events and its end come S later (0)")
    r.add_argument("--out", required=True, help="output directory")
    r.set_defaults(func=cmd_run)
    pp = sub.add_parser("paper", help="the paper's case study: every policy at K_df 0.2 and 0.3")
    pp.add_argument("--out", required=True, help="output directory")
    pp.add_argument("--seed", type=int, help="wind seed (default from the scenario)")
    pp.add_argument("--scenario", help="scenario params file (default: the paper's case study)")
    pp.add_argument("--in-process", action="store_true", help="simulate without DDS")
    pp.add_argument("--plant", nargs="+", choices=("paper", "ge"), default=["paper", "ge"],
                    help="the plants to run: paper (the paper's Section II MPPT law, speed_control static; "
                         "DIR/) and ge (GE's speed controller; DIR/ge/); default both")
    pp.set_defaults(func=cmd_paper)
    wk = sub.add_parser("wake", help="each turbine's mean wind in a farm layout from the wake model (FLORIS), "
                                     "into a per-turbine scenario file")
    wk.add_argument("--layout", default=str(Path(__file__).resolve().parents[2] / "config" / "layouts" / "horns_rev_1.yaml"),
                    help="layout file (default: Horns Rev 1, config/layouts/horns_rev_1.yaml)")
    wk.add_argument("--direction", type=float, required=True, help="wind direction [deg, from; 270 = from the west]")
    wk.add_argument("--speed", type=float, required=True, help="free-stream hub wind [m/s]")
    wk.add_argument("--ti", type=float, default=0.06, help="ambient turbulence intensity (default 0.06, offshore)")
    wk.add_argument("--grid-from", default=str(default_scenario()),
                    help="scenario whose grid section the new one takes (default: the paper's case)")
    wk.add_argument("--grid-set", nargs="*", default=[], metavar="NAME=VALUE", help="grid values to change")
    wk.add_argument("--title", help="the scenario's first comment line")
    wk.add_argument("--out", required=True, help="scenario file to write")
    wk.set_defaults(func=cmd_wake)
    cp = sub.add_parser("campaign", help="scenarios x policies x seeds with 95 %% intervals (campaign.json, .md, box plots)")
    cp.add_argument("spec", help="campaign spec (YAML), e.g. config/campaigns/sustained.yaml")
    cp.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    cp.add_argument("--first-seed", type=int, default=1, help="first seed (default 1)")
    cp.add_argument("--jobs", type=int, default=2, help="parallel processes for the in-process runs (default 2)")
    cp.add_argument("--graph", action="store_true", help="run every run through the ROS graph, one at a time")
    cp.add_argument("--scheduler", metavar="ADDRESS",
                    help="run the in-process runs on a Dask cluster: its scheduler's address (tcp://HOST:8786), "
                         "or local:N for a LocalCluster of N worker processes here (needs requirements-dask.txt)")
    cp.add_argument("--out", required=True, help="output directory")
    cp.set_defaults(func=lambda a: __import__("wfc_ros.tools.campaign", fromlist=["main"]).main(a))
    t1 = sub.add_parser("table1", help="Table I: SDMD vs EDMD-101 prediction on random scenarios")
    t1.add_argument("--scenarios", type=int, default=100, help="number of random scenarios (100)")
    t1.add_argument("--seed", type=int, default=1, help="scenario seed (1; seed 2 is for development)")
    t1.add_argument("--turbulence", type=float, nargs=2, default=(0.02, 0.035), metavar=("LO", "HI"),
                    help="I_ref drawn uniformly in [LO, HI] (default 0.02 0.035; IEC B is 0.14)")
    t1.add_argument("--turbine-model", choices=("ge_1.5mw", "nrel_5mw"), default="ge_1.5mw",
                    help="the make of the scenarios' unit (ge_1.5mw, the paper's)")
    t1.add_argument("--plant", nargs="+", choices=("paper", "ge"),
                    help="the GE 1.5 MW's speed controllers to run on: paper (the paper's Section II MPPT law; "
                         "DIR/) and ge (GE's speed controller; DIR/ge/, and its table beside in DIR/table1.md); "
                         "default both")
    t1.add_argument("--table-only", action="store_true",
                    help="the table and the control questions, without the data-efficiency and extrapolation "
                         "analyses (about half the time; a plant beside the first always runs so)")
    t1.add_argument("--dither-pu", type=float, default=0.0,
                    help="add a +/- this P_ref square wave (held 0.5-3 s at random) to the history: an "
                         "identification experiment's excitation; the predicted 10 s stay as they are (0)")
    t1.add_argument("--jobs", type=int, default=1, help="scenarios evaluated in this many processes (1); "
                        "the multi-step fit's figures may differ in their last digits between values")
    t1.add_argument("--out", required=True, help="output directory")
    t1.set_defaults(func=cmd_table1)
    idf = sub.add_parser("identify", help="fit an SDMD model (or, with --method arx, an ARX) from recorded history (CSV or bag)")
    idf.add_argument("source", help="CSV with t_s, omega_r_pu, p_ref_pu, wind_speed_mps "
                                    "(or a `wfc run` timeseries.csv with --group), or a bag directory / .mcap")
    idf.add_argument("--group", type=int, help="group id in a `wfc run` timeseries.csv or a bag (bag default 1)")
    idf.add_argument("--unit", type=int, default=0, help="unit index within the group (0)")
    idf.add_argument("--observables", choices=("paper", "inverse"), default="paper",
                     help="observable set (eq. 16 as printed, or exp(-alpha v/omega))")
    idf.add_argument("--alpha", type=float, help="exponent alpha (default: by holdout on the data)")
    idf.add_argument("--method", choices=("paper", "multistep", "auto", "arx"), default="paper",
                     help="A and B by eq. (20)'s least squares (paper), refined by the multi-step "
                          "prediction-error fit (multistep), or whichever predicts the data's own "
                          "held-back last 20 %% better (auto); or an ARX on delays of omega, v and "
                          "P_ref (arx; its window and delays by holdout on the latest 30 s)")
    idf.add_argument("--dt", type=float, default=0.1, help="sample step [s] (0.1)")
    idf.add_argument("--out", default="sdmd_model.json", help="model file to write (JSON)")
    idf.set_defaults(func=cmd_identify)
    bg = sub.add_parser("bag", help="offline analysis of a recorded bag (no DDS)")
    bsub = bg.add_subparsers(dest="bag_command", required=True)
    for name, hlp in (("info", "topics, types, counts, duration, size (JSON)"),
                      ("metrics", "nadir, gamma, droop tracking, MPC latency and fallbacks (JSON)"),
                      ("plot", "frequency, farm power, rotor speed per group (PNG)"),
                      ("export", "one CSV per topic"),
                      ("view-channels", "the live view's derived channels beside the bag (view_channels.mcap), "
                                        "for the Foxglove layout")):
        b = bsub.add_parser(name, help=hlp)
        b.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
        if name in ("plot", "export"):
            b.add_argument("--out", required=True, help="output directory")
        if name == "view-channels":
            b.add_argument("--kdf", type=float, help="K_df [pu/Hz] of the requirement, for a bag without "
                                                     "/mpc/status (a bag with one uses its MPC's)")
            b.add_argument("--out", help="file to write [default: view_channels.mcap in the bag directory]")
        b.set_defaults(func=cmd_bag)
    rp = sub.add_parser("replay", help="republish a bag on its original topics, with its timing")
    rp.add_argument("bag", help="bag directory or .mcap file")
    rp.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    rp.add_argument("--start", type=float, default=0.0, help="start offset into the bag [s]")
    rp.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    rp.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    rp.add_argument("--no-clock", action="store_true", help="do not publish /clock when the bag has none")
    rp.add_argument("--wait-for-subscribers", type=float, default=2.0, metavar="S",
                    help="wait up to S seconds for every known subscriber of the replayed topics to match "
                         "before the first message [default 2]")
    rp.add_argument("--view", type=int, nargs="?", const=8765, metavar="PORT",
                    help="serve the replayed topics to the Foxglove app (the live view's server, localhost:8765)")
    rp.set_defaults(func=cmd_replay)
    ch = sub.add_parser("chaos", help="fault-injection campaign: the graph without a fault, then once per fault "
                                      "(kills, a stalled MPC, hostile writers, garbage inputs, a bad model)")
    ch.add_argument("scenario", help="scenario params file (run in real time)")
    ch.add_argument("--out", required=True, help="output directory (chaos.json, chaos.md, runs/)")
    ch.add_argument("--quick", action="store_true", help="a fault-free run and three faults (under 2 min)")
    ch.add_argument("--seed", type=int, default=0, help="seed of the fault times [default 0]")
    ch.add_argument("--faults", nargs="+", metavar="FAULT", help="only these faults (names as in chaos.json)")
    ch.set_defaults(func=cmd_chaos)
    u = sub.add_parser("up", help="start the whole graph from a scenario file (separate processes) until "
                                  "it finishes or Ctrl-C")
    u.add_argument("scenario", help="scenario params file (sections grid, turbine_group_<id>, and optionally "
                                    "identification, mpc, recorder)")
    u.add_argument("--out", help="output folder: params.yaml, logs/, bag/, up_summary.json (default runs/up_<UTC>)")
    u.add_argument("--policy", choices=("mppt", "droop", "mpc"), help="the MPC node's policy (default: the "
                                                                    "scenario's mpc section, else mpc)")
    u.add_argument("--no-bag", action="store_true", help="do not start the recorder")
    u.add_argument("--view", type=int, nargs="?", const=8765, metavar="PORT",
                   help="also serve the graph's topics to the Foxglove app (WebSocket, localhost, port 8765)")
    u.add_argument("--max-restarts", type=int, default=3,
                   help="restarts of each controller-side node (mpc, identification, recorder) that dies (3; 0: none)")
    from wfc_ros.tools.graph import RESTART_BACKOFF_S
    u.add_argument("--restart-backoff", type=float, default=RESTART_BACKOFF_S, metavar="S",
                   help=f"delay before a restart, doubled for each further restart of the node, at most 8 s ({RESTART_BACKOFF_S:g})")
    u.add_argument("--models", choices=("pre-run", "online"), default="pre-run",
                   help="initial models fitted on pre-run history (pre-run, the default, unless the scenario "
                        "gives initial_model_files), or none: the identification node fits them online and "
                        "each group gets its droop share until its model arrives (online)")
    u.add_argument("--no-history", action="store_true", help="the same as --models online")
    u.set_defaults(func=cmd_up)
    lc = sub.add_parser("lifecycle", help="get or change a managed node's lifecycle state (as ros2 lifecycle)")
    lc.add_argument("node", help="node name, e.g. mpc")
    lc.add_argument("transition", choices=("get", *TRANSITIONS))
    lc.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node (10)")
    lc.set_defaults(func=cmd_lifecycle)
    pa = sub.add_parser("param", help="get or set a running node's parameter (as ros2 param)")
    pa.add_argument("action", choices=("get", "set"))
    pa.add_argument("node", help="node name, e.g. mpc")
    pa.add_argument("name", help="parameter name, e.g. kdf_pu_per_hz")
    pa.add_argument("value", nargs="?", help="new value (YAML: 0.3, mpc, true)")
    pa.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the node (10)")
    pa.set_defaults(func=cmd_param)
    p = sub.add_parser("params", help="list every parameter with its default, unit and source")
    p.set_defaults(func=cmd_params)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from wfc_ros.ros.dds_env import use_dds_profile  # before any DDS participant, ours or a child's
    use_dds_profile()
    try:
        return args.func(args)
    except ParamError as exc:
        print(f"wfc: error: {exc}", file=sys.stderr)
        return 2
    except (RuntimeError, TimeoutError) as exc:
        print(f"wfc: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
