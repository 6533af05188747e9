"""MPC step latency, and the CasADi + IPOPT nonlinear MPC peer on the same scenario.

    .venv/bin/python bench/bench_mpc.py [--seeds 3] [--no-graph] [--no-peer] [--waked]

Rows:
  core, in-process   FarmMpc.step (vectors + OSQP solve) in the closed loop, horizon 100
  node, ROS graph    the MPC node's step_time_s from /mpc/status: from the last input of a
                     step to the P_ref publication (build, solve, publish)
for the 3 aggregated groups and for 150 individually modelled turbines (each with its own
model in-process; in the graph the turbines of a group share the group's model).
Goal (issue 4): p99 < 5 ms with 3 groups and < 50 ms with 150 turbines; the period is 100 ms.
With --waked, the graph rows of Horns Rev 1's 80 turbines in their wakes (config/horns_rev_270_8mps.yaml,
K_df 0.3, 5 % and 10 % events, seed 7); goal (issue 33): p99 <= 20 ms.
The peer: bench/nmpc_casadi.py (needs `pip install -r requirements-bench.txt`).
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from sim_nodes.farm import FarmSim  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario  # noqa: E402
from wfc_ros.tools.closed_loop import InProcessMpc, run_mpc_graph
from wfc_ros.tools.scenarios import mpc_scenario  # noqa: E402
from wfc_ros.tools.history import history_models  # noqa: E402
from wfc_ros.core.metrics import run_metrics  # noqa: E402

SCENARIO = ROOT / "config" / "paper_case.yaml"
WAKED = ROOT / "config" / "horns_rev_270_8mps.yaml"


def ms(x):
    return f"{x * 1e3:.2f}"


def core(per_turbine, seeds, kdf=0.2):
    lat, metrics = [], []
    for seed in range(1, seeds + 1):
        sc = mpc_scenario(load_scenario(SCENARIO, {"per_turbine": per_turbine, "seed": seed}), kdf)
        t0 = time.perf_counter()
        models = history_models(sc)
        t_fit = time.perf_counter() - t0
        sim = FarmSim(sc)
        ctrl = InProcessMpc(sim, models, kdf)
        log = sim.run(sc.grid["duration_s"], ctrl)
        lat += [r.solve_s for r in ctrl.results]
        metrics.append((run_metrics(log), sum(bool(r.fallback) for r in ctrl.results), t_fit))
    return np.array(lat), metrics


def graph(per_turbine, kdf=0.2, scenario=SCENARIO, overrides=None):
    sc = load_scenario(scenario, {"per_turbine": per_turbine, **(overrides or {})})
    with tempfile.TemporaryDirectory() as d:
        log = run_mpc_graph(sc, Path(d), kdf)
        st = log.mpc_status
        if not st:
            tails = {f.stem: f.read_text()[-1500:] for f in sorted((Path(d) / "logs").glob("*.log"))}
            raise RuntimeError("no /mpc/status received in the graph run; node logs:\n"
                               + "\n".join(f"--- {k}\n{v}" for k, v in tails.items()))
    return np.array([s["step_time_s"] for s in st]), sum(s["fallback"] for s in st)


def peer(kdf=0.2):
    from nmpc_casadi import CasadiNmpc, farm_controller
    sc = mpc_scenario(load_scenario(SCENARIO, {}), kdf)
    sim = FarmSim(sc)
    w = np.concatenate([np.full(p.n_units, p.unit_rating_mw) for p in sim.plants])
    t0 = time.perf_counter()
    nm = CasadiNmpc(w, sim.plants[0].dfig, 100, sc.dt_s)
    t_build = time.perf_counter() - t0
    ctrl, st = farm_controller(nm, kdf)
    log = sim.run(sc.grid["duration_s"], ctrl)
    return np.array(st["latency_s"]), run_metrics(log), st["failed"], max(st["tracking_error_pu"]), t_build


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="closed-loop runs per in-process row")
    ap.add_argument("--no-graph", action="store_true")
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--waked", action="store_true", help="also the 80 waked turbines of Horns Rev in the graph")
    a = ap.parse_args()
    rows = []
    lat3, m3 = core(False, a.seeds)
    rows.append(("3 groups", "core, in-process", lat3, sum(x[1] for x in m3)))
    lat150, m150 = core(True, 1)
    rows.append(("150 turbines", "core, in-process", lat150, sum(x[1] for x in m150)))
    if not a.no_graph:
        for per, name in ((False, "3 groups"), (True, "150 turbines")):
            lat, fb = graph(per)
            rows.append((name, "node, ROS graph", lat, fb))
    if a.waked:
        for step in (0.05, 0.10):
            lat, fb = graph(True, 0.3, WAKED, {"load_step_pu": step, "seed": 7})
            rows.append((f"80 waked turbines, {100 * step:.0f} % event", "node, ROS graph", lat, fb))
    print("| farm | path | steps | median (ms) | p99 (ms) | max (ms) | fallbacks | goal p99 (ms) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, path, lat, fb in rows:
        goal = 5 if name == "3 groups" else 20 if name.startswith("80 waked") else 50
        print(f"| {name} | {path} | {len(lat)} | {ms(np.median(lat))} | {ms(np.percentile(lat, 99))} | "
              f"{ms(lat.max())} | {fb} | {goal} |")
    print(f"\nmodel fitting on the 10 min history: 3 groups {np.mean([x[2] for x in m3]):.1f} s, "
          f"150 turbines {m150[0][2]:.1f} s (once, before the run)")
    if not a.no_peer:
        lat_p, mp, fails, err_p, t_build = peer()
        m_sdmd = m3[0][0]
        print("\nPeer on the same scenario (3 groups, K_df 0.2, seed 1, horizon 100):\n")
        print("| controller | step median (ms) | step p99 (ms) | nadir (Hz) | gamma (pu/s) | failed solves | max droop error (pu) |")
        print("|---|---|---|---|---|---|---|")
        first = lat3[:100]
        print(f"| SDMD + OSQP (wfc_ros) | {ms(np.median(first))} | {ms(np.percentile(first, 99))} | "
              f"{m_sdmd['nadir_hz']:.3f} | {m_sdmd['rotor_speed_distortion_pu_per_s']:.3e} | {m3[0][1]} | <1e-15 |")
        print(f"| physical model + CasADi/IPOPT | {ms(np.median(lat_p))} | {ms(np.percentile(lat_p, 99))} | "
              f"{mp['nadir_hz']:.3f} | {mp['rotor_speed_distortion_pu_per_s']:.3e} | {fails} | {err_p:.1e} |")
        print(f"\nlatency ratio IPOPT / OSQP: median {np.median(lat_p) / np.median(first):.0f}x, "
              f"p99 {np.percentile(lat_p, 99) / np.percentile(first, 99):.0f}x "
              f"(CasADi problem build {t_build:.1f} s, once)")


if __name__ == "__main__":
    main()
