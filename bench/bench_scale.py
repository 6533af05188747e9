"""The central QP's step against the number of individually modelled turbines, and where its
time goes (the measurement a decomposition would start from).

    python bench/bench_scale.py [--turbines 150 500 1000 2000] [--steps 40] [--json FILE] [--plot FILE.png]

The farm: N turbines, each with its own pre-run SDMD model: the 150 models of the paper's case
per turbine (seed 1, the model cache), the k-th turbine taking model k mod 150 and that turbine's
measured state with its wind scaled by 1 + 0.02 sin(k) (so that no two turbines are alike).
The steps: a frequency dip to -0.3 Hz and back over `--steps` steps of 0.1 s, K_df 0.2. Per
size: FarmMpc.step's median and p99, OSQP's iterations, and its parts: the step's vectors (free
response, bounds), OSQP's update of q, l, u, its ADMM iterations and its polish, as OSQP times
them. A decomposed solve is not built: `max_diff_pu` (its largest P_ref difference from the
central QP) is null in the JSON.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.controller import CONTROLLER_PARAMS  # noqa: E402
from wfc_ros.core.mpc import FarmMpc  # noqa: E402
from wfc_ros.tools.history import cached_history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402


def paper_turbines():
    """The paper case's 150 per-turbine models, and each turbine's omega, wind and P_MPPT
    after 2 s under MPPT (the simulator's log)."""
    sc = mpc_scenario(load_scenario(ROOT / "config" / "paper_case.yaml", {"per_turbine": True, "seed": 1}), 0.2)
    models = cached_history_models(sc)
    sim = FarmSim(sc)
    sim.run(2.0)
    ms = [m for g in sorted(models) for m in models[g]]
    last = lambda f: np.concatenate([np.asarray(sim.log.groups[p.group_id][f][-1], float)  # noqa: E731
                                     for p in sim.plants])
    return ms, last("omega_r_pu"), last("wind_speed_mps"), last("p_mppt_pu")


def measure(n, ms, omega, wind, pm, steps, values):
    k = np.arange(n)
    src = k % len(ms)
    mpc = FarmMpc(np.full(n, 1.5), 0.1, 1.12, 0.7, 1.3, values["p_rate_pu_per_s"] * 0.1, values, 0.1)
    for i in range(n):
        mpc.set_model(i, ms[src[i]])
    mpc.prepare()
    om, v = omega[src], wind[src] * (1.0 + 0.02 * np.sin(k))
    p_m = pm[src]
    infos, times, iters = [], [], []
    solve = mpc._prob.solve

    def timed_solve(*a, **kw):   # OSQP's own timings of each solve of the step
        res = solve(*a, **kw)
        infos[-1].append(res.info)
        return res
    mpc._prob.solve = timed_solve
    p_prev = p_m.copy()
    for s in range(steps + 5):      # 5 steps at 0 Hz first (warm start, history)
        df = -0.3 * np.sin(np.pi * max(s - 5, 0) / steps)
        infos.append([])
        t0 = time.perf_counter()
        res = mpc.step(om, v, p_m, p_prev, df, 0.2)
        dt = time.perf_counter() - t0
        if s >= 5:
            times.append(dt)
            iters.append(res.iterations)
        p_prev = res.p_ref_pu
    parts = {"update": [], "admm": [], "polish": []}
    for inf in infos[5:]:
        parts["update"].append(sum(i.update_time for i in inf))
        parts["admm"].append(sum(i.solve_time for i in inf))
        parts["polish"].append(sum(i.polish_time for i in inf))
    t = np.array(times)
    osqp_s = np.array(parts["update"]) + np.array(parts["admm"]) + np.array(parts["polish"])
    return {"median_ms": 1e3 * float(np.median(t)), "p99_ms": 1e3 * float(np.percentile(t, 99)),
            "iterations_median": float(np.median(iters)), "max_diff_pu": None,
            "parts_median_ms": {"vectors_and_python": 1e3 * float(np.median(t - osqp_s)),
                                "osqp_update": 1e3 * float(np.median(parts["update"])),
                                "osqp_admm": 1e3 * float(np.median(parts["admm"])),
                                "osqp_polish": 1e3 * float(np.median(parts["polish"]))},
            "variables": int(mpc.nx), "constraints": int(mpc.m)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turbines", type=int, nargs="+", default=[150, 500, 1000, 2000])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--json", help="write the figures here (sizes.<N>.{median_ms, p99_ms, max_diff_pu})")
    ap.add_argument("--plot", help="the scaling curve: step median and p99 against N, log-log (PNG)")
    a = ap.parse_args()
    ms, omega, wind, pm = paper_turbines()
    values = {k: p.default for k, p in CONTROLLER_PARAMS.items()}
    values["time_budget_s"] = 1.0     # time every step to its end: no fallback at the budget
    sizes = {}
    for n in a.turbines:
        sizes[str(n)] = measure(n, ms, omega, wind, pm, a.steps, values)
        print(f"{n} turbines: {sizes[str(n)]['median_ms']:.1f} ms median", file=sys.stderr, flush=True)
    print(f"\nFarmMpc.step, central OSQP, {a.steps} steps of a dip to -0.3 Hz, each turbine its own model\n")
    print("| turbines | variables | rows | step median (ms) | step p99 (ms) | ratio to 150 (median) | iterations | "
          "vectors + Python (ms) | OSQP update (ms) | OSQP ADMM (ms) | OSQP polish (ms) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    base = sizes[str(a.turbines[0])]["median_ms"]
    for n, r in sizes.items():
        p = r["parts_median_ms"]
        print(f"| {n} | {r['variables']} | {r['constraints']} | {r['median_ms']:.1f} | {r['p99_ms']:.1f} | "
              f"{r['median_ms'] / base:.1f}x | {r['iterations_median']:.0f} | {p['vectors_and_python']:.1f} | "
              f"{p['osqp_update']:.1f} | {p['osqp_admm']:.1f} | {p['osqp_polish']:.1f} |")
    if len(sizes) > 1:
        ns = np.array([int(n) for n in sizes], float)
        med = np.array([r["median_ms"] for r in sizes.values()])
        print(f"\nfitted exponent of the median: N^{np.polyfit(np.log(ns), np.log(med), 1)[0]:.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"sizes": sizes, "decomposed": None}, indent=1) + "\n")
    if a.plot:
        plot(sizes, a.plot)


def plot(sizes: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401
    ns = [int(n) for n in sizes]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for key, label in (("median_ms", "step median"), ("p99_ms", "step p99")):
        ax.loglog(ns, [sizes[str(n)][key] for n in ns], "o-", label=f"central OSQP, {label}")
    ax.axhline(100.0, color="k", lw=0.8, ls="--", label="control period (100 ms)")
    ax.axhline(20.0, color="r", lw=0.8, ls=":", label="goal at 1000 turbines (20 ms)")
    ax.set_xticks(ns, [str(n) for n in ns])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("turbines, each with its own model")
    ax.set_ylabel("FarmMpc.step (ms)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
