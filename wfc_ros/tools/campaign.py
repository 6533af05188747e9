"""`wfc campaign`: scenarios x policies x seeds, with 95 % intervals and paired differences.

A spec (YAML) names its scenarios (a scenario file, the values set on it, the reserve, MPC
parameters, the MPC's model source ``models``: pre-run, the default, or online, the fit
method of its pre-run models, ``fit_method``: paper, the default, multistep, or arx, the
identification node's parameters ``identification``, and a warm-up ``warmup_s`` of
simulated time before the scenario's events, for every policy), the policies and the droop
gain. Policies:
- mppt: local MPPT, no reserve (``reserve_pu`` set to 0);
- droop: local droop with the scenario's reserve;
- mpc: the central MPC (the FarmController of the MPC node, in-process) with the same reserve;
- reserve: the scenario's reserve held, no frequency support (each unit on its deloaded
  order): what holding the reserve alone does to the rotors, the floor the support adds to.
Each seed is one task: its runs share the SDMD models fitted on the pre-run history of each
plant (a plant is the groups' parameters: the same for every scenario that differs only in its
grid), so models are fitted once per seed and plant and reused across policies and events.
Tasks run in parallel processes (``--jobs``) or on a Dask cluster (``--scheduler``, see
tools.executors); ``--graph`` runs every run through the ROS graph instead, one at a time. A
run that fails is listed with its reason in meta.failed; the others are kept.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from wfc_ros.core.stats import ci95
from wfc_ros.tools.executors import Progress, SchedulerError, parse_scheduler, reason_of, run_seeds
from wfc_ros.tools.scenarios import CENTRAL_BASELINES, LOCAL_POLICIES, central_settings, control_mode_of

# mppt, droop, the adaptive local droops and the central baselines as `wfc run` takes them
# (scenarios.RUN_POLICIES); reserve: MPPT holding the scenario's reserve
LOCAL_PEERS = tuple(p for p in LOCAL_POLICIES if p not in ("mppt", "droop"))
POLICIES = ("mppt", "droop", "mpc", "reserve", *LOCAL_PEERS, *CENTRAL_BASELINES)

# the metrics every run reports (campaign.json contract), then the extra ones kept beside them
METRICS = ("nadir_hz", "nadir_time_s", "max_rocof_hz_per_s", "qss_frequency_hz", "second_dip_hz",
           "settling_time_s", "rotor_speed_distortion_pu_per_s", "min_rotor_speed_pu",
           "energy_not_produced_mwh", "max_droop_tracking_error_pu", "fallbacks",
           "delivered_ratio_5s", "delivered_ratio_10s", "delivered_ratio_30s",
           "rotor_speed_distortion_detrended_pu_per_s", "peak_hz", "saturated_steps",
           "second_dip_time_s", "second_dip_depth_hz", "units_at_underspeed_protection",
           "underspeed_protection_turbine_s", "underspeed_protection_longest_s",
           "units_below_omega_min_before_event", "support_energy_10s_mj", "rotor_speed_recovery_time_s")


REPO_ROOT = Path(__file__).resolve().parents[2]   # where config/ lives in a source tree


class SpecError(ValueError):
    pass


def load_spec(path) -> dict:
    """Read and check a campaign spec; scenario files are resolved against the spec's folder
    first, then the working directory, then the source tree."""
    import yaml

    from wfc_ros.core.models import fitter_names
    path = Path(path)
    try:
        spec = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise SpecError(f"{path}: cannot read the spec: {e}") from e
    if not isinstance(spec, dict) or not isinstance(spec.get("scenarios"), dict) or not spec["scenarios"]:
        raise SpecError(f"{path}: a spec needs a 'scenarios' mapping (name: {{file, set}})")
    policies = spec.get("policies", list(POLICIES))
    bad = [p for p in policies if p not in POLICIES]
    if bad:
        raise SpecError(f"{path}: unknown policies {bad}; known: {list(POLICIES)}")
    scen = {}
    for name, s in spec["scenarios"].items():
        if not isinstance(s, dict) or "file" not in s:
            raise SpecError(f"{path}: scenario {name!r} needs a 'file'")
        f = Path(s["file"])
        for cand in (path.parent / f, Path.cwd() / f, REPO_ROOT / f):
            if cand.exists():
                f = cand
                break
        else:
            raise SpecError(f"{path}: scenario {name!r}: no file {s['file']}")
        fit_method = s.get("fit_method", "paper")
        if fit_method not in fitter_names():
            raise SpecError(f"{path}: scenario {name!r}: fit_method {fit_method!r}; known: {list(fitter_names())}")
        from wfc_ros.tools.closed_loop import MODEL_SOURCES
        source = s.get("models", "pre-run")
        if source not in MODEL_SOURCES:
            raise SpecError(f"{path}: scenario {name!r}: models {source!r}; known: {list(MODEL_SOURCES)}")
        warmup = s.get("warmup_s", 0.0)
        if not isinstance(warmup, (int, float)) or isinstance(warmup, bool) or not warmup >= 0:
            raise SpecError(f"{path}: scenario {name!r}: warmup_s must be a number of seconds >= 0, got {warmup!r}")
        scen[name] = {"file": str(f.resolve()), "set": dict(s.get("set") or {}),
                      "reserve_pu": float(s.get("reserve_pu", 0.0)), "mpc": dict(s.get("mpc") or {}),
                      "fit_method": fit_method, "models": source, "warmup_s": float(warmup),
                      "identification": dict(s.get("identification") or {})}
    compare = []
    for pair in spec.get("compare") or []:
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and all(x in scen for x in pair)):
            raise SpecError(f"{path}: compare: each entry is a pair of scenario names, got {pair!r}")
        compare.append([str(pair[0]), str(pair[1])])
    from wfc_ros.core.controller import CONTROLLER_PARAMS
    from wfc_ros.core.identification import IDENT_PARAMS
    from wfc_ros.core.params import ParamError, validate
    from wfc_ros.core.params import spec as spec_of
    for name, sc in scen.items():
        try:
            validate(sc["mpc"], CONTROLLER_PARAMS, f"scenario {name}: mpc")
            validate(sc["identification"], spec_of(IDENT_PARAMS), f"scenario {name}: identification")
        except ParamError as e:
            raise SpecError(f"{path}: {e}") from e
    return {"scenarios": scen, "policies": list(policies), "compare": compare,
            "kdf_pu_per_hz": float(spec.get("kdf_pu_per_hz", 0.2)),
            "history_s": float(spec.get("history_s", 600.0)), "path": str(path)}


def _policy_overrides(policy: str, scenario: dict, seed: int, kdf: float) -> dict:
    reserve = 0.0 if policy == "mppt" else scenario["reserve_pu"]
    return {**scenario["set"], "seed": seed, "kdf_pu_per_hz": kdf, "reserve_pu": reserve,
            "control_mode": "mppt" if policy in ("mppt", "reserve") else control_mode_of(policy)}


def policy_scenario(scenario: dict, policy: str, seed: int, kdf: float):
    """The Scenario a policy runs on for one seed: the spec scenario's file with its values,
    the seed, K_df, the reserve (none for MPPT) and the local mode (for the MPC, the fallback
    mode: wrap it in scenarios.mpc_scenario)."""
    from wfc_ros.tools.scenarios import load_scenario, with_warmup
    return with_warmup(load_scenario(scenario["file"], _policy_overrides(policy, scenario, seed, kdf)),
                       scenario.get("warmup_s", 0.0))


MPC_METRICS = ("max_droop_tracking_error_pu", "fallbacks", "saturated_steps", "first_qp_step_s",
               "first_full_qp_step_s", "models_accepted", "models_rejected")


def _row(name: str, policy: str, seed: int, log, mpc_status=None, extra=None, **times) -> dict:
    """One run's campaign row: its metrics (METRICS), with the MPC's tracking, fallbacks,
    saturation and models when it ran (``extra``: further per-run facts, e.g. the models' 10 s
    responses)."""
    from wfc_ros.core.metrics import mpc_summary, run_metrics
    m = run_metrics(log)
    row = {"scenario": name, "policy": policy, "seed": seed, **times}
    if mpc_status is not None:
        s = mpc_summary(mpc_status, log.dt_s)
        m.update({k: s[k] for k in MPC_METRICS})
        row["model_rejections"] = s["model_rejections"]
    row.update({k: m.get(k) for k in (*METRICS, *MPC_METRICS)})
    return {**row, **(extra or {})}


def run_seed(spec: dict, seed: int) -> list[dict]:
    """Every (scenario, policy) run of one seed, in-process; models fitted once per plant."""
    from sim_nodes.farm import FarmSim
    from wfc_ros.tools.closed_loop import InProcessMpc, controller_sections, in_process_values
    from wfc_ros.tools.history import cached_history_models
    from wfc_ros.tools.scenarios import mpc_scenario

    kdf, models = spec["kdf_pu_per_hz"], {}

    def one(name, scen, policy):
        t0 = time.perf_counter()
        sc = policy_scenario(scen, policy, seed, kdf)
        fit_s = 0.0
        if policy == "mpc" or policy in CENTRAL_BASELINES:
            sc = mpc_scenario(sc, kdf)
            mpc_values, source = central_settings(policy, scen["mpc"], scen["models"])
            key = json.dumps([sc.groups, scen["fit_method"]], sort_keys=True, default=str)
            if key not in models and source == "pre-run":
                tf = time.perf_counter()
                models[key] = cached_history_models(sc, spec["history_s"], method=scen["fit_method"])
                fit_s = time.perf_counter() - tf
            sim = FarmSim(sc)
            sections = controller_sections(sc, kdf, source, scen["fit_method"], None, mpc_values,
                                           scen["identification"])
            ctrl = InProcessMpc(sim, models[key] if source == "pre-run" else None, kdf,
                                *in_process_values(sections))
            tr = time.perf_counter()
            log, status = sim.run(sc.grid["duration_s"], ctrl), ctrl.status
            extra = {"model_responses_10s": ctrl.accepted_responses()}
        else:
            tr = time.perf_counter()
            log, status, extra = FarmSim(sc).run(sc.grid["duration_s"]), None, None
        run_s = time.perf_counter() - tr
        return _row(name, policy, seed, log, status, extra, fit_s=fit_s, run_s=run_s,
                    wall_s=time.perf_counter() - t0)

    return _each_run(spec, seed, one)


def _each_run(spec: dict, seed: int, one) -> list[dict]:
    """one(name, scenario, policy) of every run of the seed; a run that raises becomes
    {scenario, policy, seed, failed: reason} and the seed's other runs go on."""
    rows = []
    for name, scen in spec["scenarios"].items():
        for policy in spec["policies"]:
            try:
                rows.append(one(name, scen, policy))
            except Exception as e:   # noqa: BLE001 - reported with its run; nothing else is lost
                rows.append({"scenario": name, "policy": policy, "seed": seed, "failed": reason_of(e)})
    return rows


