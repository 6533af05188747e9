"""A peer on the true plant: the best fixed split of the droop requirement among the groups,
chosen with hindsight on each seed's own run, against local droop and the SDMD MPC from the
same 10 % reserve, on underfrequency_120s (config/damped_grid.yaml, 5 % step).

Each group g gives the share s_g of the requirement on its deloaded order,
P_ref = p_deload - s_g K_df delta_f (clipped to [p_min, p_max], as local droop), with the
ratings-weighted mean of s_g equal to 1 (s_g on a 0.5 grid: 28 splits of 3 groups). Each split
runs on the plant itself, and the lowest gamma is kept. It is a bound for this class of
allocations found by search, not a policy (the choice sees the evaluation run). Equal shares
are local droop's split, commanded centrally.

    python experiments/reserve_floor/allocation_oracle.py [--seeds 20] [--first-seed 7] [--jobs 2]
"""
import argparse
import itertools
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from nmpc_deloaded import KDF, reference_runs  # noqa: E402
from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402
from wfc_ros.core.stats import ci95  # noqa: E402

GAMMA = "rotor_speed_distortion_pu_per_s"


def splits(n_groups: int = 3, step: float = 0.5) -> list[tuple]:
    """Every split (s_1..s_n) on a grid of `step` with mean 1 (equal ratings)."""
    m = int(round(n_groups / step))
    return [tuple(float(step * x) for x in c) for c in itertools.product(range(m + 1), repeat=n_groups) if sum(c) == m]


def share_controller(shares: dict, kdf: float):
    """FarmSim controller: each group's deloaded order less its share of K_df delta_f."""
    def ctrl(k, t, f, sim):
        df = sim.grid.delta_f_hz
        out = {}
        for p in sim.plants:
            base = sim.log.groups[p.group_id]["p_deload_pu"][-1]
            out[p.group_id] = np.clip(base - shares[p.group_id] * kdf * df, p.dfig.p_min_pu, p.dfig.p_max_pu)
        return out
    return ctrl


def one_seed(seed: int) -> dict:
    msc, droop, mpc = reference_runs(seed)
    gids = [g["group_id"] for g in msc.groups]
    runs = []
    for s in splits(len(gids)):
        m = run_metrics(FarmSim(msc).run(msc.grid["duration_s"], share_controller(dict(zip(gids, s)), KDF)))
        runs.append((s, m))
    best_s, best = min(runs, key=lambda r: r[1][GAMMA])
    equal = next(m for s, m in runs if all(x == 1.0 for x in s))
    return {"seed": seed, "droop": droop, "mpc": mpc, "equal": equal, "best": best, "best_split": best_s,
            "worst": max(m[GAMMA] for _, m in runs)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=7)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for r in pool.map(one_seed, seeds):
            rows.append(r)
            print(f"seed {r['seed']}: gamma droop {r['droop'][GAMMA]:.4e}, MPC {r['mpc'][GAMMA]:.4e}, equal split "
                  f"{r['equal'][GAMMA]:.4e}, best split {r['best'][GAMMA]:.4e} {r['best_split']} "
                  f"({len(rows)}/{len(seeds)}, {time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    g = {k: np.array([r[k][GAMMA] for r in rows]) for k in ("droop", "mpc", "equal", "best")}
    nad = {k: np.array([r[k]["nadir_hz"] for r in rows]) for k in ("droop", "mpc", "equal", "best")}
    print(f"\nunderfrequency_120s, 10 % reserve, K_df {KDF}, seeds {seeds[0]}-{seeds[-1]}, "
          f"{len(splits())} fixed splits per seed ({time.perf_counter() - t0:.0f} s)\n")
    print("| allocation | gamma mean [95 %] | minus droop, paired [95 %] | minus droop, % of droop | nadir (Hz) |")
    print("|---|---|---|---|---|")
    for k, name in (("droop", "local droop"), ("equal", "equal split, central"), ("mpc", "SDMD MPC"),
                    ("best", "best fixed split, hindsight (peer)")):
        m, (lo, hi) = ci95(g[k])
        d, (dlo, dhi) = ci95(g[k] - g["droop"]) if k != "droop" else (0.0, (0.0, 0.0))
        print(f"| {name} | {m:.4e} [{lo:.4e}, {hi:.4e}] | {d:+.2e} [{dlo:+.2e}, {dhi:+.2e}] | "
              f"{100 * d / g['droop'].mean():+.1f} % | {nad[k].mean():.3f} |")
    r, (rlo, rhi) = ci95(g["mpc"] / g["best"] - 1.0)
    print(f"\nSDMD MPC against the peer: gamma {100 * r:+.1f} % [{100 * rlo:+.1f}, {100 * rhi:+.1f}] "
          f"(paired ratio less 1); peer's spread over the splits: worst split {np.mean([x['worst'] for x in rows]):.4e}")
    print("best splits:", ", ".join(f"{r['seed']}: {r['best_split']}" for r in rows))


if __name__ == "__main__":
    main()
