"""The peer on the deloaded plant: local droop, the SDMD MPC and a nonlinear MPC (CasADi +
IPOPT) on a physical model with an ideal pitch speed limiter, from the same 10 % reserve, on
underfrequency_120s (config/damped_grid.yaml, 5 % step), per seed. Its gamma is the reference
for what an allocation could reach there.

    python experiments/nmpc_deloaded/nmpc_deloaded.py [--seeds 7 8 9] [--jobs 2]     (needs requirements-bench.txt)
"""
import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402
from wfc_ros.tools.campaign import load_spec, policy_scenario, run_seed  # noqa: E402
from wfc_ros.tools.scenarios import mpc_scenario  # noqa: E402

SPEC = ROOT / "config" / "campaigns" / "sustained.yaml"
SCENARIO = "underfrequency_120s"   # 5 % step, 10 % reserve, rho_dev 30: the campaign's own runs


def reference_runs(seed: int):
    """The campaign's droop and MPC runs of SCENARIO for one seed (campaign rows), and the
    scenario a central allocation runs on (the MPC's: local droop as fallback, lock-step)."""
    spec = load_spec(SPEC)
    spec = {**spec, "scenarios": {SCENARIO: spec["scenarios"][SCENARIO]}, "policies": ["droop", "mpc"]}
    rows = {r["policy"]: r for r in run_seed(spec, seed)}
    kdf = spec["kdf_pu_per_hz"]
    return mpc_scenario(policy_scenario(spec["scenarios"][SCENARIO], "mpc", seed, kdf), kdf), rows["droop"], rows["mpc"]


KDF = load_spec(SPEC)["kdf_pu_per_hz"]


def nmpc_run(sc):
    from nmpc_casadi import CasadiNmpc, farm_controller
    sim = FarmSim(sc)
    w = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in sim.plants])
    nm = CasadiNmpc(w, sim.plants[0].dfig, 100, sc.dt_s, pitch_limited=True)
    ctrl, st = farm_controller(nm, KDF, baseline="p_deload_pu", bound="p_avail_pu")
    m = run_metrics(sim.run(sc.grid["duration_s"], ctrl))
    return m, np.array(st["latency_s"]), st["failed"]


def one_seed(seed: int):
    msc, droop, mpc = reference_runs(seed)
    nm, lat, fails = nmpc_run(msc)
    return seed, droop, mpc, nm, lat, fails


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 8, 9])
    ap.add_argument("--jobs", type=int, default=1, help="seeds in parallel processes (the peer's latency is then shared)")
    a = ap.parse_args()
    rows = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs) as pool:
        for row in pool.map(one_seed, a.seeds):
            seed, droop, mpc, nm, lat, fails = row
            rows.append(row)
            print(f"seed {seed}: gamma droop {droop['rotor_speed_distortion_pu_per_s']:.4e}, MPC "
                  f"{mpc['rotor_speed_distortion_pu_per_s']:.4e}, NMPC {nm['rotor_speed_distortion_pu_per_s']:.4e} "
                  f"({len(rows)}/{len(a.seeds)}, {time.perf_counter() - t0:.0f} s, {fails} failed solves)",
                  file=sys.stderr, flush=True)
    print(f"\nunderfrequency_120s, 10 % reserve, K_df {KDF}, in-process\n")
    print("| seed | gamma droop | gamma SDMD MPC | gamma NMPC peer | MPC / peer | nadir droop / MPC / peer (Hz) | "
          "peer step median / p99 (ms) | peer failed solves |")
    print("|---|---|---|---|---|---|---|---|")
    for seed, d, m, n, lat, fails in rows:
        g = lambda x: x["rotor_speed_distortion_pu_per_s"]  # noqa: E731
        print(f"| {seed} | {g(d):.4e} | {g(m):.4e} | {g(n):.4e} | {g(m) / g(n):.2f} | {d['nadir_hz']:.3f} / "
              f"{m['nadir_hz']:.3f} / {n['nadir_hz']:.3f} | {1e3 * np.median(lat):.1f} / "
              f"{1e3 * np.percentile(lat, 99):.1f} | {fails} |")
    if len(rows) > 1:
        from wfc_ros.core.stats import ci95
        g = {k: np.array([r[i]["rotor_speed_distortion_pu_per_s"] for r in rows]) for i, k in ((1, "droop"), (2, "mpc"), (3, "nmpc"))}
        ratio, (lo, hi) = ci95(g["mpc"] / g["nmpc"])
        print(f"\nmean gamma: droop {g['droop'].mean():.4e}, SDMD MPC {g['mpc'].mean():.4e}, NMPC peer "
              f"{g['nmpc'].mean():.4e}; MPC / peer {ratio:.3f} [{lo:.3f}, {hi:.3f}] (paired); MPC within 10 % of "
              f"the peer (MPC <= 1.1 peer) on {int(np.sum(g['mpc'] <= 1.1 * g['nmpc']))} of {len(rows)} seeds; "
              f"peer failed solves {sum(r[5] for r in rows)} of {sum(len(r[4]) for r in rows)}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
