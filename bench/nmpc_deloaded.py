"""The peer on the deloaded plant: local droop, the SDMD MPC and a nonlinear MPC (CasADi +
IPOPT) on a physical model with an ideal pitch speed limiter, from the same 10 % reserve, on
underfrequency_120s (config/damped_grid.yaml, 5 % step), per seed. Its gamma is the reference
for what an allocation could reach there.

    python bench/nmpc_deloaded.py [--seeds 7 8 9]     (needs requirements-bench.txt)
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario, mpc_scenario  # noqa: E402

OVER = {"reserve_pu": 0.1, "load_step_pu": 0.05}
KDF = 0.2


def nmpc_run(sc):
    from nmpc_casadi import CasadiNmpc, farm_controller
    sim = FarmSim(sc)
    w = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in sim.plants])
    nm = CasadiNmpc(w, sim.plants[0].dfig, 100, sc.dt_s, pitch_limited=True)
    ctrl, st = farm_controller(nm, KDF, baseline="p_deload_pu", bound="p_avail_pu")
    m = run_metrics(sim.run(sc.grid["duration_s"], ctrl))
    return m, np.array(st["latency_s"]), st["failed"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 8, 9])
    a = ap.parse_args()
    rows = []
    for seed in a.seeds:
        sc = load_scenario(ROOT / "config" / "damped_grid.yaml", {**OVER, "seed": seed, "control_mode": "droop"})
        droop = run_metrics(FarmSim(sc).run(sc.grid["duration_s"]))
        msc = mpc_scenario(sc, KDF)
        sim = FarmSim(msc)
        ctrl = InProcessMpc(sim, history_models(msc), KDF, {"rho_dev": 30.0})
        mpc = run_metrics(sim.run(msc.grid["duration_s"], ctrl))
        t0 = time.perf_counter()
        nm, lat, fails = nmpc_run(msc)
        rows.append((seed, droop, mpc, nm, lat, fails))
        print(f"seed {seed}: gamma droop {droop['rotor_speed_distortion_pu_per_s']:.4e}, MPC "
              f"{mpc['rotor_speed_distortion_pu_per_s']:.4e}, NMPC {nm['rotor_speed_distortion_pu_per_s']:.4e} "
              f"({time.perf_counter() - t0:.0f} s, {fails} failed solves)", file=sys.stderr, flush=True)
    print(f"\nunderfrequency_120s, 10 % reserve, K_df {KDF}, in-process\n")
    print("| seed | gamma droop | gamma SDMD MPC | gamma NMPC peer | MPC / peer | nadir droop / MPC / peer (Hz) | "
          "peer step median / p99 (ms) | peer failed solves |")
    print("|---|---|---|---|---|---|---|---|")
    for seed, d, m, n, lat, fails in rows:
        g = lambda x: x["rotor_speed_distortion_pu_per_s"]  # noqa: E731
        print(f"| {seed} | {g(d):.4e} | {g(m):.4e} | {g(n):.4e} | {g(m) / g(n):.2f} | {d['nadir_hz']:.3f} / "
              f"{m['nadir_hz']:.3f} / {n['nadir_hz']:.3f} | {1e3 * np.median(lat):.1f} / "
              f"{1e3 * np.percentile(lat, 99):.1f} | {fails} |")


if __name__ == "__main__":
    main()