def run_seed_graph(spec: dict, seed: int, out: Path) -> list[dict]:
    """The same runs through the ROS graph (the nodes as processes), one at a time."""
    from wfc_ros.tools.closed_loop import run_mpc_graph
    from wfc_ros.tools.graph import collect_run

    kdf = spec["kdf_pu_per_hz"]

    def one(name, scen, policy):
        t0 = time.perf_counter()
        sc = policy_scenario(scen, policy, seed, kdf)
        sub = out / "graph_runs" / f"{name}_{policy}_seed{seed}"
        sub.mkdir(parents=True, exist_ok=True)
        if policy == "mpc" or policy in CENTRAL_BASELINES:
            mpc_values, source = central_settings(policy, scen["mpc"], scen["models"])
            log = run_mpc_graph(sc, sub, kdf, mpc_overrides=mpc_values, history_s=spec["history_s"],
                                fit_method=scen["fit_method"], model_source=source,
                                ident_overrides=scen["identification"])
            status = log.mpc_status
        else:
            log, status = collect_run(sc, sub), None
        wall = time.perf_counter() - t0
        return _row(name, policy, seed, log, status, fit_s=0.0, run_s=wall, wall_s=wall)

    return _each_run(spec, seed, one)


PAIRS = (("mpc", "droop"), ("droop", "reserve"), ("mpc", "reserve"))   # paired.<scenario>.<a>_vs_<b>


