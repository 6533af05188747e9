"""Speed of the sustained-response campaign: a 120 s in-process run of the 3-group farm with the
MPC once its models are fitted (goal: at most 2 s), against the same run under local droop (the
plant alone, the peer), the model fit, and a campaign's wall time (goal: 20 seeds in 15 min).

    python bench/bench_campaign.py [--seeds 5] [--campaign DIR]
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
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--campaign", help="a campaign output folder: report its wall time too")
    a = ap.parse_args()
    over = {"load_step_pu": 0.05, "reserve_pu": 0.1, "control_mode": "droop"}
    fit, mpc, droop = [], [], []
    for seed in range(1, a.seeds + 1):
        sc = load_scenario(ROOT / "config" / "damped_grid.yaml", {**over, "seed": seed})
        t0 = time.perf_counter()
        FarmSim(sc).run(sc.grid["duration_s"])
        droop.append(time.perf_counter() - t0)
        msc = mpc_scenario(sc, 0.2)
        t0 = time.perf_counter()
        models = history_models(msc)
        fit.append(time.perf_counter() - t0)
        sim = FarmSim(msc)
        ctrl = InProcessMpc(sim, models, 0.2)
        t0 = time.perf_counter()
        sim.run(msc.grid["duration_s"], ctrl)
        mpc.append(time.perf_counter() - t0)
        print(f"seed {seed}: fit {fit[-1]:.1f} s, MPC run {mpc[-1]:.2f} s, droop run {droop[-1]:.2f} s",
              file=sys.stderr, flush=True)
    med = lambda x: float(np.median(x))  # noqa: E731
    p99 = lambda x: float(np.percentile(x, 99))  # noqa: E731
    print("\n120 s in-process, 3 groups, underfrequency_120s (10 % reserve), "
          f"{a.seeds} seeds\n")
    print("| what | median (s) | p99 (s) | ratio to the droop run (median) | goal |")
    print("|---|---|---|---|---|")
    print(f"| MPC run, models fitted | {med(mpc):.2f} | {p99(mpc):.2f} | {med(mpc) / med(droop):.1f}x | <= 2 s |")
    print(f"| local droop run (plant only, the peer) | {med(droop):.2f} | {p99(droop):.2f} | 1.0x | - |")
    print(f"| SDMD fit on the 10 min history (3 groups) | {med(fit):.1f} | {p99(fit):.1f} | - | once per seed and plant |")
    if a.campaign:
        res = json.loads((Path(a.campaign) / "campaign.json").read_text())
        m = res["meta"]
        runs = res["runs"]
        print(f"\ncampaign {m['spec']['path']}: {m['seeds']} seeds, {len(runs)} runs, {m['jobs']} jobs: "
              f"wall {m['wall_s'] / 60:.1f} min (goal 15 min for 20 seeds); model fits {m['fit_s_total'] / 60:.1f} "
              f"CPU-min, runs {sum(r['run_s'] for r in runs) / 60:.1f} CPU-min")


if __name__ == "__main__":
    main()