def pairs(policies) -> list:
    """The paired comparisons of a spec's policies: PAIRS, then the MPC against every other
    policy it runs beside (mpc_vs_<peer>)."""
    out = [(a, b) for a, b in PAIRS if a in policies and b in policies]
    if "mpc" in policies:
        out += [("mpc", p) for p in policies if p != "mpc" and ("mpc", p) not in out]
    return out


def summarise(rows: list[dict], spec: dict) -> dict:
    """results.<scenario>.<policy>.<metric> = {mean, ci95, n}; paired.<scenario>.mpc_vs_droop.
    <metric> = {mean_diff, ci95, n} (MPC minus droop, paired by seed), and with the reserve
    policy, droop_vs_reserve and mpc_vs_reserve; mpc_vs_<peer> for every other policy of the
    spec. A metric that is None in a run (not defined
    there) is left out of its statistics; n says how many were used."""
    results, paired = {}, {}
    for name in spec["scenarios"]:
        results[name] = {}
        for policy in spec["policies"]:
            rs = [r for r in rows if r["scenario"] == name and r["policy"] == policy]
            results[name][policy] = {}
            for k in METRICS:
                vals = [float(r[k]) for r in rs if r.get(k) is not None and math.isfinite(float(r[k]))]
                mean, ci = ci95(vals) if vals else (None, None)
                results[name][policy][k] = {"mean": mean, "ci95": ci, "n": len(vals)}
        by = {(r["policy"], r["seed"]): r for r in rows if r["scenario"] == name}
        seeds = sorted({r["seed"] for r in rows if r["scenario"] == name})
        for a, b in pairs(spec["policies"]):
            pair = paired.setdefault(name, {})[f"{a}_vs_{b}"] = {}
            for k in METRICS:
                d = [float(by[(a, s)][k]) - float(by[(b, s)][k]) for s in seeds
                     if (a, s) in by and (b, s) in by
                     and by[(a, s)].get(k) is not None and by[(b, s)].get(k) is not None]
                mean, ci = ci95(d) if d else (None, None)
                pair[k] = {"mean_diff": mean, "ci95": ci, "n": len(d)}
    out = {"results": results, "paired": paired}
    if spec.get("compare"):
        out["compare"] = {f"{a}_vs_{b}": compare_scenarios(rows, a, b, spec["policies"]) for a, b in spec["compare"]}
    return out


EFFECTS = (("droop", "mppt"), ("mpc", "droop"))
COMPARE_METRICS = ("nadir_hz", "nadir_time_s", "max_rocof_hz_per_s", "qss_frequency_hz",
                   "rotor_speed_distortion_pu_per_s")


def compare_scenarios(rows: list[dict], a: str, b: str, policies) -> dict:
    """Scenario a against scenario b (e.g. a grid and its one-machine equivalent), per policy,
    paired by seed: {policy: {metric: {mean_diff, ci95, max_abs_diff, n}}} (a minus b), and
    ``effects``: each policy effect (droop - MPPT, MPC - droop) in both, with ``same_sign``."""
    by = {(r["scenario"], r["policy"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})

    def diffs(sa, pa, sb, pb, k):
        return [float(by[(sa, pa, s)][k]) - float(by[(sb, pb, s)][k]) for s in seeds
                if (sa, pa, s) in by and (sb, pb, s) in by
                and by[(sa, pa, s)].get(k) is not None and by[(sb, pb, s)].get(k) is not None]

    out = {}
    for p in policies:
        out[p] = {}
        for k in COMPARE_METRICS:
            d = diffs(a, p, b, p, k)
            mean, ci = ci95(d) if d else (None, None)
            out[p][k] = {"mean_diff": mean, "ci95": ci, "max_abs_diff": max(map(abs, d)) if d else None, "n": len(d)}
    out["effects"] = {}
    for hi, lo in EFFECTS:
        if hi in policies and lo in policies:
            e = {}
            for k in ("nadir_hz", "rotor_speed_distortion_pu_per_s"):
                ea, eb = diffs(a, hi, a, lo, k), diffs(b, hi, b, lo, k)
                ma, mb = (float(np.mean(x)) if x else None for x in (ea, eb))
                e[k] = {a: ma, b: mb, "same_sign": None if ma is None or mb is None else bool(np.sign(ma) == np.sign(mb))}
            out["effects"][f"{hi}_vs_{lo}"] = e
    return out


def _fmt(stat: dict, key="mean") -> str:
    m, ci = stat.get(key), stat.get("ci95")
    if m is None:
        return "-"
    s = f"{m:.4g}"
    return s + (f" +/- {0.5 * (ci[1] - ci[0]):.2g}" if ci else "")


def markdown(summary: dict, spec: dict, meta: dict) -> str:
    lines = [f"# Campaign: {Path(spec['path']).name}", "",
             f"{meta['seeds']} seeds ({meta['path']}), K_df {spec['kdf_pu_per_hz']} pu/Hz; "
             f"mean +/- half-width of the 95 % interval (Student t); wall time {meta['wall_s']:.0f} s.", ""]
    for name, by_policy in summary["results"].items():
        pols = list(by_policy)
        lines += [f"## {name}", "", "| metric | " + " | ".join(pols) + " | MPC - droop (paired) |",
                  "|---|" + "---|" * (len(pols) + 1)]
        for k in METRICS:
            pair = summary["paired"].get(name, {}).get("mpc_vs_droop", {}).get(k)
            lines.append(f"| `{k}` | " + " | ".join(_fmt(by_policy[p][k]) for p in pols) + " | "
                         + (_fmt(pair, "mean_diff") if pair else "-") + " |")
        lines.append("")
    for a, b in spec.get("compare") or []:
        comp = summary["compare"][f"{a}_vs_{b}"]
        pols = [p for p in comp if p != "effects"]
        lines += [f"## {a} against {b} (paired by seed, {a} minus {b})", "",
                  "| metric | " + " | ".join(f"{p}: mean diff | {p}: max abs diff" for p in pols) + " |",
                  "|---|" + "---|---|" * len(pols)]
        for k in COMPARE_METRICS:
            lines.append(f"| `{k}` | " + " | ".join(
                f"{_fmt(comp[p][k], 'mean_diff')} | " + (f"{comp[p][k]['max_abs_diff']:.4g}" if comp[p][k]["max_abs_diff"] is not None else "-")
                for p in pols) + " |")
        lines += ["", f"| effect | metric | {a} | {b} | same sign |", "|---|---|---|---|---|"]
        for eff, by_metric in comp["effects"].items():
            for k, e in by_metric.items():
                vals = [e[a], e[b]]
                lines.append(f"| {eff.replace('_vs_', ' - ')} | `{k}` | " + " | ".join(
                    "-" if x is None else f"{x:+.4g}" for x in vals) + f" | {e['same_sign']} |")
        lines.append("")
    return "\n".join(lines)


BOX_METRICS = ("nadir_hz", "peak_hz", "rotor_speed_distortion_pu_per_s", "delivered_ratio_30s",
               "min_rotor_speed_pu", "energy_not_produced_mwh")


def box_plots(rows: list[dict], spec: dict, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    for name in spec["scenarios"]:
        fig, axes = plt.subplots(1, len(BOX_METRICS), figsize=(3.0 * len(BOX_METRICS), 3.4))
        for ax, k in zip(axes, BOX_METRICS):
            data, labels = [], []
            for p in spec["policies"]:
                vals = [r[k] for r in rows if r["scenario"] == name and r["policy"] == p and r.get(k) is not None]
                if vals:
                    data.append(vals)
                    labels.append(p)
            if data:
                ax.boxplot(data, tick_labels=labels)
            ax.set_title(k.replace("_", " "), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(True, alpha=0.3)
        fig.suptitle(f"{name}: {len({r['seed'] for r in rows})} seeds", fontsize=9)
        fig.tight_layout()
        p = out / f"box_{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def run_campaign(spec: dict, seeds: list[int], out: Path, jobs: int = 1, graph: bool = False,
                 progress=None, scheduler: str | None = None) -> dict:
    """Every run of the spec over the seeds (in-process: in this process, --jobs processes or
    on a Dask scheduler; or through the graph, one at a time). A run that fails is listed in
    meta.failed with its reason and left out of the statistics; the others are kept."""
    from functools import partial

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows: list[dict] = []
    failed: list[dict] = []
    bar = Progress(len(seeds), len(spec["scenarios"]) * len(spec["policies"]), progress)
    fn = partial(run_seed_graph, out=out) if graph else run_seed
    info: dict = {}
    for seed, got, error in run_seeds(fn, spec, seeds, 1 if graph else jobs, None if graph else scheduler, info):
        if error:
            failed.append({"scenario": None, "policy": None, "seed": seed, "reason": error})
            bar.update(seed, [(None, None, error)])
            continue
        bad = [r for r in got if "failed" in r]
        failed += [{"scenario": r["scenario"], "policy": r["policy"], "seed": seed, "reason": r["failed"]} for r in bad]
        rows += [r for r in got if "failed" not in r]
        bar.update(seed, [(r["scenario"], r["policy"], r["failed"]) for r in bad])
    rows.sort(key=lambda r: (list(spec["scenarios"]).index(r["scenario"]), r["policy"], r["seed"]))
    failed.sort(key=lambda f: (f["seed"], str(f["scenario"]), str(f["policy"])))
    meta = {"seeds": len(seeds), "seed_list": list(seeds), "path": "ros-graph" if graph else "in-process",
            "jobs": 1 if graph else jobs, "wall_s": time.perf_counter() - t0,
            "fit_s_total": float(sum(r["fit_s"] for r in rows)), "spec": spec, "failed": failed}
    if info:
        meta["scheduler"] = info
    res = {**summarise(rows, spec), "meta": meta, "runs": rows}
    (out / "campaign.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    (out / "campaign.md").write_text(markdown(res, spec, meta))
    box_plots(rows, spec, out)
    return res


# the fields of campaign.json that time the work (meta, and each run) or say where it ran:
# everything else is the same wherever the runs ran (--jobs, --scheduler)
TIMING_FIELDS = {"meta": ("wall_s", "fit_s_total", "scheduler", "jobs"), "runs": ("wall_s", "fit_s", "run_s")}


def without_timing(res: dict) -> str:
    """campaign.json without TIMING_FIELDS, as canonical JSON: equal wherever the runs ran."""
    x = json.loads(json.dumps(res, default=float))
    for k in TIMING_FIELDS["meta"]:
        x["meta"].pop(k, None)
    for run in x["runs"]:
        for k in TIMING_FIELDS["runs"]:
            run.pop(k, None)
    return json.dumps(x, sort_keys=True)


def main(args) -> int:
    try:
        spec = load_spec(args.spec)
    except SpecError as e:
        print(f"wfc campaign: {e}", file=sys.stderr)
        return 2
    if args.seeds < 1:
        print("wfc campaign: --seeds must be at least 1", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print("wfc campaign: --jobs must be at least 1", file=sys.stderr)
        return 2
    scheduler = getattr(args, "scheduler", None)
    if scheduler is not None:
        if args.graph:
            print("wfc campaign: --graph runs the graph here, one run at a time; --scheduler is for "
                  "the in-process runs", file=sys.stderr)
            return 2
        try:
            parse_scheduler(scheduler)
        except SchedulerError as e:
            print(f"wfc campaign: {e}", file=sys.stderr)
            return 2
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    try:
        res = run_campaign(spec, seeds, Path(args.out), args.jobs, args.graph, scheduler=scheduler)
    except SchedulerError as e:   # no dask, an unreachable scheduler, no workers
        print(f"wfc campaign: {e}", file=sys.stderr)
        return 2
    failed = res["meta"]["failed"]
    print(f"campaign: {len(res['runs'])} runs over {len(seeds)} seeds in {res['meta']['wall_s']:.0f} s, "
          f"{len(failed)} failed -> {Path(args.out) / 'campaign.json'}")
    for f in failed:
        what = f"seed {f['seed']}" + (f" {f['scenario']}/{f['policy']}" if f["scenario"] else "")
        print(f"wfc campaign: {what} failed: {f['reason']}", file=sys.stderr)
    return 1 if failed else 0
